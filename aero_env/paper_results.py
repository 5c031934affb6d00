"""The paper's printed results of its H-infinity controller (Corno et al., Tables II-VII).

The one definition of these numbers: ``aero_bench.leaderboard`` lays the leaderboard out beside them and
``baselines.comfort_tradeoff`` measures its distance to them.
"""

from __future__ import annotations

from typing import Any

from aero_env import ENV_ID, FULL_CAR_ENV_ID

#: Value of the varied field -> (road holding %, comfort %, power RMS W): the quarter car (Tables V-VII,
#: ``env_id`` ``AeroQuarterCar-v0``) and the full car's front-left corner (Tables II-IV, ``AeroFullCar-v0``),
#: as printed.
PAPER_TABLES: dict[str, dict[str, Any]] = {
    "II": {"figure": None, "title": "different velocities", "vary": "speed_kmh", "env_id": FULL_CAR_ENV_ID,
           "rows": {150.0: (5.19, 1.24, 291.0), 200.0: (7.36, 1.60, 384.0), 250.0: (8.14, 1.79, 629.0)}},
    "III": {"figure": None, "title": "different roughnesses", "vary": "iri", "env_id": FULL_CAR_ENV_ID,
            "rows": {2.0: (9.37, 2.13, 224.0), 3.5: (7.36, 1.60, 384.0), 5.0: (5.64, 1.22, 477.0)}},
    "IV": {"figure": None, "title": "different airfoil surfaces", "vary": "airfoil_area", "env_id": FULL_CAR_ENV_ID,
           "rows": {0.05: (3.78, 0.75, 377.0), 0.10: (7.36, 1.60, 384.0), 0.15: (10.78, 2.26, 398.0)}},
    "V": {"figure": 9, "title": "different velocities", "vary": "speed_kmh", "env_id": ENV_ID,
          "rows": {150.0: (5.35, 1.31, 280.0), 200.0: (7.41, 1.71, 375.0), 250.0: (8.39, 1.87, 596.0)}},
    "VI": {"figure": 10, "title": "different roughnesses", "vary": "iri", "env_id": ENV_ID,
           "rows": {2.0: (9.45, 2.30, 210.0), 3.5: (7.41, 1.71, 375.0), 5.0: (5.80, 1.34, 467.0)}},
    "VII": {"figure": 11, "title": "different airfoil surfaces", "vary": "airfoil_area", "env_id": ENV_ID,
            "rows": {0.05: (3.82, 0.81, 368.0), 0.10: (7.41, 1.71, 375.0), 0.15: (10.85, 2.40, 390.0)}},
}
#: The paper's nominal condition (the fixed fields of every table; the middle row of each).
PAPER_NOMINAL: dict[str, float] = {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.10}
