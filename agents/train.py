"""``aero-bench train``: train a PPO/SAC/TD3 agent from an rl_zoo3-format config.

::

    aero-bench train --algo ppo --config configs/ppo.yml --seed 0 [--timesteps N] [--run-dir DIR]
    aero-bench train --resume DIR [--timesteps N]

The config is validated first (:func:`agents.config.load_config`); then the run directory gets

=====================  =====================================================================
``run.json``           resolved config, command, seed, seed ranges, package versions, commit,
                       status, steps, wall time, one record per session (resumes)
``config.yml``         the resolved config (same format; ``n_timesteps`` as trained)
``eval.csv``           learning curve: J_RH etc. on held-out roads vs steps and wall time
``tb/``                TensorBoard logs (SB3's, plus ``eval/*``)
``checkpoints/``       ``step_<n>/`` model directories; ``latest.json`` points at the newest
``best/``              the model with the lowest J_RH so far; ``best.json`` points at it
``train.log``          one line per evaluation / checkpoint
=====================  =====================================================================

SIGINT (Ctrl-C) or SIGTERM stops at the next environment step and writes a checkpoint; a
second signal aborts at once (the previous checkpoint stays valid).  Every model directory and
every record is written under a temporary name and renamed (see :mod:`agents.checkpoints`).
``--resume DIR`` continues from ``latest.json``: the step count, the learning-rate schedule,
the normalisation statistics, the replay buffer (off-policy) and the training roads' random
streams continue.
"""

from __future__ import annotations

import hashlib
import math
import os
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from aero_env import ENV_ID
from aero_env.provenance import atomic_write_json, atomic_write_text, git_commit, package_versions

from agents import checkpoints as ck
from agents.config import ALGOS, ConfigError, TrainConfig, load_config
from agents.seeds import SEED_RANGES, check_train_seed, eval_seeds

EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}


