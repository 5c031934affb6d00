"""The road-holding / comfort trade-off of the comfort-weighted H-infinity designs (issue 13).

``python -m baselines.comfort_tradeoff`` (or :func:`run`, which ``aero-bench figures`` calls for
``docs/baselines.md``): families of designs, ``hinf-wheelhop``'s two weights plus a comfort row W3 T_c
(:mod:`baselines.hinf`), over the comfort weight's gain, synthesised (slycot) and each run in the real
simulation (saturation included) at the nominal condition with :func:`aero_env.evaluation.evaluate_policy`
(batched over the road seeds).  The families (:data:`FAMILIES`) differ in the comfort weight's band:

``accel >3 Hz``
    W3 = g H2OL(s) HP(s), HP a 2nd-order high-pass at 3 Hz (:func:`baselines.hinf._w3_accel`): a ceiling on
    the closed loop's chassis acceleration |H2CL| above the body mode.  ``hinf-comfort`` is in this family.
``accel >0.5 Hz``
    the same with the corner at 0.5 Hz (the body mode weighted too).
``flat 0-20 Hz``
    the flat weight on T_c over the whole band (:func:`baselines.hinf._w3_flat`, Fig. 7's
    |H2CL| <= |H2OL| read literally).

The pick (:func:`pick`): every design of the sweep with comfort >= 0 at the nominal condition is run on
the paper's grid (the nine rows of Tables V-VII, seven distinct conditions,
:data:`aero_env.paper_results.PAPER_TABLES`, the conditions of leaderboard suite v1); the shipped
``hinf-comfort`` is the one with comfort >= 0 at all of them and the best nominal road holding.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from aero_env.paper_results import PAPER_NOMINAL, PAPER_TABLES

#: family -> (comfort weight, its fixed parameters, the comfort gains swept)
FAMILIES: dict[str, tuple[str, dict[str, float], tuple[float, ...]]] = {
    "accel >3 Hz": ("accel", {"hp_hz": 3.0},
                    (0.5, 1.0, 1.5, 1.6, 1.7, 1.75, 1.8, 1.85, 1.9, 2.0, 2.2, 2.5, 3.0, 4.0)),
    "accel >0.5 Hz": ("accel", {"hp_hz": 0.5}, (0.4, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0)),
    "flat 0-20 Hz": ("flat", {"lift": 1.3, "lift_hz": 0.02, "step": 1.06, "step_hz": 8.0, "comfort_band_hz": 26.0},
                     (0.3, 0.5, 0.7, 1.0, 1.5)),
}
SHIPPED_FAMILY = "accel >3 Hz"
TABLES = ("V", "VI", "VII")  # the quarter car's tables
PAPER_POINT = PAPER_TABLES["V"]["rows"][PAPER_NOMINAL["speed_kmh"]][:2]  # (RH %, comfort %) at nominal


def family_design(family: str, gain: float):
    """The :class:`baselines.hinf.HinfDesign` of ``family`` at comfort gain ``gain``."""
    from baselines import hinf

    kind, fixed, _ = FAMILIES[family]
    w3 = hinf._w3_accel if kind == "accel" else hinf._w3_flat
    params = {**hinf.WHEELHOP_PARAMS, **fixed, "comfort_gain": float(gain)}
    return replace(hinf.DESIGNS["hinf-comfort"], name="hinf-comfort", params=params, w3=w3)


def grid_conditions() -> list[tuple[str, dict[str, float]]]:
    """The seven distinct conditions of Tables V-VII: (label, condition keywords), nominal first."""
    out: dict[tuple[float, float, float], str] = {}
    for t in TABLES:
        vary = PAPER_TABLES[t]["vary"]
        for v in PAPER_TABLES[t]["rows"]:
            cond = {**PAPER_NOMINAL, vary: float(v)}
            key = (cond["speed_kmh"], cond["iri"], cond["airfoil_area"])
            out.setdefault(key, "nominal" if cond == PAPER_NOMINAL else f"{vary} {v:g}")
    items = [(lab, dict(zip(("speed_kmh", "iri", "airfoil_area"), k, strict=True))) for k, lab in out.items()]
    return sorted(items, key=lambda it: it[0] != "nominal")


def _summary(policy, seeds: list[int], env_kwargs: dict[str, Any]) -> dict[str, float]:
    from aero_env.evaluation import evaluate_policy, summarize

    return summarize(evaluate_policy(policy, seeds, env_kwargs))


def evaluate_controller(K: dict[str, Any], seeds: list[int], env_kwargs: dict[str, Any]) -> dict[str, float]:
    """Time-domain summary of the continuous controller ``K`` (Tustin at the env's rate)."""
    from baselines.hinf import HinfComfortPolicy

    return _summary(HinfComfortPolicy(controller=K), seeds, env_kwargs)


def sweep(seeds: list[int], duration_s: float, log=print) -> dict[str, list[dict[str, Any]]]:
    """Every family's designs: synthesis figures, the nominal time-domain summary and the continuous loop's
    (no saturation) J_RH, J_C (:func:`baselines.analysis.continuous_hinf_indices`)."""
    from baselines import hinf
    from baselines.analysis import continuous_hinf_indices

    out: dict[str, list[dict[str, Any]]] = {}
    for family, (_, _, gains) in FAMILIES.items():
        rows = []
        for g in gains:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FutureWarning)
                K = hinf.synthesize(family_design(family, g))
            s = evaluate_controller(K, seeds, {**PAPER_NOMINAL, "duration_s": duration_s})
            rows.append({"gain": g, "K": K, "nominal": s, "linear": continuous_hinf_indices(K)})
            log(f"{family:14s} gain {g:5.2f}: gamma {K['gamma']:.4f}, RH {s['road_holding_improvement_pct']:+6.2f} %, "
                f"comfort {s['comfort_improvement_pct']:+6.2f} %, saturation {s['alpha_saturation_fraction']:.2f}")
        out[family] = rows
    return out


