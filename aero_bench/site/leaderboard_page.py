"""The leaderboard page's HTML: the run's identity and notes, and per vehicle the sortable table, the
condition selector, the charts and the per-policy selector (filled by ``static/leaderboard.js`` from the
page's embedded data, :mod:`.leaderboard_data`)."""

from __future__ import annotations

import html
import re
from typing import Any

#: The column meanings shown under the table (how each is computed: docs/leaderboard.md and the code).
COLUMN_NOTES = (
    "score: the suite-mean road-holding improvement over the reference policy's on the same roads (passive 0, "
    "reference 1; `aero_bench.leaderboard.aggregate`)",
    "headroom captured: a policy's road-holding improvement as a share of the non-causal `clairvoyant` "
    "ceiling's on the same roads (paired bootstrap; in suites that have the ceiling, v3 on)",
    "not realisable (no rank): `lqr`, `lqr-fullcar` (read the road) and `clairvoyant` (knows the road ahead)",
    "cells: mean over every episode of the suite [95 % stratified bootstrap interval over the road seeds]",
)


def _e(x: Any) -> str:
    return html.escape(str(x))


def _options(v: dict[str, Any]) -> str:
    groups = []
    for t in v["tables"]:
        opts = "".join(f'<option value="{_e(t["id"])}/{_e(c["id"])}">{_e(t["vary_label"])} {_e(c["label"])}</option>'
                       for c in t["conditions"])
        groups.append(f'<optgroup label="{_e(t["title"])} ({_e(t["fixed"])})">{opts}</optgroup>')
    return "".join(groups)


def _vehicle_section(v: dict[str, Any], markdown_url: str | None) -> str:
    vid = _e(v["id"])
    ref = _e(v["reference_policy"])
    score = (f"score: passive 0, <code>{ref}</code> 1" if v["score_kind"] == "normalised"
             else "score: the raw road-holding improvement in % (the reference policy is absent or does not improve)")
    fl = (" The columns are the front-left corner's (the paper's Tables II-IV); the mean of 4 corners column "
          "averages the corners." if v["env_id"] == "AeroFullCar-v0" else "")
    policies = "".join(f'<option value="{_e(r["name"])}"{" selected" if r["name"] == v["reference_policy"] else ""}>'
                       f'{_e(r["name"])}</option>' for r in v["rows"])
    figs = []
    for kind, caption in (("tradeoff", "Comfort vs road-holding improvement per condition, one panel per paper "
                                       "table, the paper's H∞ points as stars (cf. Figs. 9-11)"),
                          ("score", "Score of every ranked policy with its 95 % bootstrap interval")):
        src = v["figures"].get(kind)
        if src:
            figs.append(f'<figure><img src="{_e(src)}" alt="{_e(kind)} chart, {_e(v["env_id"])}">'
                        f"<figcaption>{_e(caption)}.</figcaption></figure>")
    unranked = any(r["rank"] is None for r in v["rows"])
    return f"""
<section class="vehicle" id="vehicle-{vid}" data-vehicle="{vid}">
<h2 id="{vid}">{_e(v["label"].split(",")[0].capitalize())}: <code>{_e(v["env_id"])}</code></h2>
<p>{score}; click a column head to sort.{fl}{" Rows marked with an environment act through another actuator (the "
   "semi-active damper: the paper's Fig. 4 references) and are not ranked." if unranked else ""}</p>
<div class="table-wrap"><table class="board" id="board-{vid}"></table></div>
<h3 id="{vid}-conditions">By condition: the paper's layout, the paper's numbers beside</h3>
<div class="controls"><label>Condition <select id="cond-{vid}" class="cond-select">{_options(v)}</select></label></div>
<div class="table-wrap"><table class="cond" id="cond-table-{vid}"></table></div>
<p class="lead">{_e(v["paper_note"])}. The paper's power is its own, undefined quantity; ours is the actuator's
mechanical power (docs/model.md).</p>
<h3 id="{vid}-charts">Charts</h3>
<div class="figures">{"".join(figs) or "<p>No figures were published with this run (matplotlib absent).</p>"}</div>
<h3 id="{vid}-provenance">Per policy: provenance and the paper's layout</h3>
<div class="controls"><label>Policy <select id="policy-{vid}" class="policy-select">{policies}</select></label></div>
<div id="policy-detail-{vid}"></div>
</section>"""


def leaderboard_body(view: dict[str, Any], markdown_url: str | None, source: str) -> str:
    """The page's body (before the script fills the tables); ``source`` names the results file."""
    s, run = view["suite"], view["run"]
    versions = ", ".join(f"{k} {v}" for k, v in run["versions"].items())
    notes = "".join(f"<li>{_e(n)}</li>" for n in run["notes"])
    report = (f' The same numbers as a report: <a href="{_e(markdown_url)}">the Markdown report</a>.'
              if markdown_url else "")
    sections = "".join(_vehicle_section(v, markdown_url) for v in view["vehicles"])
    cols = "".join("<li>" + re.sub(r"`([^`]+)`", r"<code>\1</code>", _e(n)) + "</li>" for n in COLUMN_NOTES)
    return f"""<h1>Leaderboard</h1>
<p>Suite <code>{_e(s["name"])}</code> version {_e(s["version"])}{"" if s["registered"] else " (UNREGISTERED)"}
{" (--quick)" if s["quick"] else ""}: {s["n_seeds"]} road seeds ({s["seeds"][0]}..{s["seeds"][1]}) x
{s["duration_s"]:g} s per condition at {s["control_hz"]:g} Hz;
metric_convention <code>{_e(s["metric_convention"])}</code>:
{_e(s["convention_label"])}. Improvements (%) are against the passive car on the same roads (positive = better).
Each vehicle is ranked and scored on its own.{report}</p>
<p class="lead">Generated from <code>{_e(source)}</code> (suite sha256 <code>{_e(s["content_hash"][:16])}</code>, commit
<code>{_e(run["commit"] or "unknown")}</code>, created {_e(run["created"])}, {_e(versions)}). A new
<code>aero-bench leaderboard --publish docs/results</code> followed by <code>aero-bench site</code> shows the new
numbers.</p>
<noscript><p>The tables of this page are drawn by its script; without JavaScript read the Markdown report
linked above.</p></noscript>
<ul class="lead">{cols}</ul>
{sections}
<h2 id="notes">Notes of the run</h2>
<ul>{notes or "<li>none</li>"}</ul>
"""
