"""The paper's reference numbers and the labels of the leaderboard's layouts."""

from __future__ import annotations

import math
from typing import Any

from aero_env import ENV_ID, FULL_CAR_ENV_ID

#: The paper's results of its H-infinity controller, value of the varied field -> (road holding %,
#: comfort %, power RMS W): the quarter car (Tables V-VII, ``env_id`` ``AeroQuarterCar-v0``) and the
#: full car's front-left corner (Tables II-IV, ``AeroFullCar-v0``), as printed.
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
#: How each vehicle's paper tables are described (the environment id -> the words of the report).
VEHICLE_LABEL = {ENV_ID: "quarter car", FULL_CAR_ENV_ID: "full car, front-left corner"}
PAPER_CONVENTION_NOTE = ("the paper's numbers are Tables V-VII as printed; the paper writes |F|^2 with F a PSD "
                         "ratio and does not say which reading it integrated (MODEL_NOTES)")
CONVENTION_LABEL = {"H2": "|F|^2 read as |H|^2 (integral of G_out/G_in)",
                    "psd_ratio_squared": "|F|^2 read literally (integral of (G_out/G_in)^2)"}

#: The condition fields a table may vary, with their label and value format.
VARY_FIELDS = ("speed_kmh", "iri", "airfoil_area")
VARY_LABEL = {"speed_kmh": ("Speed", "{:g} km/h"), "iri": ("IRI", "{:g} m/km"), "airfoil_area": ("Surface", "{:g} m^2")}


def tables_label(paper_tables: list[str | None] | tuple[str | None, ...]) -> str:
    """``"Tables V-VII"`` for a run of the paper's tables (``"Table II"`` for one; ``""`` for none)."""
    pts = [t for t in paper_tables if t]
    if not pts:
        return ""
    return f"Table {pts[0]}" if len(pts) == 1 else f"Tables {pts[0]}-{pts[-1]}"


def convention_note(paper_tables: list[str | None] | tuple[str | None, ...]) -> str:
    """:data:`PAPER_CONVENTION_NOTE` naming ``paper_tables`` (Tables V-VII by default)."""
    label = tables_label(paper_tables) or "Tables V-VII"
    return PAPER_CONVENTION_NOTE.replace("Tables V-VII", label)


def paper_row(paper_table: str | None, value: float) -> tuple[float, float, float] | None:
    """(RH %, comfort %, power W) of the paper's Table ``paper_table`` at ``value``, or None."""
    if paper_table is None:
        return None
    for v, row in PAPER_TABLES[paper_table]["rows"].items():
        if math.isclose(v, value, rel_tol=1e-9, abs_tol=1e-12):
            return row
    return None
