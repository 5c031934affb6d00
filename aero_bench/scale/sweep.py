"""``aero-bench sweep``: a hyperparameter sweep on Ray Tune, each trial an ``aero-bench train`` run.

::

    aero-bench sweep --config configs/sweeps/ppo_nominal.yml [--num-samples N] [--timesteps T]
                     [--scheduler none|asha|median] [--max-trials N] [--address ADDR] [--out DIR] [--resume]

The sweep file (:mod:`aero_bench.scale.space`) is validated and every configuration checked as a
training config before Ray starts.  The output directory (default ``runs/sweeps/<file stem>``):

=========================  ===================================================================
``sweep.yml``              the sweep file as given
``sweep.json``             what the sweep is: the file's sha256, the options that fix its
                           configurations (``--num-samples``, ``--timesteps``), every
                           configuration's values, the trials, versions and commit, the sessions
``configs/<c>.yml``        each configuration as a training config (rl-zoo3 format)
``trials/<c>_seed<s>/``    each trial's ``aero-bench train`` run directory (``run.json``,
                           ``eval.csv``, ``best/``, checkpoints); ``<id>.log`` its log
``tune/session-<k>/``      Ray Tune's experiment directory of each session
``results.md|csv|json``    the table of configurations (:mod:`aero_bench.scale.results`)
``best_config.yml``        the best configuration as a ready training config
=========================  ===================================================================

``--resume`` continues the sweep in ``--out`` (its ``sweep.yml`` unless ``--config`` names the same
file): finished trials (completed, or stopped early by the scheduler) are not run again; the others
continue from their run directories' latest checkpoints (or start again without one), in a new
Tune session.  The scheduler's decisions are made among the trials of one session.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json, atomic_write_text, git_commit, package_versions

from aero_bench.scale.results import TrialOutcome, early_stop_file, trial_outcome, write_results
from aero_bench.scale.space import SCHEDULERS, Configuration, SweepSpec, Trial, configurations, load_sweep, trials
from aero_bench.scale.trial import TIME_ATTR, metric_name, run_trial

DEFAULT_ROOT = Path("runs") / "sweeps"
STATE_FILE = "sweep.json"


def default_out(config: str | None) -> Path:
    """``runs/sweeps/<stem of the sweep file>`` (relative to the working directory)."""
    return DEFAULT_ROOT / Path(config or "sweep").stem


def _trainable(config: dict[str, Any]) -> None:
    """The Ray Tune trainable: one trial (``config["trial"]``, :func:`trial_spec`)."""
    run_trial(config["trial"])


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """A validated sweep request (nothing written yet)."""

    spec: SweepSpec
    configs: list[Configuration]
    trials: list[Trial]
    out: Path
    num_samples: int
    timesteps: int | None
    max_trials: int | None

    @property
    def selected(self) -> list[Trial]:
        """The trials this session may run: the first ``max_trials`` (all without it)."""
        return self.trials if self.max_trials is None else self.trials[: self.max_trials]

    @property
    def select_key(self) -> str:
        from agents.train import selection_metric

        return selection_metric(self.configs[0].cfg)


def _check_resume(out: Path, config: str | None, num_samples: int | None, timesteps: int | None) -> tuple[str, dict]:
    """(the sweep file to load, the recorded state) of the sweep in ``out``; ValueError naming what differs."""
    import hashlib

    state_path = out / STATE_FILE
    if not state_path.is_file():
        raise ValueError(f"--resume: no {STATE_FILE} in {str(out)!r} (not a sweep directory; "
                         "start it without --resume)")
    state = json.loads(state_path.read_text(encoding="utf-8"))
    if config is not None and hashlib.sha256(Path(config).read_bytes()).hexdigest() != state["sha256"]:
        raise ValueError(f"--config {config!r} is not the sweep file of {str(out)!r} (its copy: {out / 'sweep.yml'}); "
                         "resume without --config, or start the changed sweep in another --out")
    if num_samples is not None and num_samples != state["num_samples"]:
        raise ValueError(f"--num-samples {num_samples}: the sweep in {str(out)!r} has {state['num_samples']} "
                         "(its configurations are fixed); leave it out to resume")
    if timesteps is not None and timesteps != state["timesteps"]:
        raise ValueError(f"--timesteps {timesteps}: the sweep in {str(out)!r} has {state['timesteps']}; "
                         "leave it out to resume")
    return str(out / "sweep.yml"), state


def plan_sweep(config: str | None, num_samples: int | None = None, timesteps: int | None = None,
               out: str | Path | None = None, resume: bool = False, scheduler: str | None = None,
               max_trials: int | None = None) -> SweepPlan:
    """Validate every input of :func:`run_sweep` (the file, every configuration, every seed, the output)."""
    from agents.seeds import check_train_seed

    if config is None and (not resume or out is None):
        raise ValueError("sweep needs --config FILE (or --resume with --out DIR)")
    for name, v in (("--num-samples", num_samples), ("--timesteps", timesteps), ("--max-trials", max_trials)):
        if v is not None and v < 1:
            raise ValueError(f"{name} must be >= 1, got {v}")
    out_dir = Path(out) if out is not None else default_out(config)
    state = None
    if resume:
        source, state = _check_resume(out_dir, config, num_samples, timesteps)
        num_samples, timesteps = state["num_samples"], state["timesteps"]
    else:
        if out_dir.exists() and any(out_dir.iterdir()):
            raise ValueError(f"--out {str(out_dir)!r} exists and is not empty: continue that sweep with --resume, "
                             "or choose another --out")
        source = config
    spec = load_sweep(source, scheduler=scheduler)
    if state is not None:
        spec = dataclasses.replace(spec, source=state["source"])
    configs = configurations(spec, num_samples, timesteps)
    for c in configs:
        for s in spec.seeds:
            try:
                check_train_seed(s, c.cfg.n_envs)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{spec.source}: sweep.seeds: {e}") from None
    return SweepPlan(spec, configs, trials(configs, spec.seeds), out_dir.resolve(),
                     spec.num_samples if num_samples is None else num_samples, timesteps, max_trials)


def _write_new(plan: SweepPlan, command: str) -> None:
    """The sweep's directory: the file, its state, one training config per configuration."""
    import yaml

    out = plan.out
    (out / "configs").mkdir(parents=True, exist_ok=True)
    (out / "trials").mkdir(exist_ok=True)
    shutil.copyfile(plan.spec.source, out / "sweep.yml")
    for c in plan.configs:
        atomic_write_text(out / "configs" / f"{c.id}.yml", (
            f"# configuration {c.id} of the sweep {plan.spec.source}: "
            f"{', '.join(f'{k}={v!r}' for k, v in c.values.items())}\n"
            + yaml.safe_dump(c.cfg.to_yaml_dict(), sort_keys=False, default_flow_style=None)))
    atomic_write_json(out / STATE_FILE, {
        "schema": 1, "source": plan.spec.source, "name": plan.spec.name, "sha256": plan.spec.sha256,
        "algo": plan.spec.algo, "env_id": plan.spec.env_id, "num_samples": plan.num_samples,
        "timesteps": plan.timesteps, "seeds": list(plan.spec.seeds), "select_key": plan.select_key,
        "configurations": {c.id: c.values for c in plan.configs}, "trials": [t.id for t in plan.trials],
        "command": command, "versions": package_versions(), "commit": git_commit(), "sessions": [],
    })


