"""The leaderboard page's data: a published leaderboard JSON (:mod:`aero_bench.leaderboard.publish`) turned
into the rows, columns, condition tables and provenance the page shows, with the paper's numbers of
:data:`aero_bench.leaderboard.paper.PAPER_TABLES` beside ours.  The page embeds this as JSON (a page opened
from disk cannot fetch a local file).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from aero_env import ENV_ID, FULL_CAR_ENV_ID

from aero_bench.leaderboard.aggregate import not_realisable, other_actuators, ranked
from aero_bench.leaderboard.paper import (
    CONVENTION_LABEL,
    PAPER_TABLES,
    VARY_FIELDS,
    VARY_LABEL,
    VEHICLE_LABEL,
    convention_note,
    paper_row,
)
from aero_bench.leaderboard.runner import CORNER_MEAN_RH

#: The leaderboard table's metric columns: (summary key, head, decimals, signed, scale).
METRIC_COLUMNS = (
    ("score", "score", 3, False, 1.0),
    ("road_holding_improvement_pct", "road holding %", 2, True, 1.0),
    ("comfort_improvement_pct", "comfort %", 2, True, 1.0),
    ("power_rms_w", "power RMS W", 1, False, 1.0),
    ("alpha_saturation_fraction", "saturation", 3, False, 1.0),
    ("headroom", "headroom captured %", 1, False, 100.0),
)
#: The per-condition columns (the paper's Tables II-VII report the first three).
CONDITION_COLUMNS = METRIC_COLUMNS[1:5]


class ResultsError(ValueError):
    """A results file the site cannot show (the message names the file and what is missing)."""


def load_published(path: str | os.PathLike) -> dict[str, Any]:
    """A published leaderboard JSON, checked for what the page needs."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ResultsError(f"--results {p}: cannot read it as JSON ({exc})") from None
    for key in ("provenance", "layout", "files"):
        if key not in data:
            raise ResultsError(f"--results {p}: no {key!r}: not a published leaderboard "
                               "(write one with aero-bench leaderboard --publish DIR)")
    if "vehicles" not in data and "summary" not in data:
        raise ResultsError(f"--results {p}: neither 'vehicles' nor 'summary'")
    return data