@dataclass
class TrainResult:
    run_dir: Path
    status: str
    num_timesteps: int
    wall_s: float
    best_J_RH: float | None
    exit_code: int


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _sha256(path: str | Path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _dump_yaml(obj: Any) -> str:
    import yaml

    return yaml.safe_dump(obj, sort_keys=False, default_flow_style=None)


def eval_env_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    """Environment of the periodic evaluation: the training condition, ``eval_duration_s`` long."""
    return {**cfg.env_kwargs, "duration_s": cfg.run.eval_duration_s, "record_metrics": True}


def make_evaluator(cfg: TrainConfig) -> Callable:
    """model -> summary of one evaluation on the held-out seeds, normalisation applied."""
    from aero_env.evaluation import evaluate_policy, summarize

    from agents.zoo import LearnedAgent, ObsNormalizer

    seeds = eval_seeds(cfg.run.n_eval_episodes)
    kwargs = eval_env_kwargs(cfg)

    def evaluate(model) -> dict[str, Any]:
        vn = model.get_vec_normalize_env()
        agent = LearnedAgent(model, ObsNormalizer.from_vecnormalize(vn) if vn is not None else None,
                             name=cfg.algo, algo=cfg.algo)
        return summarize(evaluate_policy(agent, seeds, kwargs, policy_name=cfg.algo))

    return evaluate


def canonical_command(algo: str, config: str, seed: int, timesteps: int | None, run_dir: Path,
                      resume: bool, max_minutes: float | None) -> str:
    if resume:
        parts = ["aero-bench", "train", "--resume", str(run_dir)]
    else:
        parts = ["aero-bench", "train", "--algo", algo, "--config", str(config), "--seed", str(seed),
                 "--run-dir", str(run_dir)]
    if timesteps is not None:
        parts += ["--timesteps", str(timesteps)]
    if max_minutes is not None:
        parts += ["--max-minutes", f"{max_minutes:g}"]
    return shlex.join(parts)


def train(algo: str | None = None, config: str | Path | None = None, seed: int | None = None,
          timesteps: int | None = None, run_dir: str | Path | None = None, resume: str | Path | None = None,
          progress_bar: bool = True, max_minutes: float | None = None, argv: Sequence[str] | None = None,
          log: Callable[[str], None] | None = None) -> TrainResult:
    """Train (or resume) one agent; see the module docstring.  Errors in the inputs raise
    :class:`agents.config.ConfigError` (a ValueError) before anything trains."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    argv = list(sys.argv if argv is None else argv)
    if max_minutes is not None and not (max_minutes > 0 and math.isfinite(max_minutes)):
        raise ConfigError(f"--max-minutes must be positive, got {max_minutes!r}")

    # ------------------------------------------------------------------ validate everything first
    prior: dict[str, Any] | None = None
    if resume is not None:
        rd = Path(resume)
        if config is not None:
            raise ConfigError("--resume uses the run's own config.yml; do not pass --config")
        if run_dir is not None and Path(run_dir).resolve() != rd.resolve():
            raise ConfigError("--resume DIR continues DIR; do not pass a different --run-dir")
        if not (rd / "run.json").is_file():
            raise ConfigError(f"--resume {str(rd)!r}: no run.json there (not a run directory of aero-bench train)")
        import json

        prior = json.loads((rd / "run.json").read_text())
        if algo is not None and algo != prior["algo"]:
            raise ConfigError(f"--algo {algo} does not match the run's algo {prior['algo']!r}")
        if seed is not None and seed != prior["seed"]:
            raise ConfigError(f"--seed {seed} does not match the run's seed {prior['seed']}")
        algo, seed = prior["algo"], int(prior["seed"])
        cfg = load_config(rd / "config.yml", algo, n_timesteps=timesteps)
        latest = ck.read_pointer(rd, "latest")
        if latest is None or not (rd / latest["path"] / "model.zip").exists():
            raise ConfigError(f"--resume {str(rd)!r}: the run has no checkpoint yet (latest.json)")
        run_path = rd
    else:
        if algo is None or config is None:
            raise ConfigError("train needs --algo and --config (or --resume DIR)")
        if algo not in ALGOS:
            raise ConfigError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
        seed = 0 if seed is None else seed
        cfg = load_config(config, algo, n_timesteps=timesteps)
        run_path = Path(run_dir) if run_dir is not None else (
            Path("runs") / algo / f"{ENV_ID}_seed{seed}_{time.strftime('%Y%m%d-%H%M%S')}")
        if run_path.exists() and any(run_path.iterdir()):
            raise ConfigError(f"run directory {str(run_path)!r} exists and is not empty; "
                              f"use --resume {run_path} to continue it, or another --run-dir")
        latest = None
    try:
        check_train_seed(seed, cfg.n_envs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"--seed: {e}") from None

    # ------------------------------------------------------------------ set up
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.algos import OFF_POLICY, algo_class
    from agents.callbacks import StopFlag, TrainingMonitor, read_curve
    from agents.envs import make_training_vec_env, set_rng_states

    torch.set_num_threads(cfg.run.torch_threads)
    cls = algo_class(algo)
    run_path.mkdir(parents=True, exist_ok=True)
    command = canonical_command(algo, cfg.source, seed, timesteps, run_path, resume is not None, max_minutes)
    session = {"argv": argv, "command": command, "started": _now(), "status": "running"}
    if prior is None:
        atomic_write_text(run_path / "config.yml",
                          f"# resolved from {cfg.source} by: {command}\n" + _dump_yaml(cfg.to_yaml_dict()))
        record: dict[str, Any] = {
            "schema": 1, "algo": algo, "env_id": cfg.env_id, "seed": seed,
            "config_file": str(cfg.source), "config_sha256": _sha256(cfg.source),
            "config": cfg.to_yaml_dict(), "command": command,
            "seed_ranges": SEED_RANGES, "train_road_seeds": [seed, seed + cfg.n_envs - 1],
            "eval_road_seeds": [eval_seeds(cfg.run.n_eval_episodes)[0], eval_seeds(cfg.run.n_eval_episodes)[-1]],
            "eval_env_kwargs": eval_env_kwargs(cfg),
            "versions": package_versions(), "commit": git_commit(), "python": sys.executable, "cwd": os.getcwd(),
            "target_timesteps": cfg.n_timesteps, "num_timesteps": 0, "wall_s": 0.0,
            "status": "running", "sessions": [],
        }
    else:
        record = prior
        record["config"] = cfg.to_yaml_dict()
        record["target_timesteps"] = cfg.n_timesteps
        record["versions"] = package_versions()
        record["commit"] = git_commit()
        record["status"] = "running"
        if timesteps is not None:
            atomic_write_text(run_path / "config.yml",
                              f"# resolved by: {command}\n" + _dump_yaml(cfg.to_yaml_dict()))
    record["sessions"].append(session)
    atomic_write_json(run_path / "run.json", record)

    venv = make_training_vec_env(cfg.env_kwargs, cfg.n_envs, seed=seed if latest is None else None,
                                 backend=cfg.run.backend, reward_baseline=cfg.run.reward_baseline)
    wall_offset, curve, best_j = 0.0, [], math.inf
    if latest is None:
        if cfg.normalize is not None:
            venv = VecNormalize(venv, **cfg.normalize.kwargs(cfg.gamma))
        model = cls(cfg.policy, venv, seed=seed, device=cfg.run.device, tensorboard_log=str(run_path / "tb"),
                    verbose=0, **cfg.sb3_kwargs())
    else:
        ckpt = run_path / latest["path"]
        if (ckpt / "vecnormalize.pkl").exists():
            venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv)
            venv.training = True
        model = cls.load(ckpt / "model.zip", env=venv, device=cfg.run.device,
                         tensorboard_log=str(run_path / "tb"))
        if algo in OFF_POLICY and (ckpt / ck.REPLAY_FILE).exists():
            model.load_replay_buffer(ckpt / ck.REPLAY_FILE)
        import json

        rng = json.loads((ckpt / ck.RNG_FILE).read_text()) if (ckpt / ck.RNG_FILE).exists() else None
        if not set_rng_states(model.get_env(), rng):
            log("warning: could not restore the training roads' random streams; new roads are drawn")
        wall_offset = float(latest.get("wall_s", record.get("wall_s", 0.0)))
        n0 = int(model.num_timesteps)
        curve = [r for r in read_curve(run_path) if int(r["timesteps"]) <= n0]
        best = ck.read_pointer(run_path, "best")
        best_j = float(best["J_RH"]) if best else math.inf
        log(f"resuming {run_path} at step {n0} of {cfg.n_timesteps}")
    start_steps = int(model.num_timesteps)
    session["start_timesteps"] = start_steps

    def meta(m) -> dict[str, Any]:
        return {"algo": algo, "env_id": cfg.env_id, "num_timesteps": int(m.num_timesteps), "seed": seed,
                "policy": cfg.policy, "env_kwargs": cfg.env_kwargs,
                "normalize": asdict(cfg.normalize) if cfg.normalize else None, "run_dir": str(run_path)}

    def event(msg: str) -> None:
        log(msg)
        with open(run_path / "train.log", "a") as f:
            f.write(f"{_now()} {msg}\n")

    def update_record(status: str, n: int, wall: float) -> None:
        session.update(status=status, ended=_now(), end_timesteps=n,
                       wall_s=round(wall - wall_offset, 2),
                       steps_per_s=round((n - start_steps) / max(wall - wall_offset, 1e-9), 1),
                       eval_s=round(monitor.eval_s, 2))
        record.update(status=status, num_timesteps=n, wall_s=round(wall, 2))
        best = ck.read_pointer(run_path, "best")
        if best is not None:
            record["best"] = best
        latest_p = ck.read_pointer(run_path, "latest")
        if latest_p is not None:
            record["latest"] = latest_p
        atomic_write_json(run_path / "run.json", record)

    stop = StopFlag()
    monitor = TrainingMonitor(
        run_path, make_evaluator(cfg), meta, cfg.run.eval_freq, cfg.run.checkpoint_freq, cfg.run.keep_checkpoints,
        cfg.run.save_replay_buffer and algo in OFF_POLICY, stop, wall_offset_s=wall_offset,
        max_seconds=None if max_minutes is None else 60.0 * max_minutes, best_j=best_j, curve=curve,
        on_event=event, on_checkpoint=lambda n, wall: update_record("running", n, wall),
    )
    remaining = cfg.n_timesteps - start_steps
    status = "completed"
    stop.install()
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=monitor, progress_bar=progress_bar,
                        tb_log_name=cls.__name__, reset_num_timesteps=latest is None)
        n = int(model.num_timesteps)
        if remaining <= 0:
            event(f"the run already has {n} of {cfg.n_timesteps} steps; nothing to do")
        elif stop.reason is not None:
            status = "interrupted" if stop.reason.startswith("SIG") else "stopped"
            event(f"{stop.reason}: stopping at step {n}")
        elif monitor.last_eval_step != n:
            monitor.evaluate_now()  # the curve's last point, and a last chance for the best model
        if remaining > 0 and (monitor.last_ckpt_step != n or ck.read_pointer(run_path, "latest") is None):
            monitor.checkpoint_now()
    except KeyboardInterrupt:
        update_record("aborted", int(model.num_timesteps), monitor.wall_s())
        raise
    except BaseException as e:
        session["error"] = f"{type(e).__name__}: {e}"
        update_record("failed", int(model.num_timesteps), monitor.wall_s())
        raise
    finally:
        stop.restore()
        venv.close()
    n = int(model.num_timesteps)
    wall = monitor.wall_s()
    if status == "stopped":
        status = "stopped (time budget)"
    update_record(status, n, wall)
    code = EXIT_SIGNAL.get(stop.reason or "", 0)
    event(f"{status}: {n} steps, {wall:.0f} s wall ({session['steps_per_s']} steps/s this session), "
          f"best J_RH {monitor.best_j:.4f}; run directory {run_path}")
    return TrainResult(run_path, status, n, wall, None if math.isinf(monitor.best_j) else monitor.best_j, code)


# ---------------------------------------------------------------------- CLI
def add_arguments(p) -> None:
    """The ``train`` subcommand's options (used by ``aero_env.cli``)."""
    p.add_argument("--algo", choices=ALGOS, help="algorithm (required unless --resume)")
    p.add_argument("--config", help="rl_zoo3-format YAML, e.g. configs/ppo.yml (required unless --resume)")
    p.add_argument("--seed", type=int, default=None,
                   help="training seed (default 0); env i gets road seed SEED+i (agents/seeds.py)")
    p.add_argument("--timesteps", type=int, default=None, help="override n_timesteps (total env steps)")
    p.add_argument("--run-dir", help="output directory (default runs/<algo>/<env>_seed<seed>_<time>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop (with a checkpoint) after this much wall time in this session")
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar")


def run_cli(args) -> int:
    res = train(algo=args.algo, config=args.config, seed=args.seed, timesteps=args.timesteps,
                run_dir=args.run_dir, resume=args.resume, progress_bar=not args.no_progress_bar,
                max_minutes=args.max_minutes)
    print(f"{res.status}: {res.num_timesteps} steps in {res.wall_s:.0f} s; best J_RH "
          f"{'n/a' if res.best_J_RH is None else f'{res.best_J_RH:.4f}'}; run directory {res.run_dir}")
    return res.exit_code