def _record_session(out: Path, session: dict[str, Any]) -> None:
    state = json.loads((out / STATE_FILE).read_text(encoding="utf-8"))
    state["sessions"].append(session)
    atomic_write_json(out / STATE_FILE, state)


def trial_spec(plan: SweepPlan, t: Trial, argv: Sequence[str]) -> dict[str, Any]:
    """What a worker needs to run trial ``t`` (plain data: it travels to the cluster)."""
    return {"id": t.id, "algo": plan.spec.algo, "config_file": str(plan.out / "configs" / f"{t.config.id}.yml"),
            "seed": t.seed, "run_dir": str(plan.out / "trials" / t.id), "target_timesteps": t.config.cfg.n_timesteps,
            "select_key": plan.select_key, "argv": list(argv)}


def _scheduler(plan: SweepPlan, tune):
    """The Tune scheduler of ``plan.spec.scheduler`` (None for ``none``): by the best selection metric so far."""
    spec = plan.spec
    if spec.scheduler == "none":
        return None
    max_t = max(c.cfg.n_timesteps for c in plan.configs)
    grace = spec.grace_period if spec.grace_period is not None else plan.configs[0].cfg.run.eval_freq
    if grace > max_t:
        raise ValueError(f"{spec.source}: sweep.grace_period {grace} is more than the trials' {max_t} steps")
    metric = metric_name(plan.select_key)
    if spec.scheduler == "asha":
        from ray.tune.schedulers import ASHAScheduler

        return ASHAScheduler(time_attr=TIME_ATTR, metric=metric, mode="min", max_t=max_t, grace_period=grace,
                             reduction_factor=spec.reduction_factor)
    from ray.tune.schedulers import MedianStoppingRule, TrialScheduler

    class _MedianStopping(MedianStoppingRule):
        """Tune's median stopping rule without its time sharing: with too few other trials to compare, it
        pauses a trial once when others wait, and a paused function trial restarts from its last
        checkpoint (steps done again); here it continues."""

        def _on_insufficient_samples(self, tune_controller, trial, time):
            return TrialScheduler.CONTINUE

    return _MedianStopping(time_attr=TIME_ATTR, metric=metric, mode="min", grace_period=grace)


