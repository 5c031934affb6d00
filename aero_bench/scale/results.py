"""A sweep's results, read from its trial directories: the table of configurations and the best one.

Per trial (``OUT/trials/<id>/``, an ``aero-bench train`` run directory): its status
(:func:`agents.train.effective_status`; ``stopped early (<scheduler> at step N)`` when the sweep's
scheduler ended it, recorded by the driver in ``OUT/trials/<id>.early_stop.json``), its steps and the
best selection metric of its evaluations on the held-out roads (``best.json``: ``J_RH``, the full
car's ``corner_mean_J_RH``).  Per configuration: the mean of the trials' best values over seeds and
the 95 % Student-t interval of that mean (n - 1 degrees of freedom; none for one seed).  The best
configuration is the lowest mean among the configurations whose every seed completed (among all
configurations with a value when none did), written as a ready training config (``best_config.yml``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json, atomic_write_text

from aero_bench.scale.space import Configuration, SweepSpec, Trial
from aero_bench.scale.trial import EARLY_STOP_REASON

EARLY_STOP_SUFFIX = ".early_stop.json"
#: ``run.json``'s status of a run that stopped itself when Tune ended its trial (:mod:`aero_bench.scale.trial`).
EARLY_STOP_STATUS = f"stopped ({EARLY_STOP_REASON})"


@dataclass(frozen=True)
class TrialOutcome:
    """What a trial's directory says."""

    id: str
    status: str
    timesteps: int
    best: float | None
    wall_s: float

    @property
    def finished(self) -> bool:
        """Completed, or ended by the scheduler: a resumed sweep does not run it again."""
        return self.status == "completed" or self.status.startswith("stopped early")


def early_stop_file(trials_dir: Path, trial_id: str) -> Path:
    return trials_dir / f"{trial_id}{EARLY_STOP_SUFFIX}"


def trial_outcome(trials_dir: Path, trial: Trial, select_key: str) -> TrialOutcome:
    """The outcome of ``trial`` from ``trials_dir`` (``not started`` when it has no directory)."""
    from agents import checkpoints as ck
    from agents.train import effective_status

    rd = trials_dir / trial.id
    if not (rd / "run.json").is_file():
        return TrialOutcome(trial.id, "not started", 0, None, 0.0)
    record = json.loads((rd / "run.json").read_text(encoding="utf-8"))
    status, steps = effective_status(record), int(record.get("num_timesteps", 0))
    stop = early_stop_file(trials_dir, trial.id)
    if status != "completed" and stop.is_file():  # the scheduler ended the trial (and maybe its process)
        marker = json.loads(stop.read_text(encoding="utf-8"))
        status, steps = marker["status"], max(steps, int(marker["timesteps"]))
    elif status == EARLY_STOP_STATUS:  # the run stopped itself at the scheduler's word; no marker yet
        status = "stopped early (scheduler)"
    best = ck.read_pointer(rd, "best")
    value = None if best is None else best.get(select_key, best.get("J_RH"))
    return TrialOutcome(trial.id, status, steps, None if value is None else float(value),
                        float(record.get("wall_s", 0.0)))


def _t_interval(values: list[float]) -> float | None:
    """The 95 % Student-t half-width of the mean of ``values`` (None for fewer than 2)."""
    import numpy as np

    from aero_env.stats import t_halfwidth

    return float(t_halfwidth(np.asarray(values, dtype=float))) if len(values) >= 2 else None