def paper_point_position(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """Where the paper's nominal point lies against one family's curve: (the curve's best road holding at the
    paper's comfort, its best comfort at the paper's road holding), piecewise-linear along the curve
    (NaN outside its range)."""
    c = np.array([r["nominal"]["comfort_improvement_pct"] for r in rows])
    rh = np.array([r["nominal"]["road_holding_improvement_pct"] for r in rows])

    def along(x, y, x0):  # the best (largest) y where the polyline crosses x = x0
        ys = [y[i] + (y[i + 1] - y[i]) * (x0 - x[i]) / (x[i + 1] - x[i]) for i in range(len(x) - 1)
              if min(x[i], x[i + 1]) <= x0 <= max(x[i], x[i + 1]) and x[i + 1] != x[i]]
        return float(max(ys)) if ys else float("nan")

    return along(c, rh, PAPER_POINT[1]), along(rh, c, PAPER_POINT[0])


def grid(K: dict[str, Any], seeds: list[int], duration_s: float) -> dict[str, dict[str, float]]:
    """Time-domain summaries of ``K`` at every condition of :func:`grid_conditions`."""
    return {lab: evaluate_controller(K, seeds, {**c, "duration_s": duration_s}) for lab, c in grid_conditions()}


def pick(curve: dict[str, list[dict[str, Any]]], seeds: list[int], duration_s: float,
         log=print) -> dict[str, Any] | None:
    """The design with comfort >= 0 at every grid condition and the best nominal road holding (or None).

    Runs the grid for every design (of every family) whose nominal comfort is >= 0, best road holding
    first, and stops at the first that passes everywhere; returns ``{"family", "gain", "K", "grid"}``.
    """
    cands = [(fam, r) for fam, rows in curve.items() for r in rows if r["nominal"]["comfort_improvement_pct"] >= 0.0]
    cands.sort(key=lambda fr: -fr[1]["nominal"]["road_holding_improvement_pct"])
    for fam, r in cands:
        g = grid(r["K"], seeds, duration_s)
        worst = min(g.items(), key=lambda kv: kv[1]["comfort_improvement_pct"])
        log(f"candidate {fam} gain {r['gain']:g}: worst comfort {worst[1]['comfort_improvement_pct']:+.2f} % "
            f"({worst[0]})")
        r["grid"] = g
        if worst[1]["comfort_improvement_pct"] >= 0.0:
            return {"family": fam, "gain": r["gain"], "K": r["K"], "grid": g}
    return None


def tables_rows(g: dict[str, dict[str, float]]) -> list[tuple[str, str, float, float, float, float]]:
    """(table, row label, our RH, our comfort, paper RH, paper comfort) for the nine rows of Tables V-VII."""
    by_cond = {tuple(c[k] for k in ("speed_kmh", "iri", "airfoil_area")): lab for lab, c in grid_conditions()}
    out = []
    for t in TABLES:
        vary = PAPER_TABLES[t]["vary"]
        for v, (rh, cf, _) in PAPER_TABLES[t]["rows"].items():
            cond = {**PAPER_NOMINAL, vary: float(v)}
            s = g[by_cond[tuple(cond[k] for k in ("speed_kmh", "iri", "airfoil_area"))]]
            out.append((t, f"{vary} = {v:g}", s["road_holding_improvement_pct"], s["comfort_improvement_pct"], rh, cf))
    return out


def rms_distance(rows) -> tuple[float, float]:
    """RMS over the nine rows of (ours - paper), road holding and comfort [points]."""
    a = np.array([(r[2] - r[4], r[3] - r[5]) for r in rows])
    return float(np.sqrt((a[:, 0] ** 2).mean())), float(np.sqrt((a[:, 1] ** 2).mean()))


def tables_markdown(g: dict[str, dict[str, float]], name: str = "hinf-comfort") -> list[str]:
    """Tables V-VII layout: ours beside the paper's, and the RMS distances."""
    rows = tables_rows(g)
    L = [f"| Table | row | {name} RH % | paper RH % | {name} comfort % | paper comfort % |",
         "|---|---|---|---|---|---|"]
    L += [f"| {t} | {lab} | {rh:+.2f} | {prh:+.2f} | {cf:+.2f} | {pcf:+.2f} |" for t, lab, rh, cf, prh, pcf in rows]
    d_rh, d_c = rms_distance(rows)
    L += ["", f"RMS distance to the paper over the nine rows: **{d_rh:.2f} points road holding, {d_c:.2f} points "
              f"comfort** (issue 13's target: at most 1 point each)."]
    return L


def fig_tradeoff(path: Path, curve: dict[str, list[dict[str, Any]]], marks: dict[str, tuple[float, float]],
                 shipped: tuple[float, float] | None) -> None:
    """Road-holding vs comfort improvement at nominal for every family; the paper's point and ``marks``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for fam, rows in curve.items():
        x = [r["nominal"]["comfort_improvement_pct"] for r in rows]
        y = [r["nominal"]["road_holding_improvement_pct"] for r in rows]
        ax.plot(x, y, "o-", ms=4, label=f"W3 {fam} (gain {rows[0]['gain']:g}..{rows[-1]['gain']:g})")
    ax.plot(*PAPER_POINT[::-1], "k*", ms=14, label=f"paper H-inf, Table V (+{PAPER_POINT[0]}, +{PAPER_POINT[1]})")
    for lab, (rh, cf) in marks.items():
        ax.plot(cf, rh, "s", ms=9, mfc="none", mew=2, label=lab)
    if shipped is not None:
        ax.plot(shipped[1], shipped[0], "D", ms=10, color="crimson", label="hinf-comfort (shipped)")
    ax.axvline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("comfort improvement % (nominal, H2 reading)")
    ax.set_ylabel("road-holding improvement %")
    ax.set_title("Comfort-weighted H-infinity designs in simulation (saturation included)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(seeds: list[int], duration_s: float, fig_path: Path | None, log=print) -> dict[str, Any]:
    """Sweep, pick, the wheel-hop reference, the figure; returns everything the report needs."""
    from baselines.policies import make_policy

    curve = sweep(seeds, duration_s, log)
    best = pick(curve, seeds, duration_s, log)
    wh = _summary(make_policy("hinf-wheelhop"), seeds, {**PAPER_NOMINAL, "duration_s": duration_s})
    marks = {"hinf-wheelhop": (wh["road_holding_improvement_pct"], wh["comfort_improvement_pct"])}
    shipped = None
    if best is not None:
        s = best["grid"]["nominal"]
        shipped = (s["road_holding_improvement_pct"], s["comfort_improvement_pct"])
    if fig_path is not None:
        fig_tradeoff(fig_path, curve, marks, shipped)
    return {"curve": curve, "best": best, "marks": marks, "seeds": seeds, "duration_s": duration_s}


def report(res: dict[str, Any]) -> list[str]:
    """Plain-text numbers of :func:`run` (the command's output)."""
    L = []
    best = res["best"]
    if best is None:
        L.append("no design of the sweep has comfort >= 0 at every grid condition")
        return L
    L.append(f"picked: family {best['family']!r}, comfort_gain {best['gain']:g}, gamma {best['K']['gamma']:.4f}")
    for lab, s in best["grid"].items():
        L.append(f"  {lab:18s} RH {s['road_holding_improvement_pct']:+6.2f} %  "
                 f"comfort {s['comfort_improvement_pct']:+6.2f} %  saturation {s['alpha_saturation_fraction']:.2f}")
    L += tables_markdown(best["grid"])
    return L


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.comfort_tradeoff", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--figure", default="results/figures/fig_hinf_comfort_tradeoff.png",
                   help="PNG path (default results/figures/...; docs/figures/ from the repository root refreshes docs)")
    args = p.parse_args(argv)
    if args.seeds < 1 or not (math.isfinite(args.duration_s) and args.duration_s > 0):
        p.error(f"--seeds must be >= 1 and --duration-s > 0, got {args.seeds}, {args.duration_s}")
    t0 = time.perf_counter()
    res = run(list(range(args.first_seed, args.first_seed + args.seeds)), args.duration_s, Path(args.figure))
    print("\n".join(report(res)))
    print(f"wrote {args.figure} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