def _callback(plan: SweepPlan, tune, log: Callable[[str], None]):
    """A Tune callback: a line per ended trial; a scheduler's stop recorded in ``trials/<id>.early_stop.json``."""
    trials_dir = plan.out / "trials"
    by_id = {t.id: t for t in plan.trials}

    class _Progress(tune.Callback):
        def on_trial_complete(self, iteration, trials, trial, **info):
            tid = trial.config["trial"]["id"]
            got = trial_outcome(trials_dir, by_id[tid], plan.select_key)
            if got.status != "completed" and plan.spec.scheduler != "none":
                n = int((trial.last_result or {}).get(TIME_ATTR, got.timesteps))
                atomic_write_json(early_stop_file(trials_dir, tid), {
                    "trial": tid, "status": f"stopped early ({plan.spec.scheduler} at step {n})", "timesteps": n})
                got = trial_outcome(trials_dir, by_id[tid], plan.select_key)
            best = "n/a" if got.best is None else f"{got.best:.4f}"
            log(f"  trial {tid}: {got.status}, {got.timesteps} steps, best {plan.select_key} {best}")

        def on_trial_error(self, iteration, trials, trial, **info):
            tid = trial.config["trial"]["id"]
            log(f"  trial {tid}: FAILED (see {trials_dir / tid}.log and {trials_dir / tid}/run.json)")

    return _Progress()


def _run_tune(plan: SweepPlan, todo: list[Trial], argv: Sequence[str], address: str | None,
              log: Callable[[str], None]) -> str:
    """Run ``todo`` as one Tune session; return the session's name."""
    from aero_bench.scale.cluster import cluster_cpus, ray_session

    tune_dir = plan.out / "tune"
    session = f"session-{1 + len(list(tune_dir.glob('session-*'))) if tune_dir.exists() else 1}"
    with ray_session(address, "aero-bench sweep", tune=True) as ray:
        from ray import tune

        log(f"  ray: {len(todo)} trials on {cluster_cpus(ray)} CPUs (1 CPU each); Tune session {tune_dir / session}")
        scheduler = _scheduler(plan, tune)
        tuner = tune.Tuner(
            tune.with_resources(_trainable, {"cpu": 1}),
            param_space={"trial": tune.grid_search([trial_spec(plan, t, argv) for t in todo])},
            tune_config=tune.TuneConfig(
                # a worker process runs trial after trial (no new imports) unless a scheduler may end
                # trials: Tune ends a stopped trial's process, and reusing it would race that stop
                scheduler=scheduler, num_samples=1, reuse_actors=scheduler is None,
                trial_name_creator=lambda tr: tr.config["trial"]["id"],
                trial_dirname_creator=lambda tr: tr.config["trial"]["id"]),
            run_config=tune.RunConfig(storage_path=str(tune_dir), name=session, verbose=0,
                                      callbacks=[_callback(plan, tune, log)],
                                      failure_config=tune.FailureConfig(max_failures=0)))
        tuner.fit()
    return session