def configuration_rows(configs: list[Configuration], outcomes: dict[str, TrialOutcome],
                       seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """One row per configuration: values, the seeds' best values, mean, 95 % half-width, counts; sorted
    by mean (configurations without a value last)."""
    rows = []
    for c in configs:
        outs = [outcomes[f"{c.id}_seed{s}"] for s in seeds if f"{c.id}_seed{s}" in outcomes]
        vals = [o.best for o in outs if o.best is not None]
        rows.append({"config": c.id, "values": dict(c.values), "trials": len(outs),
                     "completed": sum(o.status == "completed" for o in outs),
                     "stopped_early": sum(o.status.startswith("stopped early") for o in outs),
                     "best_by_seed": {o.id.rsplit("_seed", 1)[1]: o.best for o in outs},
                     "mean": sum(vals) / len(vals) if vals else None, "ci95": _t_interval(vals), "n": len(vals)})
    return sorted(rows, key=lambda r: (r["mean"] is None, r["mean"] if r["mean"] is not None else 0.0))


def best_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The lowest mean among fully completed configurations (else among all with a value)."""
    done = [r for r in rows if r["mean"] is not None and r["completed"] == r["trials"] > 0]
    some = [r for r in rows if r["mean"] is not None]
    pool = done or some
    return min(pool, key=lambda r: r["mean"]) if pool else None


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def render_table(rows: list[dict[str, Any]], select_key: str) -> str:
    """The Markdown table: one row per configuration, best first."""
    keys = list(rows[0]["values"]) if rows else []
    head = ["config", *keys, f"best {select_key}: mean", "± 95 %", "seeds", "completed", "stopped early"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        mean = "n/a" if r["mean"] is None else f"{r['mean']:.4f}"
        ci = "n/a" if r["ci95"] is None or not math.isfinite(r["ci95"]) else f"{r['ci95']:.4f}"
        lines.append("| " + " | ".join([r["config"], *(_cell(r["values"][k]) for k in keys), mean, ci,
                                         f"{r['n']}/{r['trials']}", str(r["completed"]), str(r["stopped_early"])])
                     + " |")
    return "\n".join(lines)


def _csv(rows: list[dict[str, Any]]) -> str:
    keys = list(rows[0]["values"]) if rows else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["config", *keys, "mean", "ci95", "n", "trials", "completed", "stopped_early"])
    for r in rows:
        w.writerow([r["config"], *(r["values"][k] for k in keys), r["mean"], r["ci95"], r["n"], r["trials"],
                    r["completed"], r["stopped_early"]])
    return buf.getvalue()


def write_results(out: Path, spec: SweepSpec, configs: list[Configuration], outcomes: dict[str, TrialOutcome],
                  select_key: str, header: str) -> tuple[str, dict[str, Any] | None]:
    """Write ``results.md``, ``results.csv``, ``results.json`` and ``best_config.yml`` into ``out``;
    return (the Markdown table, the best row or None)."""
    import yaml

    rows = configuration_rows(configs, outcomes, spec.seeds)
    best = best_row(rows)
    table = render_table(rows, select_key)
    note = ("Best J_RH: the lowest value of the selection metric over a trial's evaluations on the held-out "
            f"roads (agents/seeds.py); mean over seeds and the 95 % Student-t interval of the mean. {header}")
    text = f"# Sweep {spec.name} ({spec.algo}, {spec.env_id})\n\n{note}\n\n{table}\n"
    if best is not None:
        text += f"\nBest configuration: {best['config']} ({best['values']}), written to best_config.yml\n"
    atomic_write_text(out / "results.md", text)
    atomic_write_text(out / "results.csv", _csv(rows))
    atomic_write_json(out / "results.json", {"select_key": select_key, "configurations": rows,
                                             "trials": {k: vars(v) for k, v in outcomes.items()},
                                             "best": best})
    if best is not None:
        cfg = next(c for c in configs if c.id == best["config"]).cfg
        ci = "" if best["ci95"] is None else f" ± {best['ci95']:.4f}"
        atomic_write_text(out / "best_config.yml", (
            f"# The best configuration of the sweep {spec.source} ({best['config']}: "
            f"{', '.join(f'{k}={v!r}' for k, v in best['values'].items())}):\n"
            f"# best {select_key} {best['mean']:.4f}{ci} (95 % t interval) over {best['n']} seeds "
            f"after {cfg.n_timesteps} steps.\n"
            f"#   aero-bench train --algo {spec.algo} --config best_config.yml --seed 0\n"
            + yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False, default_flow_style=None)))
    return table, best
