"""The Markdown report: the ranked table, the notes, and each policy in the paper's Tables V-VII layout."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from aero_env.stats import format_interval

from aero_bench.leaderboard.aggregate import other_actuators, ranked
from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.paper import (
    CONVENTION_LABEL,
    PAPER_CONVENTION_NOTE,
    PAPER_TABLES,
    VARY_FIELDS,
    VARY_LABEL,
    paper_row,
)
from aero_bench.leaderboard.runner import RunStats
from aero_bench.leaderboard.suite import Suite


_MD_SPECIAL = "\\`*_[]<>|#"


def md_cell(text: object) -> str:
    """``text`` safe inside a Markdown table cell and a heading: newlines become spaces and the characters
    Markdown or the table syntax would interpret (``|``, ``*``, ``_``, backticks, brackets, ...) are escaped."""
    s = " ".join(str(text).split())
    return "".join("\\" + ch if ch in _MD_SPECIAL else ch for ch in s)


def leaderboard_table(summary: dict[str, Any], entries: dict[str, Entry], policies: list[str] | None = None,
                      numbered: bool = True) -> str:
    """The ranked leaderboard table (Markdown): score, IQM, the suite means, kind (``policies``: another
    list than the ranked one, e.g. :func:`other_actuators`, unnumbered)."""
    norm = summary["score_kind"] == "normalised"
    ref = summary["reference_policy"]
    score_h = f"score (passive 0, {ref} 1)" if norm else "score = RH % (raw; reference absent)"
    head = ["#", "policy", score_h, "score IQM", "road holding %", "comfort %", "power RMS W", "saturation", "kind"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    sfmt = "{:.3f}" if norm else "{:+.2f}"
    for i, p in enumerate(ranked(summary) if policies is None else policies, 1):
        s = summary["policies"][p]
        lines.append("| " + " | ".join([
            str(i) if numbered else "-", md_cell(p), format_interval(s["score"], sfmt),
            format_interval(s["score_iqm"], sfmt),
            format_interval(s.get("road_holding_improvement_pct"), "{:+.2f}"),
            format_interval(s.get("comfort_improvement_pct"), "{:+.2f}"),
            format_interval(s.get("power_rms_w"), "{:.1f}"),
            format_interval(s.get("alpha_saturation_fraction"), "{:.3f}"),
            entries[p].kind if p in entries else "?",
        ]) + " |")
    return "\n".join(lines)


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
        head = [label, "road holding %", "comfort %", "power RMS W", "saturation",
                "paper H∞ RH %", "paper H∞ comfort %", "paper H∞ power W"]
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
                format_interval(per.get("alpha_saturation_fraction"), "{:.3f}"), *pcells]) + " |")
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


def render_head(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                notes: Sequence[str], stats: RunStats, wall_s: float) -> str:
    """The head of the report (also printed): title, conditions, the leaderboard table, notes, wall time."""
    seeds = suite.seeds(quick)
    conv = suite.env.get("metric_convention", "H2")
    head = [
        f"# AeroQuarterCar-v0 leaderboard{' (--quick)' if quick else ''}",
        "",
        f"Suite `{suite.name}` version {suite.version} (sha256 `{suite.content_hash[:16]}`"
        f"{'' if suite.registered else ', UNREGISTERED'}): "
        f"{len(suite.conditions)} conditions x {len(seeds)} road seeds "
        f"({seeds[0]}..{seeds[-1]}) x {suite.duration_s(quick):g} s at {suite.env.get('control_hz', 200.0):g} Hz. "
        f"metric_convention = `{conv}`: {CONVENTION_LABEL.get(conv, conv)}. Improvements (%) are vs the passive car "
        f"on the same roads (positive = better). Cells: mean over all episodes of the suite [95 % stratified "
        f"bootstrap CI over seeds]; IQM per rliable (pooled episodes).",
        "",
        leaderboard_table(summary, entries),
        "",
    ]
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
    all_notes = list(suite.grade_notes(quick)) + list(notes)
    all_notes += [f"{md_cell(p)}: not evaluated ({err})" for p, err in stats.failed.items()]
    if all_notes:
        head += ["Notes:", ""] + [f"- {n}" for n in all_notes] + [""]
    head.append(f"Wall time {wall_s:.1f} s ({len(stats.computed)} (policy, condition) evaluations computed, "
                f"{len(stats.cached)} from the cache).")
    return "\n".join(head)


def _policy_sections(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool) -> list[str]:
    """The per-policy sections: identity and the paper's Tables V-VII layout."""
    conv = suite.env.get("metric_convention", "H2")
    body = ["## Per policy: the paper's Tables V-VII layout", "",
            f"Ours: {CONVENTION_LABEL.get(conv, conv)} (metric_convention `{conv}`); "
            f"mean over {len(suite.seeds(quick))} "
            f"roads [95 % bootstrap CI]. Paper H∞ columns: the paper's own H-infinity numbers (quarter car, Tables "
            f"V-VII); {PAPER_CONVENTION_NOTE}. Power is defined by this package (docs/model.md), not by the paper.", ""]
    for p in ranked(summary) + other_actuators(summary):
        e = entries.get(p)
        sha = f", file sha256 `{e.file_sha256[:16]}`" if e and e.file_sha256 else ""
        ident = f"`{e.policy_id}`" + sha if e else ""
        body += [f"### {md_cell(p)}", "", f"{e.kind if e else ''} {ident}".strip(), "",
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
