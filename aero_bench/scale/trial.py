"""One sweep trial on a Ray worker: an ordinary ``aero-bench train`` run directory, resumed when it exists.

The trial trains with :func:`agents.train.train` from its configuration's file and seed into
``OUT/trials/<trial id>/`` (the command ``aero-bench train --algo ALGO --config OUT/configs/<c>.yml
--seed S --run-dir OUT/trials/<id>`` does the same).  A directory left by an earlier, ended session
(killed, interrupted, failed) continues from its latest checkpoint (``--resume``); one without a
checkpoint yet starts again.  After each evaluation before the last, the best selection metric so
far (``best_J_RH``, the full car's ``best_corner_mean_J_RH``) is reported to Ray Tune with the step
count (``timesteps``), which the early-stopping schedulers compare; the last evaluation is not
reported, so a scheduler never ends a trial that has finished training.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

#: Ray Tune's time attribute: environment steps.
TIME_ATTR = "timesteps"
#: The stop reason of a trial Tune ends (``run.json``: ``stopped (early stopping)``), when the run gets to
#: record it before its process is ended.
EARLY_STOP_REASON = "early stopping"


def metric_name(select_key: str) -> str:
    """The reported metric of a trial whose runs select by ``select_key``."""
    return f"best_{select_key}"


def _prepare(run_dir: Path) -> Path | None:
    """The directory to ``--resume`` (None: start a new run there); a stale directory without a checkpoint
    is removed (nothing of it can be continued).  A completed run is an error: the driver does not
    schedule finished trials."""
    from agents import checkpoints as ck
    from agents.train import effective_status

    if not (run_dir / "run.json").is_file():
        return None
    status = effective_status(json.loads((run_dir / "run.json").read_text(encoding="utf-8")))
    if status == "completed":
        raise ValueError(f"{run_dir}: the trial has completed already")
    if ck.read_pointer(run_dir, "latest") is None and status != "running":
        shutil.rmtree(run_dir)
        return None
    return run_dir


def run_trial(spec: dict[str, Any]) -> None:
    """Train (or resume) the trial ``spec`` (the driver's :func:`aero_bench.scale.sweep.trial_spec`) and
    report its evaluations to Ray Tune; raises when the run neither completes nor stops at the scheduler's word."""
    from ray import tune

    from agents.train import train

    run_dir, target = Path(spec["run_dir"]), int(spec["target_timesteps"])
    metric = metric_name(spec["select_key"])
    resume = _prepare(run_dir)

    def on_eval(n: int, summary: dict[str, Any], best: float) -> str | None:
        if n >= target:  # the last evaluation: the run is complete, nothing to schedule
            return None
        try:
            tune.report({TIME_ATTR: n, metric: best, spec["select_key"]: float(summary[spec["select_key"]])})
        except SystemExit:  # Tune ends the trial (its scheduler's decision): stop with a checkpoint
            return EARLY_STOP_REASON
        return None

    with open(run_dir.parent / f"{run_dir.name}.log", "a", encoding="utf-8") as log_file:
        def log(msg: str) -> None:
            print(msg, file=log_file, flush=True)

        if resume is None:
            res = train(algo=spec["algo"], config=spec["config_file"], seed=int(spec["seed"]), run_dir=run_dir,
                        progress_bar=False, argv=spec["argv"], log=log, on_eval=on_eval)
        else:
            res = train(resume=resume, progress_bar=False, argv=spec["argv"], log=log, on_eval=on_eval)
    if res.status not in ("completed", f"stopped ({EARLY_STOP_REASON})"):
        print(f"trial {spec['id']}: {res.status}", file=sys.stderr)
        raise RuntimeError(f"trial {spec['id']}: {res.status} at step {res.num_timesteps}")
