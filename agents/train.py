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
``--init-from MODEL --trust-pickle`` starts a new run from a trained model's weights and observation
statistics (fine-tuning; :mod:`agents.init_from`).  ``--resume DIR`` continues from ``latest.json``: the
step count, the learning-rate schedule, the normalisation statistics, the replay buffer (off-policy) and
the training roads' random streams continue.

``run.json``'s ``status``: ``running`` while a session trains; ``completed``, ``stopped (time
budget)`` (or ``stopped (<reason>)`` when ``train(on_eval=)`` asks for a stop), ``interrupted``
(SIGINT/SIGTERM, also during the setup before training starts: a checkpoint is written when a model
exists), ``aborted`` (a second signal: no final checkpoint), ``failed`` (an error, in the session's
``error``).  Each session records its ``pid`` and ``host``, and while it runs a daemon thread
refreshes its ``heartbeat`` (UTC ISO time) and ``heartbeat_s`` (epoch seconds) every ``heartbeat_interval_s`` (recorded;
:data:`HEARTBEAT_INTERVAL_S` = 30 s by default) with an atomic rewrite of ``run.json``.  A run that
says ``running`` although its process is gone (killed with SIGKILL, a power cut, a lost cluster
node) is *stale* (:func:`effective_status`): ``stale (process gone)`` at once when the session ran
on this host and its pid no longer exists; ``stale (no heartbeat since <UTC time>)``, on any host,
when the heartbeat is older than :func:`stale_after_s` (:data:`HEARTBEAT_MISSED` intervals plus
:data:`HEARTBEAT_MARGIN_S`: 120 s by default; the margin absorbs clock skew between hosts and a slow
shared filesystem).  ``--resume`` marks a stale session with that status and continues; it refuses
a run whose process is alive on this host, or whose heartbeat (written on another host) is fresh,
naming the host and the heartbeat's age.  Runs written before heartbeats (no ``heartbeat_s``)
are judged by the pid alone: on another host they stay ``running`` and ``--resume`` continues them.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import shlex
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from aero_env import ENV_ID
from aero_env.provenance import atomic_write_json, atomic_write_text, git_commit, package_versions

from agents import checkpoints as ck
from agents.config import ALGOS, ConfigError, TrainConfig, load_config
from agents.init_from import InitSource, apply_init_from, check_init_from
from agents.seeds import SEED_RANGES, check_train_seed, eval_seeds

EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}

HEARTBEAT_INTERVAL_S = 30.0
"""Seconds between refreshes of a running session's heartbeat in ``run.json`` (``train(heartbeat_interval_s=)``)."""
HEARTBEAT_MISSED = 3
"""A running session is stale once this many heartbeat intervals have passed without one, plus ..."""
HEARTBEAT_MARGIN_S = 30.0
"""... this margin (clock skew between hosts, a slow shared filesystem, a busy machine)."""


@dataclass
class TrainResult:
    run_dir: Path
    status: str
    num_timesteps: int
    wall_s: float
    best_J_RH: float | None
    exit_code: int
    selection_metric: str = "J_RH"
    """The summary key ``best_J_RH`` is the best value of (``corner_mean_J_RH`` for the full car)."""


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _utc_iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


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


def eval_conditions_kwargs(cfg: TrainConfig) -> list[dict[str, Any]]:
    """Environments of the periodic evaluation: :func:`eval_env_kwargs`, or one per ``eval_conditions``
    entry (:func:`agents.config.eval_condition`: that condition, no ``randomize``)."""
    from agents.config import eval_condition

    base = eval_env_kwargs(cfg)
    if cfg.run.eval_conditions is None:
        return [base]
    return [eval_condition(base, c) for c in cfg.run.eval_conditions]


def selection_metric(cfg: TrainConfig) -> str:
    """The evaluation summary key the best model minimises: ``J_RH`` for the quarter car;
    ``corner_mean_J_RH`` (the mean over the four corners of ``<corner>_J_RH``) for the full car,
    whose unprefixed ``J_RH`` is the front-left corner's (logged too)."""
    return "corner_mean_J_RH" if cfg.is_full_car else "J_RH"


