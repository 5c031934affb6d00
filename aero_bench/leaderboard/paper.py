"""The paper's reference numbers and the labels of the leaderboard's layouts."""

from __future__ import annotations

import math

from aero_env import ENV_ID, FULL_CAR_ENV_ID
from aero_env.paper_results import PAPER_TABLES  # noqa: F401 - re-exported: the one definition is there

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