def run_sweep(config: str | None = None, num_samples: int | None = None, timesteps: int | None = None,
              address: str | None = None, out: str | Path | None = None, resume: bool = False,
              scheduler: str | None = None, max_trials: int | None = None, argv: Sequence[str] = (),
              log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or resume) a sweep; see the module docstring.  Returns ``out``, ``outcomes`` (trial id ->
    :class:`TrialOutcome`), ``table`` (Markdown), ``best`` (the best row or None), ``ran`` (the trial ids
    this session ran), ``wall_s``."""
    from aero_bench.scale.cluster import require_ray

    require_ray("aero-bench sweep", tune=True)  # before any work
    t0 = time.perf_counter()
    plan = plan_sweep(config, num_samples, timesteps, out, resume, scheduler, max_trials)
    command = " ".join(["aero-bench", *argv])
    if not resume:
        _write_new(plan, command)
    trials_dir = plan.out / "trials"
    before = {t.id: trial_outcome(trials_dir, t, plan.select_key) for t in plan.selected}
    todo = [t for t in plan.selected if not before[t.id].finished]
    log(f"sweep {plan.spec.name} ({plan.spec.algo}, {plan.spec.env_id}): {len(plan.configs)} configurations x "
        f"{len(plan.spec.seeds)} seeds = {len(plan.trials)} trials of {plan.configs[0].cfg.n_timesteps} steps"
        f"{f', the first {len(plan.selected)} in this run' if max_trials else ''}; scheduler {plan.spec.scheduler}; "
        f"{len(plan.selected) - len(todo)} finished, {len(todo)} to run -> {plan.out}")
    session = None
    if todo:
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        session = _run_tune(plan, todo, ["aero-bench", *argv], address, log)
        _record_session(plan.out, {"name": session, "command": command, "started": started,
                                   "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "trials": [t.id for t in todo],
                                   "wall_s": round(time.perf_counter() - t0, 2), "address": address})
    outcomes: dict[str, TrialOutcome] = {t.id: trial_outcome(trials_dir, t, plan.select_key) for t in plan.trials}
    wall = time.perf_counter() - t0
    header = (f"{sum(o.finished for o in outcomes.values())} of {len(plan.trials)} trials finished; "
              f"this run: {len(todo)} trials in {wall:.0f} s wall.")
    table, best = write_results(plan.out, plan.spec, plan.configs, outcomes, plan.select_key, header)
    log("")
    log(table)
    if best is not None:
        log(f"\nbest configuration {best['config']}: {best['values']}; wrote {plan.out / 'best_config.yml'}")
    log(f"wrote {plan.out}/results.md, results.csv, results.json")
    return {"out": plan.out, "outcomes": outcomes, "table": table, "best": best, "ran": [t.id for t in todo],
            "wall_s": wall, "session": session, "plan": plan}


# ---------------------------------------------------------------------- CLI
def _at_least_one(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {v}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``sweep`` subcommand's options."""
    p.add_argument("--config", help="sweep file: a training config plus a 'sweep' section, e.g. "
                                    "configs/sweeps/ppo_nominal.yml (with --resume: default the copy in --out)")
    p.add_argument("--num-samples", type=_at_least_one, default=None,
                   help="draws of the random dimensions per grid point (default: the file's num_samples)")
    p.add_argument("--timesteps", type=_at_least_one, default=None,
                   help="training steps of every trial (default: the file's n_timesteps)")
    p.add_argument("--scheduler", choices=SCHEDULERS, default=None,
                   help="early stopping by the best J_RH so far (default: the file's scheduler, else none)")
    p.add_argument("--max-trials", type=_at_least_one, default=None,
                   help="run only the first N trials (configuration-major order); --resume without it runs the rest")
    p.add_argument("--address", metavar="ADDR",
                   help="join the Ray cluster at ADDR ('auto', HOST:6379); default: a local instance sized to "
                        "this machine")
    p.add_argument("--out", help="output directory (default ./runs/sweeps/<sweep file stem>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out: finished trials are kept, the others resume")


def run_cli(args: argparse.Namespace) -> int:
    """Run ``aero-bench sweep`` for parsed ``args``; 0 when every trial of the run finished, else 1."""
    import sys

    res = run_sweep(config=args.config, num_samples=args.num_samples, timesteps=args.timesteps,
                    address=args.address, out=args.out, resume=args.resume, scheduler=args.scheduler,
                    max_trials=args.max_trials, argv=getattr(args, "argv", None) or sys.argv[1:])
    selected = res["plan"].selected
    unfinished = [t.id for t in selected if not res["outcomes"][t.id].finished]
    if unfinished:
        print(f"{len(unfinished)} trials did not finish ({', '.join(unfinished)}); continue with the same command "
              "and --resume")
        return 1
    return 0
