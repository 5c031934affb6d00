"""The Markdown report: the ranked table, the notes, and each policy in the paper's Tables V-VII layout."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from aero_env import ENV_ID, FULL_CAR_ENV_ID
from aero_env.stats import format_interval

from aero_bench.leaderboard.aggregate import not_realisable, other_actuators, ranked
from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.paper import (
    CONVENTION_LABEL,
    PAPER_TABLES,
    VARY_FIELDS,
    VARY_LABEL,
    VEHICLE_LABEL,
    convention_note,
    paper_row,
    tables_label,
)
from aero_bench.leaderboard.runner import CORNER_MEAN_RH, RunStats
from aero_bench.leaderboard.suite import Suite


_MD_SPECIAL = "\\`*_[]<>|#"


def md_cell(text: object) -> str:
    """``text`` safe inside a Markdown table cell and a heading: newlines become spaces and the characters
    Markdown or the table syntax would interpret (``|``, ``*``, ``_``, backticks, brackets, ...) are escaped."""
    s = " ".join(str(text).split())
    return "".join("\\" + ch if ch in _MD_SPECIAL else ch for ch in s)


def _metric_heads(summary: dict[str, Any]) -> list[str]:
    """The metric columns' heads: the full car's are its front-left corner's (the paper's Tables II-IV)."""
    heads = ["road holding %", "comfort %", "power RMS W", "saturation"]
    return [f"FL {h}" for h in heads] if summary.get("env_id", ENV_ID) == FULL_CAR_ENV_ID else heads


def _has_corner_mean(summary: dict[str, Any], policies: Sequence[str]) -> bool:
    return any(CORNER_MEAN_RH in summary["policies"][p] for p in policies)


CORNER_MEAN_HEAD = "road holding % (mean of 4 corners)"


def leaderboard_table(summary: dict[str, Any], entries: dict[str, Entry], policies: list[str] | None = None,
                      numbered: bool = True) -> str:
    """The ranked leaderboard table (Markdown): score, IQM, the suite means, kind (``policies``: another
    list than the ranked one, e.g. :func:`other_actuators`, unnumbered).  The full car's columns are its
    front-left corner's, plus the road-holding improvement averaged over its four corners."""
    norm = summary["score_kind"] == "normalised"
    ref = summary["reference_policy"]
    score_h = f"score (passive 0, {ref} 1)" if norm else "score = RH % (raw; reference absent)"
    pols = ranked(summary) if policies is None else policies
    corner = _has_corner_mean(summary, pols)
    room = summary.get("headroom_policy")
    head = ["#", "policy", score_h, "score IQM", *_metric_heads(summary), *([CORNER_MEAN_HEAD] if corner else []),
            *([headroom_head(room)] if room else []), "kind"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    sfmt = "{:.3f}" if norm else "{:+.2f}"
    for i, p in enumerate(pols, 1):
        s = summary["policies"][p]
        lines.append("| " + " | ".join([
            str(i) if numbered else "-", md_cell(p), format_interval(s["score"], sfmt),
            format_interval(s["score_iqm"], sfmt),
            format_interval(s.get("road_holding_improvement_pct"), "{:+.2f}"),
            format_interval(s.get("comfort_improvement_pct"), "{:+.2f}"),
            format_interval(s.get("power_rms_w"), "{:.1f}"),
            format_interval(s.get("alpha_saturation_fraction"), "{:.3f}"),
            *([format_interval(s.get(CORNER_MEAN_RH), "{:+.2f}")] if corner else []),
            *([format_interval(s.get("headroom"), "{:.3f}")] if room else []),
            _kind(summary, entries, p),
        ]) + " |")
    return "\n".join(lines)


def headroom_head(ceiling: str) -> str:
    """The head of the headroom column: the road-holding improvement over the ceiling's."""
    return f"headroom captured (RH / {ceiling} RH)"


def _kind(summary: dict[str, Any], entries: dict[str, Entry], p: str) -> str:
    kind = entries[p].kind if p in entries else "?"
    return kind if summary["policies"][p].get("realisable", True) else f"{kind}, NOT REALISABLE"


def paper_tables_md(summary: dict[str, Any], suite: Suite, policy: str) -> str:
    """``policy``'s per-condition results in the layout of each suite table, next to the paper's numbers."""
    s = summary["policies"][policy]
    parts = []
    for t in suite.tables:
        label, vfmt = VARY_LABEL[t.vary]
        fixed = [c for c in VARY_FIELDS if c != t.vary]
        c0 = suite.condition(t.conditions[0])
        fixed_txt = ", ".join(VARY_LABEL[f][0] + " " + VARY_LABEL[f][1].format(getattr(c0, f)) for f in fixed)
        pt = f"Table {t.paper_table} layout" if t.paper_table else "table"
        title = PAPER_TABLES[t.paper_table]["title"] if t.paper_table else t.id
        parts.append(f"*{pt}: {title} ({fixed_txt})*\n")
        corner = any(CORNER_MEAN_RH in s["conditions"][cid] for cid in t.conditions)
        room = summary.get("headroom_policy")
        head = [label, *_metric_heads(summary), *([CORNER_MEAN_HEAD] if corner else []),
                *([headroom_head(room)] if room else []), "paper H∞ RH %", "paper H∞ comfort %", "paper H∞ power W"]
        rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for cid in t.conditions:
            c = suite.condition(cid)
            per = s["conditions"][cid]
            pr = paper_row(t.paper_table, getattr(c, t.vary))
            pcells = ["n/a"] * 3 if pr is None else [f"{pr[0]:+.2f}", f"{pr[1]:+.2f}", f"{pr[2]:.0f}"]
            rows.append("| " + " | ".join([
                vfmt.format(getattr(c, t.vary)), format_interval(per.get("road_holding_improvement_pct"), "{:+.2f}"),
                format_interval(per.get("comfort_improvement_pct"), "{:+.2f}"),
                format_interval(per.get("power_rms_w"), "{:.1f}"),
                format_interval(per.get("alpha_saturation_fraction"), "{:.3f}"),
                *([format_interval(per.get(CORNER_MEAN_RH), "{:+.2f}")] if corner else []),
                *([format_interval(per.get("headroom"), "{:.3f}")] if room else []), *pcells]) + " |")
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


def _suite_line(suite: Suite, quick: bool, what: str) -> str:
    """The suite's identity, size, rate and convention (``what``: the conditions, e.g. "7 conditions")."""
    seeds = suite.seeds(quick)
    conv = suite.env.get("metric_convention", "H2")
    return (f"Suite `{suite.name}` version {suite.version} (sha256 `{suite.content_hash[:16]}`"
            f"{'' if suite.registered else ', UNREGISTERED'}): "
            f"{what} x {len(seeds)} road seeds "
            f"({seeds[0]}..{seeds[-1]}) x {suite.duration_s(quick):g} s at {suite.env.get('control_hz', 200.0):g} Hz. "
            f"metric_convention = `{conv}`: {CONVENTION_LABEL.get(conv, conv)}. Improvements (%) are vs the passive "
            f"car on the same roads (positive = better). Cells: mean over all episodes of the suite [95 % stratified "
            f"bootstrap CI over seeds]; IQM per rliable (pooled episodes).")


def _tables_block(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                  notes: Sequence[str], stats: RunStats, grade: bool = True) -> list[str]:
    """The leaderboard table, the references on another actuator, the notes and the wall time's counts."""
    head = [leaderboard_table(summary, entries), ""]
    if summary.get("env_id", ENV_ID) == FULL_CAR_ENV_ID:
        head[1:1] = ["", "Score and the FL columns: the front-left corner's (the paper's Tables II-IV); the mean "
                     "of 4 corners column averages the four corners' road-holding improvements."]
    unreal = not_realisable(summary)
    if unreal:
        head += [
            "Not realisable (marked, not ranked): references that need what a car cannot measure (`lqr`: the "
            "road height; `clairvoyant`: the whole future road, the non-causal ceiling). Same roads, same scale:",
            "",
            leaderboard_table(summary, entries, policies=unreal, numbered=False),
            "",
        ]
    if summary.get("headroom_policy"):
        head += [f"Headroom captured: a policy's road-holding improvement over `{summary['headroom_policy']}`'s on "
                 "the same roads (mean over the suite, paired bootstrap CI; per condition in the per-policy "
                 "tables): 1 = the non-causal ceiling.", ""]
    others = other_actuators(summary)
    if others:
        head += [
            "References on another actuator (the semi-active damper of `AeroQuarterCarDamper-v0`: the paper's "
            "Fig. 4 references; not ranked, not in the charts). Same roads, same passive car; the score is on the "
            "same scale but they act through the suspension, not through an airfoil:",
            "",
            leaderboard_table(summary, entries, policies=others, numbered=False),
            "",
        ]
    all_notes = (list(suite.grade_notes(quick)) if grade else []) + list(notes)
    all_notes += [f"{md_cell(p)}: not evaluated ({err})" for p, err in stats.failed.items()]
    if all_notes:
        head += ["Notes:", ""] + [f"- {n}" for n in all_notes] + [""]
    return head


def _counts(stats: RunStats) -> str:
    return (f"{len(stats.computed)} (policy, condition) evaluations computed, "
            f"{len(stats.cached)} from the cache")


def render_head(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                notes: Sequence[str], stats: RunStats, wall_s: float) -> str:
    """The head of the report (also printed): title, conditions, the leaderboard table, notes, wall time."""
    head = [
        f"# {suite.env_id} leaderboard{' (--quick)' if quick else ''}",
        "",
        _suite_line(suite, quick, f"{len(suite.conditions)} conditions"),
        "",
        *_tables_block(summary, suite, entries, quick, notes, stats),
    ]
    head.append(f"Wall time {wall_s:.1f} s ({_counts(stats)}).")
    return "\n".join(head)


def _policy_sections(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                     level: int = 2) -> list[str]:
    """The per-policy sections: identity and the layout of the paper's tables (Tables V-VII for the
    quarter car, Tables II-IV for the full car's front-left corner)."""
    conv = suite.env.get("metric_convention", "H2")
    pts = [t.paper_table for t in suite.tables]
    label = tables_label(pts) or "Tables V-VII"
    vehicle = VEHICLE_LABEL.get(suite.env_id, suite.env_id)
    h = "#" * level
    body = [f"{h} Per policy: the paper's {label} layout", "",
            f"Ours: {CONVENTION_LABEL.get(conv, conv)} (metric_convention `{conv}`); "
            f"mean over {len(suite.seeds(quick))} "
            f"roads [95 % bootstrap CI]. Paper H∞ columns: the paper's own H-infinity numbers ({vehicle}, {label}); "
            f"{convention_note(pts)}. Power is defined by this package (docs/model.md), not by the paper.", ""]
    for p in ranked(summary) + not_realisable(summary) + other_actuators(summary):
        e = entries.get(p)
        sha = f", file sha256 `{e.file_sha256[:16]}`" if e and e.file_sha256 else ""
        ident = f"`{e.policy_id}`" + sha if e else ""
        body += [f"{h}# {md_cell(p)}", "", f"{e.kind if e else ''} {ident}".strip(), "",
                 paper_tables_md(summary, suite, p)]
    return body


FILES_SECTION = ["## Files", "", "- `leaderboard.md` (this file), `episodes.csv`, `episodes.json` (every per-episode "
                 "record with provenance), `summary.json`", "- `tradeoff.png` (Figs. 9-11 layout), `score.png`",
                 "- `cache/<policy id>/<condition>-<env hash>.json` (per-seed records; see docs/leaderboard.md)", ""]


def render_markdown(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                    notes: Sequence[str], stats: RunStats, wall_s: float) -> tuple[str, str]:
    """(full Markdown document, the printed head: title + leaderboard + notes)."""
    printed = render_head(summary, suite, entries, quick, notes, stats, wall_s)
    body = [printed, ""] + _policy_sections(summary, suite, entries, quick) + FILES_SECTION
    return "\n".join(body), printed


def render_vehicles(runs: Sequence[Any], suite: Suite, quick: bool, notes: Sequence[str],
                    wall_s: float) -> tuple[str, str]:
    """(full document, printed head) of a suite of several vehicles: one section per vehicle (its
    ranking, score, notes and per-policy tables).  ``runs``: :class:`pipeline.VehicleRun`."""
    n = sum(len(r.suite.conditions) for r in runs)
    what = " + ".join(f"{len(r.suite.conditions)} conditions ({r.vehicle.id}, `{r.vehicle.env_id}`)" for r in runs)
    top = [f"# Leaderboard: {', '.join(r.vehicle.env_id for r in runs)}{' (--quick)' if quick else ''}", "",
           _suite_line(suite, quick, what) + f" {n} conditions in all; each vehicle is ranked and scored on its own.",
           ""]
    common = list(suite.grade_notes(quick)) + list(notes)
    if common:
        top += ["Notes:", ""] + [f"- {x}" for x in common] + [""]
    printed, body = list(top), []
    for r in runs:
        label = VEHICLE_LABEL.get(r.vehicle.env_id, r.vehicle.env_id)
        sec = [f"## {r.vehicle.id}: `{r.vehicle.env_id}` ({label.split(',')[0]})", "",
               *_tables_block(r.summary, r.suite, r.entries, quick, r.notes, r.stats, grade=False),
               f"{r.vehicle.id}: {_counts(r.stats)}.", ""]
        printed += sec
        body += sec + _policy_sections(r.summary, r.suite, r.entries, quick, level=3)
    tail = f"Wall time {wall_s:.1f} s."
    printed.append(tail)
    files = ["## Files", "", "- `leaderboard.md` (this file), `episodes.csv`, `episodes.json` (every per-episode "
             "record with provenance and its `vehicle`), `summary.json` (`vehicles`: one summary per vehicle)",
             "- " + ", ".join(f"`tradeoff_{r.vehicle.id}.png`, `score_{r.vehicle.id}.png`" for r in runs),
             "- `cache/<policy id>/<condition>-<env hash>.json` (per-seed records; see docs/leaderboard.md)", ""]
    return "\n".join(top + body + [tail, ""] + files), "\n".join(printed)