def make_evaluator(cfg: TrainConfig) -> Callable:
    """model -> summary of one evaluation on the held-out seeds, normalisation applied (the full
    car: with the corner means of :func:`aero_env.evaluation.summarize_corners`), over the episodes of
    every condition of :func:`eval_conditions_kwargs` (the same seeds in each).  The model acts
    through :func:`agents.weights_only.policy_from_sb3` (its deterministic actor, as shipped)."""
    from aero_env.evaluation import add_corner_means, evaluate_policy, summarize, summarize_corners

    from agents.weights_only import as_agent, policy_from_sb3

    seeds = eval_seeds(cfg.run.n_eval_episodes)
    conditions = eval_conditions_kwargs(cfg)
    observation = cfg.env_config().observation.kind

    def evaluate(model) -> dict[str, Any]:
        import torch

        # the model's deterministic actor as the weights-only policy it ships as (the same actions to
        # float32 round-off, agents.weights_only.verify_against_sb3), without SB3's per-call overhead; built
        # with the global torch generator forked (building the actor's modules draws from it), so that an
        # evaluation does not change the training's action noise: the run is the same at any eval_freq
        with torch.random.fork_rng(devices=[]):
            agent = as_agent(policy_from_sb3(model, model.get_vec_normalize_env(), name=cfg.algo,
                                             observation=observation, env_id=cfg.env_id, front=cfg.run.front))
        records = [r for kwargs in conditions for r in evaluate_policy(agent, seeds, kwargs, policy_name=cfg.algo)]
        return summarize_corners(add_corner_means(records)) if cfg.is_full_car else summarize(records)

    return evaluate


def canonical_command(algo: str, config: str, seed: int, timesteps: int | None, run_dir: Path,
                      resume: bool, max_minutes: float | None, init_from: Path | None = None) -> str:
    if resume:
        parts = ["aero-bench", "train", "--resume", str(run_dir)]
    else:
        parts = ["aero-bench", "train", "--algo", algo, "--config", str(config), "--seed", str(seed),
                 "--run-dir", str(run_dir)]
        if init_from is not None:
            parts += ["--init-from", str(init_from), "--trust-pickle"]
    if timesteps is not None:
        parts += ["--timesteps", str(timesteps)]
    if max_minutes is not None:
        parts += ["--max-minutes", f"{max_minutes:g}"]
    return shlex.join(parts)


@dataclass(frozen=True)
class RunPlan:
    """A validated training request (nothing is written yet).

    Attributes
    ----------
    algo, seed : str, int
    cfg : TrainConfig
        The resolved config (``n_timesteps`` overridden by ``--timesteps``).
    run_path : Path
    timesteps, max_minutes : int or None, float or None
        The command-line overrides (recorded in the canonical command).
    prior : dict or None
        ``run.json`` of the run being resumed (None for a new run).
    latest : dict or None
        Its ``latest.json`` pointer (the checkpoint to resume from).
    init_from : InitSource or None
        The model a new run starts from (``--init-from``; :mod:`agents.init_from`).
    """

    algo: str
    seed: int
    cfg: TrainConfig
    run_path: Path
    timesteps: int | None
    max_minutes: float | None
    prior: dict[str, Any] | None = None
    latest: dict[str, Any] | None = None
    init_from: InitSource | None = None

    @property
    def command(self) -> str:
        return canonical_command(self.algo, self.cfg.source, self.seed, self.timesteps, self.run_path,
                                 self.prior is not None, self.max_minutes,
                                 None if self.init_from is None else self.init_from.path)


def _process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except (OSError, ValueError, OverflowError):
        return False
    return True


def stale_after_s(interval_s: float) -> float:
    """Age (s) beyond which the heartbeat of a session refreshed every ``interval_s`` is stale."""
    return HEARTBEAT_MISSED * interval_s + HEARTBEAT_MARGIN_S


