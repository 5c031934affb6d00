"""The figures: the comfort - road-holding trade-off (the paper's Figs. 9-11 layout) and the scores.

matplotlib is imported only here, when a figure is drawn (:func:`matplotlib_available`).
"""

from __future__ import annotations

import importlib.util
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aero_env import ENV_ID
from aero_env.provenance import atomic_write_bytes

from aero_bench.leaderboard.aggregate import ranked
from aero_bench.leaderboard.paper import PAPER_TABLES, VARY_LABEL, paper_row, tables_label
from aero_bench.leaderboard.suite import Suite, SuiteTable


def matplotlib_available() -> bool:
    """Whether matplotlib (the ``plot`` extra) is installed."""
    return importlib.util.find_spec("matplotlib") is not None


def _save_figure(fig, path: Path) -> None:
    """Render ``fig`` to PNG and write it atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


MARKERS = "osD^v<>PXh*"


def _points(summary: dict[str, Any], policy: str, table: SuiteTable) -> tuple[np.ndarray, ...]:
    """(RH, comfort, RH error bars, comfort error bars) of ``policy`` over ``table``'s conditions."""
    per = summary["policies"][policy]["conditions"]
    xs = [per[c]["road_holding_improvement_pct"] for c in table.conditions]
    ys = [per[c]["comfort_improvement_pct"] for c in table.conditions]
    x = np.array([e["point"] for e in xs])
    y = np.array([e["point"] for e in ys])
    xerr = np.array([[e["point"] - e["lo"] for e in xs], [e["hi"] - e["point"] for e in xs]])
    yerr = np.array([[e["point"] - e["lo"] for e in ys], [e["hi"] - e["point"] for e in ys]])
    return x, y, xerr, yerr


def _limits(xs: list[float], ys: list[float]) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits around the points (and the origin) with an 8 % + 0.3 margin."""
    px = 0.08 * (max(xs) - min(xs)) + 0.3
    py = 0.08 * (max(ys) - min(ys)) + 0.3
    return (min(xs) - px, max(xs) + px), (min(ys) - py, max(ys) + py)


def _tradeoff_panel(ax, summary: dict[str, Any], suite: Suite, t: SuiteTable, pols: Sequence[str],
                    focus: Sequence[str]) -> None:
    """One panel: every policy over the conditions of table ``t``, the paper's points, scaled to ``focus``."""
    vals = [getattr(suite.condition(c), t.vary) for c in t.conditions]
    points = {p: _points(summary, p, t) for p in pols}
    in_x, in_y = [0.0], [0.0]
    for p in focus:
        x, y, xerr, yerr = points[p]
        in_x += list(x - xerr[0]) + list(x + xerr[1])
        in_y += list(y - yerr[0]) + list(y + yerr[1])
    rows = [(r, v) for r, v in ((paper_row(t.paper_table, v), v) for v in vals) if r is not None]
    in_x += [r[0] for r, _ in rows]
    in_y += [r[1] for r, _ in rows]
    xlim, ylim = _limits(in_x, in_y)
    for k, p in enumerate(pols):
        x, y, xerr, yerr = points[p]
        off = not np.any((x >= xlim[0]) & (x <= xlim[1]) & (y >= ylim[0]) & (y <= ylim[1]))
        lab = p + (f" (off-scale: RH {x.mean():+.0f} %, comfort {y.mean():+.0f} %)" if off else "")
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, marker=MARKERS[k % len(MARKERS)], ms=5, lw=1, capsize=2,
                    label=lab, color=f"C{k % 10}")
        if not off:
            for xi, yi, v in zip(x, y, vals, strict=True):
                ax.annotate(f"{v:g}", (xi, yi), textcoords="offset points", xytext=(3, 3), fontsize=6,
                            color=f"C{k % 10}")
    if rows:
        paper_label = f"paper H∞ ({tables_label([x.paper_table for x in suite.tables]) or 'Tables V-VII'})"
        ax.plot([r[0] for r, _ in rows], [r[1] for r, _ in rows], "k*--", ms=9, lw=1, label=paper_label)
        for r, v in rows:
            ax.annotate(f"{v:g}", (r[0], r[1]), textcoords="offset points", xytext=(4, -9), fontsize=7)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    label, unit = VARY_LABEL[t.vary][0], VARY_LABEL[t.vary][1].split("} ")[-1]
    fig_no = PAPER_TABLES[t.paper_table]["figure"] if t.paper_table else None
    cf = (f" (cf. Fig. {fig_no}, Table {t.paper_table})" if fig_no
          else f" (cf. Table {t.paper_table})" if t.paper_table else "")
    ax.set_title(f"{label} [{unit}]{cf}", fontsize=10)
    ax.set_xlabel("road-holding improvement [%]")
    ax.set_ylabel("comfort improvement [%]")
    ax.grid(alpha=0.3)