def vehicle_summaries(data: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """(vehicle id, env id, summary) of each vehicle of a published run, in the suite's order."""
    if "vehicles" in data:
        return [(vid, v["env_id"], v["summary"]) for vid, v in data["vehicles"].items()]
    (vid, lay), = data["layout"].items()
    return [(vid, lay["env_id"], data["summary"])]


def _est(e: dict[str, float] | None, scale: float = 1.0) -> list[float] | None:
    if not e or e.get("point") is None:
        return None
    return [e["point"] * scale, e.get("lo", e["point"]) * scale, e.get("hi", e["point"]) * scale]


def _columns(summary: dict[str, Any], env_id: str) -> list[dict[str, Any]]:
    fl = env_id == FULL_CAR_ENV_ID
    cols = []
    for key, head, digits, signed, scale in METRIC_COLUMNS:
        label = head
        if key == "score":
            label = (f"score (passive 0, {summary['reference_policy']} 1)" if summary["score_kind"] == "normalised"
                     else "score = RH % (raw)")
        elif fl and key != "headroom":
            label = f"FL {head}"
        cols.append({"key": key, "label": label, "digits": digits, "signed": signed or key == "score" and
                     summary["score_kind"] != "normalised", "scale": scale})
    if any(CORNER_MEAN_RH in s for s in summary["policies"].values()):
        cols.insert(5, {"key": CORNER_MEAN_RH, "label": "road holding % (mean of 4 corners)", "digits": 2,
                        "signed": True, "scale": 1.0})
    return cols


def _rows(summary: dict[str, Any], prov: dict[str, Any], cols: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    order = ([(p, i) for i, p in enumerate(ranked(summary), 1)] + [(p, None) for p in not_realisable(summary)]
             + [(p, None) for p in other_actuators(summary)])
    for name, rank in order:
        s = summary["policies"][name]
        ident = prov.get("policies", {}).get(name, {})
        rows.append({
            "name": name, "rank": rank, "env_id": s.get("env_id", ENV_ID), "episodes": s.get("episodes"),
            "realisable": s.get("realisable", True),
            "kind": ident.get("kind"), "policy_id": ident.get("policy_id"), "file_sha256": ident.get("file_sha256"),
            "path": ident.get("path"), "observation": ident.get("observation"),
            "values": {c["key"]: _est(s.get(c["key"]), c["scale"]) for c in cols},
            "conditions": {cid: {c[0]: _est(per.get(c[0]), c[4]) for c in CONDITION_COLUMNS + (
                (CORNER_MEAN_RH, "", 2, True, 1.0),)} for cid, per in s.get("conditions", {}).items()},
        })
    return rows


def _tables(layout: dict[str, Any]) -> list[dict[str, Any]]:
    conds = {c["id"]: c for c in layout["conditions"]}
    out = []
    for t in layout["tables"]:
        label, vfmt = VARY_LABEL[t["vary"]]
        c0 = conds[t["conditions"][0]]
        fixed = ", ".join(VARY_LABEL[f][0] + " " + VARY_LABEL[f][1].format(c0[f])
                          for f in VARY_FIELDS if f != t["vary"])
        pt = t.get("paper_table")
        out.append({
            "id": t["id"], "paper_table": pt, "vary_label": label, "fixed": fixed,
            "title": f"Table {pt}: {PAPER_TABLES[pt]['title']}" if pt else t["id"],
            "conditions": [{"id": cid, "label": vfmt.format(conds[cid][t["vary"]]),
                            "paper": (list(r) if (r := paper_row(pt, conds[cid][t["vary"]])) else None)}
                           for cid in t["conditions"]],
        })
    return out


def page_data(data: dict[str, Any], figure_url: dict[str, str]) -> dict[str, Any]:
    """Everything the leaderboard page shows.  ``figure_url``: published figure name -> its URL in the site."""
    prov = data["provenance"]
    suite = prov["suite"]
    conv = prov.get("metric_convention", "H2")
    figures = data["files"].get("figures", {})
    vehicles = []
    for vid, env_id, summary in vehicle_summaries(data):
        lay = data["layout"][vid]
        cols = _columns(summary, env_id)
        pts = [t["paper_table"] for t in lay["tables"]]

        def fig(kind: str, vid: str = vid) -> str | None:
            for src, dst in figures.items():
                if src in (f"{kind}_{vid}.png", f"{kind}.png"):
                    return figure_url.get(dst)
            return None

        vehicles.append({
            "id": vid, "env_id": env_id, "label": VEHICLE_LABEL.get(env_id, env_id),
            "score_kind": summary["score_kind"], "reference_policy": summary["reference_policy"],
            "headroom_reference": summary.get("headroom_policy"),
            "columns": cols, "rows": _rows(summary, prov, cols), "tables": _tables(lay),
            "paper_note": convention_note(pts), "figures": {"tradeoff": fig("tradeoff"), "score": fig("score")},
        })
    return {
        "suite": {"name": suite["name"], "version": suite["version"], "content_hash": suite["content_hash"],
                  "registered": suite.get("registered"), "seeds": [suite["seeds"][0], suite["seeds"][-1]],
                  "n_seeds": len(suite["seeds"]), "duration_s": suite["duration_s"], "quick": suite.get("quick"),
                  "control_hz": suite["env"].get("control_hz"), "metric_convention": conv,
                  "convention_label": CONVENTION_LABEL.get(conv, conv)},
        "run": {"commit": prov.get("commit"), "created": prov.get("created"), "wall_s": prov.get("wall_s"),
                "code_fingerprint": prov.get("code_fingerprint"), "versions": prov.get("versions", {}),
                "argv": prov.get("argv", []), "notes": prov.get("notes", [])},
        "markdown": data["files"].get("markdown"),
        "vehicles": vehicles,
    }
