"""Learning curves of training runs: ``python -m agents.plot RUN_DIR... --out curves.png [--iqm]``.

Reads each run's ``eval.csv`` (J_RH on the held-out seeds vs steps and wall time) and draws
road-holding and comfort improvement (%) against env steps and against wall-clock minutes;
optional horizontal reference lines (``--ref hinf-wheelhop=7.1 --ref lqr=9.7``).  With ``--iqm``
the runs of each algorithm (``run.json``'s ``algo``) are drawn as their interquartile mean over
seeds with a 95 % percentile-bootstrap band (:func:`aero_env.stats.bootstrap_ci`, the leaderboard's
statistics), on a common grid of steps and of wall time (each curve interpolated linearly, the grid
ending at the shortest run).  Needs the ``plot`` extra (matplotlib).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agents.callbacks import read_curve


def _label(run: Path) -> str:
    try:
        rec = json.loads((run / "run.json").read_text())
        return f"{rec['algo']} seed {rec['seed']} ({run.name})"
    except (OSError, KeyError, ValueError):
        return run.name


def plot_runs(runs: list[Path], out: Path, refs: dict[str, float] | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharey="row")
    for run in runs:
        rows = read_curve(run)
        if not rows:
            continue
        steps = [int(r["timesteps"]) for r in rows]
        minutes = [float(r["wall_s"]) / 60 for r in rows]
        rh = [float(r["road_holding_improvement_pct"]) for r in rows]
        cf = [float(r["comfort_improvement_pct"]) for r in rows]
        lab = _label(run)
        axes[0, 0].plot(steps, rh, marker=".", label=lab)
        axes[0, 1].plot(minutes, rh, marker=".", label=lab)
        axes[1, 0].plot(steps, cf, marker=".", label=lab)
        axes[1, 1].plot(minutes, cf, marker=".", label=lab)
    for ax in axes[1]:
        ax.axhline(-1.0, ls=":", lw=1, color="red")  # the comfort tolerance of issue 5
    return _finish(fig, axes, refs, "AeroQuarterCar-v0: held-out evaluation during training (J_RH, J_C vs passive)",
                   out)


def _algo(run: Path) -> str:
    try:
        return str(json.loads((run / "run.json").read_text())["algo"])
    except (OSError, KeyError, ValueError):
        return run.name


def iqm_band(xs: list[list[float]], ys: list[list[float]], n: int = 60) -> tuple[list[float], ...]:
    """(grid, IQM, lo, hi) over runs of curves ``ys`` against ``xs``, on ``n`` points from the
    largest first x to the smallest last x (each curve interpolated linearly); 95 % bootstrap band."""
    import numpy as np

    from aero_env.stats import bootstrap_ci

    lo_x, hi_x = max(x[0] for x in xs), min(x[-1] for x in xs)
    grid = np.linspace(lo_x, hi_x, n)
    vals = np.array([np.interp(grid, x, y) for x, y in zip(xs, ys, strict=True)])  # (runs, n)
    est = [bootstrap_ci(vals[:, j], statistic="iqm") for j in range(n)]
    return (list(grid), [e["point"] for e in est], [e["lo"] for e in est], [e["hi"] for e in est])


def plot_iqm(runs: list[Path], out: Path, refs: dict[str, float] | None = None) -> Path:
    """Road holding and comfort (%) of each algorithm's runs: IQM over seeds and its 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[list[dict[str, str]]]] = {}
    for run in runs:
        rows = read_curve(run)
        if rows:
            groups.setdefault(_algo(run), []).append(rows)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharey="row")
    for algo, curves in groups.items():
        for col, xkey, scale in ((0, "timesteps", 1.0), (1, "wall_s", 1 / 60)):
            xs = [[float(r[xkey]) * scale for r in rows] for rows in curves]
            for row, ykey in ((0, "road_holding_improvement_pct"), (1, "comfort_improvement_pct")):
                ys = [[float(r[ykey]) for r in rows] for rows in curves]
                g, m, lo, hi = iqm_band(xs, ys)
                (line,) = axes[row, col].plot(g, m, label=f"{algo} (IQM of {len(curves)} seeds)")
                axes[row, col].fill_between(g, lo, hi, alpha=0.25, color=line.get_color())
    return _finish(fig, axes, refs, "AeroQuarterCar-v0: held-out evaluation during training, IQM over seeds, "
                   "95 % bootstrap band", out)


def _finish(fig, axes, refs, title: str, out) -> Path:
    """The references as lines, the axes' labels, the title; the figure written to ``out`` and closed."""
    import matplotlib.pyplot as plt

    for name, v in (refs or {}).items():
        for ax in axes[0]:
            ax.axhline(v, ls="--", lw=1, color="gray")
            ax.text(ax.get_xlim()[0], v, f" {name}", va="bottom", fontsize=8, color="gray")
    axes[0, 0].set_ylabel("road-holding improvement [%]")
    axes[1, 0].set_ylabel("comfort improvement [%]")
    axes[1, 0].set_xlabel("env steps")
    axes[1, 1].set_xlabel("wall time [min]")
    axes[0, 0].legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def write_curves_csv(runs: list[Path], out: Path) -> Path:
    """Concatenate the runs' ``eval.csv`` (learning curves) into ``out`` with a ``run`` column."""
    import csv
    import io

    from aero_env.provenance import atomic_write_text

    buf = io.StringIO()
    writer = None
    for run in runs:
        with open(Path(run) / "eval.csv", newline="") as f:
            for row in csv.DictReader(f):
                if writer is None:
                    writer = csv.DictWriter(buf, fieldnames=["run", *row.keys()])
                    writer.writeheader()
                writer.writerow({"run": Path(run).name, **row})
    atomic_write_text(out, buf.getvalue())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.plot", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("curves.png"))
    ap.add_argument("--ref", action="append", default=[], help="NAME=PCT reference line (road holding)")
    ap.add_argument("--csv", type=Path, help="also write every run's evaluation rows to one CSV (run column first)")
    ap.add_argument("--iqm", action="store_true", help="each algorithm's IQM over its runs with a 95 %% bootstrap band")
    args = ap.parse_args(argv)
    if args.csv is not None:
        print(write_curves_csv(args.runs, args.csv))
    refs = {}
    for r in args.ref:
        name, _, v = r.partition("=")
        refs[name] = float(v)
    print((plot_iqm if args.iqm else plot_runs)(args.runs, args.out, refs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