def tradeoff_figure(summary: dict[str, Any], suite: Suite, path: Path, focus: Sequence[str] | None = None) -> None:
    """Comfort vs road-holding improvement, one point per policy per condition, one panel per table.

    The axes are scaled to the ``focus`` policies (the airfoil ones) and the paper's points;
    a policy outside that range (e.g. a damper reference far off) is marked "off-scale".
    """
    from matplotlib.figure import Figure

    tables = list(suite.tables) or [SuiteTable("all", None, "speed_kmh", tuple(c.id for c in suite.conditions))]
    fig = Figure(figsize=(5.4 * len(tables), 4.8))
    axes = fig.subplots(1, len(tables), squeeze=False)[0]
    pols = ranked(summary)
    focus = [p for p in (focus or pols) if p in pols] or pols
    for ax, t in zip(axes, tables, strict=True):
        _tradeoff_panel(ax, summary, suite, t, pols, focus)
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(4, len(labels)), bbox_to_anchor=(0.5, -0.02))
    conv = suite.env.get("metric_convention", "H2")
    what = " (front-left corner)" if suite.env_id != ENV_ID else ""
    fig.suptitle(f"Comfort - road holding trade-off{what} (mean [95 % CI] over roads), suite v{suite.version}"
                 f"{', ' + suite.env_id if suite.multi_vehicle or suite.env_id != ENV_ID else ''}, "
                 f"metric_convention {conv}", fontsize=10)
    fig.subplots_adjust(bottom=0.16 + 0.035 * math.ceil(len(labels) / 4))
    _save_figure(fig, path)


def score_figure(summary: dict[str, Any], path: Path, title: str | None = None) -> None:
    """The score of every policy with its 95 % interval, best at the top."""
    from matplotlib.figure import Figure

    pols = ranked(summary)[::-1]
    pts = np.array([summary["policies"][p]["score"]["point"] for p in pols])
    lo = np.array([summary["policies"][p]["score"]["lo"] for p in pols])
    hi = np.array([summary["policies"][p]["score"]["hi"] for p in pols])
    fig = Figure(figsize=(6.5, 0.45 * len(pols) + 1.4))
    ax = fig.subplots()
    ax.barh(np.arange(len(pols)), pts, xerr=[pts - lo, hi - pts], color="C0", alpha=0.8, capsize=3)
    ax.set_yticks(np.arange(len(pols)), pols)
    ax.axvline(0, color="k", lw=0.8)
    norm = summary["score_kind"] == "normalised"
    if norm:
        ax.axvline(1, color="C3", lw=0.8, ls="--", label=summary["reference_policy"])
        ax.legend(fontsize=8)
    ax.set_xlabel(f"normalised score (passive 0, {summary['reference_policy']} 1)" if norm
                  else "road-holding improvement [%] (raw: reference absent)")
    ax.set_title(title or "Leaderboard score, mean [95 % bootstrap CI]", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    _save_figure(fig, path)