def _positive(x: Any) -> float | None:
    """``x`` as a float if it is a finite positive number (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
        return None
    return float(x)


def _last_session(record: dict[str, Any]) -> dict[str, Any]:
    sessions = record.get("sessions") or [{}]
    return sessions[-1] if isinstance(sessions[-1], dict) else {}


def _heartbeat(session: dict[str, Any]) -> tuple[float, float] | None:
    """(epoch seconds of the session's last heartbeat, its staleness bound in s), or None when the
    session has none (written before heartbeats)."""
    t = _positive(session.get("heartbeat_s"))
    if t is None:
        return None
    return t, stale_after_s(_positive(session.get("heartbeat_interval_s")) or HEARTBEAT_INTERVAL_S)


def effective_status(record: dict[str, Any], now: float | None = None) -> str:
    """``run.json``'s status; for a ``running`` run, ``stale (process gone)`` if its last session ran on
    this host and that pid no longer exists, ``stale (no heartbeat since <UTC time>)`` if its heartbeat
    is older than :func:`stale_after_s` (any host; ``now`` defaults to ``time.time()``).  A session
    without a heartbeat (older runs) on another host, or without a pid, keeps ``running``."""
    status = record.get("status")
    if status != "running":
        return str(status)
    last = _last_session(record)
    pid = last.get("pid")
    if isinstance(pid, int) and last.get("host") == socket.gethostname() and not _process_alive(pid):
        return "stale (process gone)"
    hb = _heartbeat(last)
    if hb is not None and (time.time() if now is None else now) - hb[0] > hb[1]:
        return f"stale (no heartbeat since {_utc_iso(hb[0])})"
    return "running"


def _refuse_a_live_run(rd: Path, prior: dict[str, Any]) -> None:
    """:class:`ConfigError` if the run in ``rd`` is still running: its process is alive on this host,
    or its heartbeat is fresh (another host)."""
    if effective_status(prior) != "running":
        return
    last = _last_session(prior)
    pid, host = last.get("pid"), last.get("host")
    if isinstance(pid, int) and host == socket.gethostname():
        raise ConfigError(f"--resume {str(rd)!r}: the run is still running (pid {pid}); stop it first")
    hb = _heartbeat(last)
    if hb is not None:
        age = max(time.time() - hb[0], 0.0)
        raise ConfigError(f"--resume {str(rd)!r}: the run is still running on host {host!r} (pid {pid}): its "
                          f"last heartbeat was {age:.0f} s ago ({_utc_iso(hb[0])}); stop it there first (if it "
                          f"was killed, it is stale once the heartbeat is {hb[1]:.0f} s old)")


def _plan_resume(resume: str | Path, algo: str | None, config: str | Path | None, seed: int | None,
                 timesteps: int | None, run_dir: str | Path | None, max_minutes: float | None) -> RunPlan:
    """The plan to continue the run in ``resume`` (its own config; arguments must agree with run.json)."""
    rd = Path(resume)
    if config is not None:
        raise ConfigError("--resume uses the run's own config.yml; do not pass --config")
    if run_dir is not None and Path(run_dir).resolve() != rd.resolve():
        raise ConfigError("--resume DIR continues DIR; do not pass a different --run-dir")
    if not (rd / "run.json").is_file():
        raise ConfigError(f"--resume {str(rd)!r}: no run.json there (not a run directory of aero-bench train)")
    try:
        prior = json.loads((rd / "run.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ConfigError(f"--resume {str(rd)!r}: cannot read {str(rd / 'run.json')!r}: {e}") from None
    _refuse_a_live_run(rd, prior)
    if algo is not None and algo != prior["algo"]:
        raise ConfigError(f"--algo {algo} does not match the run's algo {prior['algo']!r}")
    if seed is not None and seed != prior["seed"]:
        raise ConfigError(f"--seed {seed} does not match the run's seed {prior['seed']}")
    cfg = load_config(rd / "config.yml", prior["algo"], env_id=prior.get("env_id", ENV_ID), n_timesteps=timesteps)
    latest = ck.read_pointer(rd, "latest")
    if latest is None or not (rd / latest["path"] / "model.zip").exists():
        raise ConfigError(f"--resume {str(rd)!r}: the run has no checkpoint yet (latest.json)")
    return RunPlan(prior["algo"], int(prior["seed"]), cfg, rd, timesteps, max_minutes, prior, latest)


def _plan_new(algo: str | None, config: str | Path | None, seed: int | None, timesteps: int | None,
              run_dir: str | Path | None, max_minutes: float | None) -> RunPlan:
    """The plan of a new run (its directory must be new or empty)."""
    if algo is None or config is None:
        raise ConfigError("train needs --algo and --config (or --resume DIR)")
    if algo not in ALGOS:
        raise ConfigError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
    seed = 0 if seed is None else seed
    cfg = load_config(config, algo, n_timesteps=timesteps)
    run_path = Path(run_dir) if run_dir is not None else (
        Path("runs") / algo / f"{cfg.env_id}_seed{seed}_{time.strftime('%Y%m%d-%H%M%S')}")
    if run_path.exists() and any(run_path.iterdir()):
        raise ConfigError(f"run directory {str(run_path)!r} exists and is not empty; "
                          f"use --resume {run_path} to continue it, or another --run-dir")
    return RunPlan(algo, seed, cfg, run_path, timesteps, max_minutes)


def plan_run(algo: str | None = None, config: str | Path | None = None, seed: int | None = None,
             timesteps: int | None = None, run_dir: str | Path | None = None, resume: str | Path | None = None,
             max_minutes: float | None = None, init_from: str | Path | None = None,
             trust_pickle: bool = False) -> RunPlan:
    """Validate every input of :func:`train` before anything is written; :class:`ConfigError` if one is bad."""
    if max_minutes is not None and not (max_minutes > 0 and math.isfinite(max_minutes)):
        raise ConfigError(f"--max-minutes must be positive, got {max_minutes!r}")
    if resume is not None:
        if init_from is not None:
            raise ConfigError("--init-from starts a new run; --resume continues from the run's own checkpoint")
        plan = _plan_resume(resume, algo, config, seed, timesteps, run_dir, max_minutes)
    else:
        plan = _plan_new(algo, config, seed, timesteps, run_dir, max_minutes)
        if init_from is not None:
            plan = replace(plan, init_from=check_init_from(init_from, trust_pickle, plan.algo, plan.cfg))
    try:
        check_train_seed(plan.seed, plan.cfg.n_envs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"--seed: {e}") from None
    return plan


class _Heartbeat:
    """A daemon thread calling ``beat()`` every ``interval_s`` seconds until :meth:`stop` (it dies
    with the process, so a killed run's heartbeat stops).  A failing beat is reported once through
    ``warn`` (until one succeeds again) and retried at the next interval."""

    def __init__(self, beat: Callable[[], None], interval_s: float, warn: Callable[[str], None]) -> None:
        self._beat, self.interval_s, self._warn = beat, interval_s, warn
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="run.json heartbeat", daemon=True)

    def _run(self) -> None:
        failing = False
        while not self._stop.wait(self.interval_s):
            try:
                self._beat()
                failing = False
            except Exception as e:  # the previous run.json stays; the next beat retries
                if not failing:
                    self._warn(f"warning: could not refresh the heartbeat in run.json: {type(e).__name__}: {e}")
                failing = True

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=60.0)


class RunRecord:
    """``run.json``, ``config.yml`` and ``train.log`` of a run: opened (written) by :meth:`open`.

    The record and the session are changed and written under a lock (the heartbeat thread writes too):
    change them through the methods (:meth:`set_session`, :meth:`update`, :meth:`close`).
    """

    def __init__(self, plan: RunPlan, record: dict[str, Any], session: dict[str, Any],
                 log: Callable[[str], None]) -> None:
        self.plan, self.record, self.session, self.log = plan, record, session, log
        self._lock = threading.Lock()

    @classmethod
    def open(cls, plan: RunPlan, argv: Sequence[str], log: Callable[[str], None],
             heartbeat_interval_s: float = HEARTBEAT_INTERVAL_S) -> RunRecord:
        """Create the run directory, write the resolved config and the record with a new session."""
        cfg, run_path, command = plan.cfg, plan.run_path, plan.command
        run_path.mkdir(parents=True, exist_ok=True)
        # (the program's name, not its machine-specific path; versions record the interpreter)
        session = {"argv": [Path(str(argv[0])).name, *map(str, argv[1:])] if argv else [], "command": command,
                   "started": _now(), "status": "running", "pid": os.getpid(), "host": socket.gethostname(),
                   "heartbeat_interval_s": heartbeat_interval_s}
        if plan.prior is None:
            atomic_write_text(run_path / "config.yml",
                              f"# resolved from {cfg.source} by: {command}\n" + _dump_yaml(cfg.to_yaml_dict()))
            record = _new_record(plan)
        else:
            record = copy.deepcopy(plan.prior)
            previous = effective_status(record)
            if previous.startswith("stale") and record.get("sessions"):
                record["sessions"][-1]["status"] = previous
                log(f"note: the previous session of {run_path} ended without recording it "
                    f"({previous.removeprefix('stale (').removesuffix(')')})")
            record.update(config=cfg.to_yaml_dict(), target_timesteps=cfg.n_timesteps, versions=package_versions(),
                          commit=git_commit(), status="running")
            if plan.timesteps is not None:
                atomic_write_text(run_path / "config.yml",
                                  f"# resolved by: {command}\n" + _dump_yaml(cfg.to_yaml_dict()))
        record["sessions"].append(session)
        rec = cls(plan, record, session, log)
        with rec._lock:
            rec._write()
        return rec

    def _write(self) -> None:
        """Write ``run.json`` atomically (the caller holds the lock); a running session's heartbeat is
        stamped first (a failed write leaves the previous file)."""
        if self.session.get("status") == "running":
            t = time.time()
            self.session.update(heartbeat=_utc_iso(t), heartbeat_s=round(t, 3))
        atomic_write_json(self.plan.run_path / "run.json", self.record)

    def beat(self) -> None:
        """Refresh the session's heartbeat in ``run.json`` (nothing once the session has ended)."""
        with self._lock:
            if self.session.get("status") == "running":
                self._write()

    @contextmanager
    def heartbeat(self) -> Iterator[None]:
        """Refresh the heartbeat every ``heartbeat_interval_s`` (a daemon thread) while the block runs."""
        hb = _Heartbeat(self.beat, float(self.session["heartbeat_interval_s"]), self.log)
        hb.start()
        try:
            yield
        finally:
            hb.stop()

    def set_session(self, **fields: Any) -> None:
        """Set fields of the session record (written with the next update)."""
        with self._lock:
            self.session.update(fields)

    def close(self, status: str, error: BaseException | None = None) -> None:
        """Record ``status`` (and ``error``) for a session that ends before training started."""
        with self._lock:
            if error is not None and not isinstance(error, KeyboardInterrupt):
                self.session["error"] = f"{type(error).__name__}: {error}"
            self.session.update(status=status, ended=_now())
            self.record.update(status=status)
            self._write()

    def meta(self, model) -> dict[str, Any]:
        """``meta.json`` of a model directory saved from ``model``."""
        p, cfg = self.plan, self.plan.cfg
        return {"algo": p.algo, "env_id": cfg.env_id, "num_timesteps": int(model.num_timesteps), "seed": p.seed,
                "policy": cfg.policy, "env_kwargs": cfg.env_kwargs,
                "normalize": asdict(cfg.normalize) if cfg.normalize else None, "run_dir": str(p.run_path),
                **cfg.run.front}

    def event(self, msg: str) -> None:
        """Log ``msg`` and append it to ``train.log``."""
        self.log(msg)
        with open(self.plan.run_path / "train.log", "a") as f:
            f.write(f"{_now()} {msg}\n")

    def update(self, status: str, n: int, wall: float, wall_offset: float, eval_s: float) -> None:
        """Record the session's status, steps and timings and the current pointers in ``run.json``."""
        pointers = {name: ck.read_pointer(self.plan.run_path, name) for name in ("best", "latest")}
        with self._lock:
            start = self.session["start_timesteps"]
            self.session.update(status=status, ended=_now(), end_timesteps=n, wall_s=round(wall - wall_offset, 2),
                                steps_per_s=round((n - start) / max(wall - wall_offset, 1e-9), 1),
                                eval_s=round(eval_s, 2))
            self.record.update(status=status, num_timesteps=n, wall_s=round(wall, 2))
            self.record.update({k: v for k, v in pointers.items() if v is not None})
            self._write()


def _new_record(plan: RunPlan) -> dict[str, Any]:
    """``run.json`` of a new run, before its first session."""
    cfg = plan.cfg
    evs = eval_seeds(cfg.run.n_eval_episodes)
    return {
        "schema": 1, "algo": plan.algo, "env_id": cfg.env_id, "seed": plan.seed,
        "selection_metric": selection_metric(cfg),
        "config_file": str(cfg.source), "config_sha256": _sha256(cfg.source),
        "config": cfg.to_yaml_dict(), "command": plan.command,
        "seed_ranges": SEED_RANGES, "train_road_seeds": [plan.seed, plan.seed + cfg.n_envs - 1],
        "eval_road_seeds": [evs[0], evs[-1]], "eval_env_kwargs": eval_env_kwargs(cfg),
        "eval_conditions": eval_conditions_kwargs(cfg),
        "init_from": None if plan.init_from is None else plan.init_from.record(),
        "versions": package_versions(), "commit": git_commit(),
        "target_timesteps": cfg.n_timesteps, "num_timesteps": 0, "wall_s": 0.0,
        "status": "running", "sessions": [],
    }


@dataclass(frozen=True)
class _Progress:
    """Where a (resumed) run stands: wall time so far, the learning curve, the best J_RH."""

    wall_offset: float = 0.0
    curve: tuple[dict[str, str], ...] = ()
    best_j: float = math.inf


def training_env(cfg: TrainConfig, seed: int | None):
    """The vector env a run of ``cfg`` trains on (road seeds ``seed`` ...; None: continue the generators)."""
    from agents.envs import make_training_vec_env

    return make_training_vec_env(cfg.env_kwargs, cfg.n_envs, seed=seed, backend=cfg.run.backend,
                                 reward_baseline=cfg.run.reward_baseline, env_id=cfg.env_id,
                                 corner_weights=cfg.run.corner_weights, action_range=cfg.run.action_range,
                                 critic_observation=cfg.run.critic_observation, front=cfg.run.front)


def new_model(cfg: TrainConfig, venv, seed: int, tensorboard_log: str | None = None):
    """(model, venv) of a new run of ``cfg`` on ``venv`` (VecNormalize around it when the config normalises)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.algos import algo_class

    kwargs = cfg.sb3_kwargs()
    if cfg.run.critic_observation == "state":  # the actor reads the sensors, the first entries
        kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "actor_inputs": venv.sensor_dim}
    if cfg.run.log_std_min is not None:  # a floor under the std (agents.policies.LogStdFloorMixin)
        kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "log_std_min": cfg.run.log_std_min}
    if cfg.normalize is not None:
        venv = VecNormalize(venv, **cfg.normalize.kwargs(cfg.gamma))
    model = algo_class(cfg.algo)(cfg.policy_class(), venv, seed=seed, device=cfg.run.device,
                                 tensorboard_log=tensorboard_log, verbose=0, **kwargs)
    return model, venv


def _new_model(plan: RunPlan, venv):
    """(model, venv) of a new run (:func:`new_model` with the run's seed and TensorBoard directory), from
    ``--init-from``'s weights and statistics when given."""
    model, venv = new_model(plan.cfg, venv, plan.seed, str(plan.run_path / "tb"))
    if plan.init_from is not None:
        apply_init_from(plan.init_from, plan.algo, model, venv)
    return model, venv


def _resumed_model(plan: RunPlan, venv, log: Callable[[str], None]):
    """(model, venv, progress) restored from the run's latest checkpoint: normalisation, replay
    buffer (off-policy), the training roads' random streams, the curve and the best J_RH."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.algos import OFF_POLICY, algo_class
    from agents.callbacks import read_curve
    from agents.envs import set_rng_states

    run_path, ckpt = plan.run_path, plan.run_path / plan.latest["path"]
    if (ckpt / "vecnormalize.pkl").exists():
        venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv)
        venv.training = True
    model = algo_class(plan.algo).load(ckpt / "model.zip", env=venv, device=plan.cfg.run.device,
                                       tensorboard_log=str(run_path / "tb"))
    if plan.algo in OFF_POLICY and (ckpt / ck.REPLAY_FILE).exists():
        model.load_replay_buffer(ckpt / ck.REPLAY_FILE)
    rng = json.loads((ckpt / ck.RNG_FILE).read_text()) if (ckpt / ck.RNG_FILE).exists() else None
    if not set_rng_states(model.get_env(), rng):
        log("warning: could not restore the training roads' random streams; new roads are drawn")
    n0 = int(model.num_timesteps)
    best = ck.read_pointer(run_path, "best")
    key = selection_metric(plan.cfg)
    progress = _Progress(wall_offset=float(plan.latest.get("wall_s", plan.prior.get("wall_s", 0.0))),
                         curve=tuple(r for r in read_curve(run_path) if int(r["timesteps"]) <= n0),
                         best_j=float(best.get(key, best["J_RH"])) if best else math.inf)
    log(f"resuming {run_path} at step {n0} of {plan.cfg.n_timesteps}")
    return model, venv, progress


def _whole_rollouts(remaining: int, model, rec: RunRecord) -> int:
    """``remaining`` rounded up to whole rollouts for on-policy algorithms (PPO collects n_steps x n_envs
    steps at a time), said in the run's log so that the step count and the progress bar agree."""
    n_steps, n_envs = getattr(model, "n_steps", None), getattr(model, "n_envs", None)
    if remaining <= 0 or not isinstance(n_steps, int) or not isinstance(n_envs, int):
        return remaining
    rollout = n_steps * n_envs
    rounded = -(-remaining // rollout) * rollout
    if rounded != remaining:
        rec.event(f"{type(model).__name__} collects whole rollouts of {rollout} steps ({n_steps} steps x {n_envs} "
                  f"envs): training runs {rounded} steps, not {remaining}")
    return rounded


def _set_learning_rate_floor(cfg: TrainConfig, model, total: int) -> None:
    """``aero-bench.learning_rate_floor``: the model's schedule as a function of the step count, ``total``
    the steps this ``learn`` call trains to (SB3 maps them to its ``progress_remaining``)."""
    if cfg.run.learning_rate_floor is None:
        return
    from agents.schedules import FloorSchedule

    floor, steps = cfg.run.learning_rate_floor
    start = float(cfg.hyperparams.get("learning_rate", model.learning_rate))
    model.lr_schedule = FloorSchedule(start=start, floor=float(floor), steps=int(steps), total=int(total))


def _learn(plan: RunPlan, model, monitor, stop, rec: RunRecord, progress_bar: bool) -> str:
    """Train to the target (or until stopped); the last evaluation and checkpoint; return the status."""
    remaining = _whole_rollouts(plan.cfg.n_timesteps - int(model.num_timesteps), model, rec)
    status = "completed"
    if remaining > 0:
        _set_learning_rate_floor(plan.cfg, model, int(model.num_timesteps) + remaining)
        model.learn(total_timesteps=remaining, callback=monitor, progress_bar=progress_bar,
                    tb_log_name=type(model).__name__, reset_num_timesteps=plan.latest is None)
    n = int(model.num_timesteps)
    if remaining <= 0:
        rec.event(f"the run already has {n} of {plan.cfg.n_timesteps} steps; nothing to do")
    elif stop.reason is not None:
        status = "interrupted" if stop.reason.startswith("SIG") else f"stopped ({stop.reason})"
        rec.event(f"{stop.reason}: stopping at step {n}")
    elif monitor.last_eval_step != n:
        monitor.evaluate_now()  # the curve's last point, and a last chance for the best model
    if remaining > 0 and (monitor.last_ckpt_step != n or ck.read_pointer(plan.run_path, "latest") is None):
        monitor.checkpoint_now()
    return status


def train(algo: str | None = None, config: str | Path | None = None, seed: int | None = None,
          timesteps: int | None = None, run_dir: str | Path | None = None, resume: str | Path | None = None,
          progress_bar: bool = True, max_minutes: float | None = None, argv: Sequence[str] | None = None,
          log: Callable[[str], None] | None = None, heartbeat_interval_s: float = HEARTBEAT_INTERVAL_S,
          on_eval: Callable[[int, dict[str, Any], float], str | None] | None = None,
          init_from: str | Path | None = None, trust_pickle: bool = False) -> TrainResult:
    """Train (or resume) one agent; see the module docstring.  Errors in the inputs raise
    :class:`agents.config.ConfigError` (a ValueError) before anything trains.  ``heartbeat_interval_s``:
    seconds between heartbeats in ``run.json`` (tests use a short one).  ``on_eval``: called after each
    evaluation (:class:`agents.callbacks.TrainingMonitor`'s ``on_eval``: a returned reason stops the run,
    status ``stopped (<reason>)``).  ``init_from`` / ``trust_pickle``: ``--init-from`` / ``--trust-pickle``."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    if _positive(heartbeat_interval_s) is None:
        raise ValueError(f"heartbeat_interval_s must be a positive number, got {heartbeat_interval_s!r}")
    plan = plan_run(algo, config, seed, timesteps, run_dir, resume, max_minutes, init_from, trust_pickle)

    import torch

    torch.set_num_threads(plan.cfg.run.torch_threads)
    rec = RunRecord.open(plan, sys.argv if argv is None else argv, log, float(heartbeat_interval_s))
    with rec.heartbeat():
        return _train_session(plan, rec, progress_bar, max_minutes, on_eval)


def _train_session(plan: RunPlan, rec: RunRecord, progress_bar: bool, max_minutes: float | None,
                   on_eval: Callable[[int, dict[str, Any], float], str | None] | None = None,
          init_from: str | Path | None = None, trust_pickle: bool = False) -> TrainResult:
    """The session of :func:`train` once ``run.json`` says it runs: set up, learn, record the outcome."""
    from agents.algos import OFF_POLICY
    from agents.callbacks import StopFlag, TrainingMonitor

    cfg, log = plan.cfg, rec.log
    stop = StopFlag()
    stop.install()  # a signal during the setup stops at the first step (with a checkpoint)
    try:
        venv = training_env(cfg, plan.seed if plan.latest is None else None)
        if plan.latest is None:
            (model, venv), progress = _new_model(plan, venv), _Progress()
        else:
            model, venv, progress = _resumed_model(plan, venv, log)
    except BaseException as e:  # nothing trained: the record must not say "running" forever
        stop.restore()
        rec.close("interrupted" if isinstance(e, KeyboardInterrupt) else "failed", e)
        if isinstance(e, KeyboardInterrupt):
            raise KeyboardInterrupt(_resume_hint(plan)) from None
        raise
    rec.set_session(start_timesteps=int(model.num_timesteps))
    monitor = TrainingMonitor(
        plan.run_path, make_evaluator(cfg), rec.meta, cfg.run.eval_freq, cfg.run.checkpoint_freq,
        cfg.run.keep_checkpoints, cfg.run.save_replay_buffer and plan.algo in OFF_POLICY, stop,
        wall_offset_s=progress.wall_offset, max_seconds=None if max_minutes is None else 60.0 * max_minutes,
        best_j=progress.best_j, curve=list(progress.curve), on_event=rec.event,
        on_checkpoint=lambda n, wall: rec.update("running", n, wall, progress.wall_offset, monitor.eval_s),
        select_key=selection_metric(cfg), on_eval=on_eval,
    )
    try:
        status = _learn(plan, model, monitor, stop, rec, progress_bar)
    except KeyboardInterrupt:
        rec.update("aborted", int(model.num_timesteps), monitor.wall_s(), progress.wall_offset, monitor.eval_s)
        raise KeyboardInterrupt(_resume_hint(plan)) from None
    except BaseException as e:
        rec.set_session(error=f"{type(e).__name__}: {e}")
        rec.update("failed", int(model.num_timesteps), monitor.wall_s(), progress.wall_offset, monitor.eval_s)
        raise
    finally:
        stop.restore()
        venv.close()
    n, wall = int(model.num_timesteps), monitor.wall_s()
    rec.update(status, n, wall, progress.wall_offset, monitor.eval_s)
    rec.event(f"{status}: {n} steps, {wall:.0f} s wall ({rec.session['steps_per_s']} steps/s this session), "
              f"best {monitor.select_key} {monitor.best_j:.4f}; run directory {plan.run_path}")
    return TrainResult(plan.run_path, status, n, wall, None if math.isinf(monitor.best_j) else monitor.best_j,
                       EXIT_SIGNAL.get(stop.reason or "", 0), monitor.select_key)


def _resume_hint(plan: RunPlan) -> str:
    """``resume with aero-bench train --resume DIR`` (or: start again, when nothing was saved yet)."""
    if ck.read_pointer(plan.run_path, "latest") is not None:
        return f"resume with: aero-bench train --resume {shlex.quote(str(plan.run_path))}"
    return (f"no checkpoint in {str(plan.run_path)!r} yet, nothing to resume: start again "
            "(another --run-dir, or remove that directory)")


# ---------------------------------------------------------------------- CLI
def add_arguments(p) -> None:
    """The ``train`` subcommand's options (used by ``aero_bench.cli``)."""
    p.add_argument("--algo", choices=ALGOS, help="algorithm (required unless --resume)")
    p.add_argument("--config", help="rl_zoo3-format YAML, e.g. configs/ppo.yml (required unless --resume)")
    p.add_argument("--seed", type=int, default=None,
                   help="training seed (default 0); env i gets road seed SEED+i (agents/seeds.py)")
    p.add_argument("--timesteps", type=int, default=None, help="override n_timesteps (total env steps)")
    p.add_argument("--run-dir", help="output directory (default runs/<algo>/<env>_seed<seed>_<time>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop (with a checkpoint) after this much wall time in this session")
    p.add_argument("--init-from", metavar="MODEL", help="start a new run from this trained model's weights and "
                   "observation statistics (a model directory, a run or a zip; fine-tuning); needs --trust-pickle")
    p.add_argument("--trust-pickle", action="store_true", help="allow --init-from to unpickle MODEL (only files "
                   "you trust)")
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar")


def run_cli(args) -> int:
    """Run ``aero-bench train`` for parsed ``args``; print the outcome; return the exit code."""
    res = train(algo=args.algo, config=args.config, seed=args.seed, timesteps=args.timesteps,
                run_dir=args.run_dir, resume=args.resume, progress_bar=not args.no_progress_bar,
                max_minutes=args.max_minutes, init_from=args.init_from, trust_pickle=args.trust_pickle)
    print(f"{res.status}: {res.num_timesteps} steps in {res.wall_s:.0f} s; best {res.selection_metric} "
          f"{'n/a' if res.best_J_RH is None else f'{res.best_J_RH:.4f}'}; run directory {res.run_dir}")
    if res.status != "completed":
        print(f"resume with: aero-bench train --resume {shlex.quote(str(res.run_dir))}")
    return res.exit_code
