"""Training callbacks: graceful stop on signals or a time budget, periodic evaluation by J_RH on
held-out roads (learning curve, best model), periodic crash-safe checkpoints."""

from __future__ import annotations

import csv
import io
import math
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from aero_env.provenance import atomic_write_text

from agents import checkpoints as ck

CURVE_FILE = "eval.csv"
CURVE_COLUMNS = (
    "timesteps", "wall_s", "J_RH", "J_RH_ci95", "road_holding_improvement_pct", "comfort_improvement_pct",
    "J_C", "mean_reward", "alpha_saturation_fraction", "power_rms_w", "train_ep_rew_mean", "is_best",
)
#: Columns the full car's curve adds (mean over the corners; its ``J_RH`` etc. are the front-left corner's).
CORNER_COLUMNS = ("corner_mean_J_RH", "corner_mean_J_RH_ci95", "corner_mean_road_holding_improvement_pct",
                  "corner_mean_comfort_improvement_pct")


class StopFlag:
    """Set by SIGINT/SIGTERM (first signal: stop at the next step and save; second: raise)."""

    def __init__(self) -> None:
        self.reason: str | None = None
        self._old: dict[int, Any] = {}

    def request(self, reason: str) -> None:
        if self.reason is None:
            self.reason = reason

    def _handler(self, signum, frame) -> None:
        if self.reason is not None and self.reason.startswith("SIG"):
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}: aborting without a final checkpoint")
        self.request(signal.Signals(signum).name)

    def install(self) -> None:
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handler)
            except ValueError:  # not the main thread: no signal handling
                pass

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()


def read_curve(run_dir: Path) -> list[dict[str, str]]:
    f = Path(run_dir) / CURVE_FILE
    if not f.exists():
        return []
    with open(f, newline="") as fh:
        return list(csv.DictReader(fh))


def write_curve(run_dir: Path, rows: list[dict[str, Any]], columns: tuple[str, ...] = CURVE_COLUMNS) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(r.get(k)) for k in columns})
    atomic_write_text(Path(run_dir) / CURVE_FILE, buf.getvalue())


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return "" if v is None else v


class TrainingMonitor(BaseCallback):
    """Evaluation, checkpoints and stopping, driven by ``num_timesteps``.

    Parameters
    ----------
    run_dir : Path
    evaluate : callable(model) -> dict
        Summary of an evaluation (``aero_env.evaluation.summarize`` keys).
    meta : callable(model) -> dict
        ``meta.json`` contents of a saved model.
    eval_freq, checkpoint_freq : int
        Environment steps between evaluations / checkpoints.
    keep_checkpoints : int
    save_replay_buffer : bool
    stop : StopFlag
    wall_offset_s : float
        Wall time of earlier sessions of the run (resume).
    max_seconds : float or None
        Stop (and checkpoint) after this many seconds of this session.
    best_j : float
        Best J_RH so far (resume).
    curve : list of dict
        Earlier learning-curve rows (resume).
    on_event : callable(str) or None
        Called with a short message after each evaluation / checkpoint.
    on_checkpoint : callable(num_timesteps, wall_s) or None
        Called after each checkpoint (the trainer updates run.json).
    select_key : str
        The summary key the best model minimises: ``"J_RH"`` (default; the quarter car) or
        ``"corner_mean_J_RH"`` (the full car: mean over its corners; the curve then also has
        :data:`CORNER_COLUMNS`, and ``best.json`` both values).
    on_eval : callable(num_timesteps, summary, best) -> str or None, optional
        Called after each evaluation (and its curve row and best model are written) with the step,
        the evaluation's summary and the best ``select_key`` value so far; a returned string stops
        the run at the next step (with a checkpoint), the string the reason (``run.json``'s
        status ``stopped (<reason>)``).  A sweep reports the curve to its scheduler here.
    """

    def __init__(self, run_dir: Path, evaluate: Callable, meta: Callable, eval_freq: int, checkpoint_freq: int,
                 keep_checkpoints: int, save_replay_buffer: bool, stop: StopFlag, wall_offset_s: float = 0.0,
                 max_seconds: float | None = None, best_j: float = math.inf,
                 curve: list[dict[str, Any]] | None = None, on_event: Callable[[str], None] | None = None,
                 on_checkpoint: Callable[[int, float], None] | None = None, select_key: str = "J_RH",
                 on_eval: Callable[[int, dict[str, Any], float], str | None] | None = None) -> None:
        super().__init__(verbose=0)
        self.select_key = select_key
        self.columns = CURVE_COLUMNS if select_key == "J_RH" else CURVE_COLUMNS + CORNER_COLUMNS
        self.run_dir = Path(run_dir)
        self._evaluate = evaluate
        self._meta = meta
        self.eval_freq = eval_freq
        self.checkpoint_freq = checkpoint_freq
        self.keep = keep_checkpoints
        self.save_replay_buffer = save_replay_buffer
        self.stop = stop
        self.wall_offset_s = wall_offset_s
        self.max_seconds = max_seconds
        self.best_j = best_j
        self.curve = list(curve or [])
        self.on_event = on_event or (lambda msg: None)
        self.on_checkpoint = on_checkpoint or (lambda n, wall: None)
        self.on_eval = on_eval
        self.eval_s = 0.0
        self.t0 = time.perf_counter()
        self.last_eval_step = int(self.curve[-1]["timesteps"]) if self.curve else -1
        self.last_ckpt_step = -1

    # ------------------------------------------------------------------ timing
    def wall_s(self) -> float:
        return self.wall_offset_s + (time.perf_counter() - self.t0)

    def session_s(self) -> float:
        return time.perf_counter() - self.t0

    # ------------------------------------------------------------------ SB3 hooks
    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()
        n = self.model.num_timesteps
        self.last_ckpt_step = n
        if self.last_eval_step < 0:
            self.evaluate_now()  # the untrained policy: the curve's first point

    def _on_step(self) -> bool:
        if self.max_seconds is not None and self.session_s() >= self.max_seconds:
            self.stop.request("time budget")
        if self.stop.reason is not None:
            return False
        n = self.num_timesteps
        if n // self.eval_freq > max(self.last_eval_step, 0) // self.eval_freq:
            self.evaluate_now()
        if n // self.checkpoint_freq > self.last_ckpt_step // self.checkpoint_freq:
            self.checkpoint_now()
        return True

    # ------------------------------------------------------------------ actions
    def evaluate_now(self) -> dict[str, Any]:
        n = int(self.model.num_timesteps)
        t = time.perf_counter()
        summ = self._evaluate(self.model)
        row = {k: summ.get(k) for k in self.columns}
        row["timesteps"] = n
        row["wall_s"] = round(self.wall_s(), 2)
        row["J_RH_ci95"] = summ.get("J_RH_ci95")
        buf = getattr(self.model, "ep_info_buffer", None)
        row["train_ep_rew_mean"] = (sum(e["r"] for e in buf) / len(buf)) if buf else None
        j = float(summ[self.select_key])
        row["is_best"] = int(j < self.best_j)
        if j < self.best_j:
            self.best_j = j
            self.save_best(j, summ)
        self.curve.append(row)
        write_curve(self.run_dir, self.curve, self.columns)
        keys = ("J_RH", "road_holding_improvement_pct", "comfort_improvement_pct", "J_C", "mean_reward")
        if self.select_key != "J_RH":
            keys += ("corner_mean_J_RH", "corner_mean_road_holding_improvement_pct",
                     "corner_mean_comfort_improvement_pct")
        for k in keys:
            if summ.get(k) is not None:
                self.logger.record(f"eval/{k}", float(summ[k]))
        self.logger.record(f"eval/best_{self.select_key}", self.best_j)
        self.logger.dump(n)
        self.last_eval_step = n
        self.eval_s += time.perf_counter() - t
        nan = float("nan")
        rh, comfort = summ.get("road_holding_improvement_pct", nan), summ.get("comfort_improvement_pct", nan)
        if self.select_key == "J_RH":
            self.on_event(f"step {n}: J_RH {j:.4f} (RH {rh:+.2f} %, comfort {comfort:+.2f} %), best {self.best_j:.4f}")
        else:
            self.on_event(f"step {n}: {self.select_key} {j:.4f} (RH "
                          f"{summ.get('corner_mean_road_holding_improvement_pct', nan):+.2f} %, comfort "
                          f"{summ.get('corner_mean_comfort_improvement_pct', nan):+.2f} %; front-left J_RH "
                          f"{summ.get('J_RH', nan):.4f}, RH {rh:+.2f} %), best {self.best_j:.4f}")
        if self.on_eval is not None:
            reason = self.on_eval(n, summ, self.best_j)
            if reason:
                self.stop.request(reason)
        return row

    def save_best(self, j: float, summ: dict[str, Any]) -> None:
        n = int(self.model.num_timesteps)
        d = ck.save_model_dir(self.run_dir / "best" / ck.step_name(n), self.model,
                              self.model.get_vec_normalize_env(), {**self._meta(self.model), "eval": summ})
        extra: dict[str, Any] = {}
        if self.select_key != "J_RH":  # the full car: J_RH etc. are the front-left corner's
            extra = {"selection_metric": self.select_key, self.select_key: j,
                     "corner_mean_road_holding_improvement_pct": summ.get("corner_mean_road_holding_improvement_pct"),
                     "corner_mean_comfort_improvement_pct": summ.get("corner_mean_comfort_improvement_pct")}
        ck.write_pointer(self.run_dir, "best", d, num_timesteps=n, J_RH=float(summ.get("J_RH", j)),
                         road_holding_improvement_pct=summ.get("road_holding_improvement_pct"),
                         comfort_improvement_pct=summ.get("comfort_improvement_pct"), **extra)
        ck.prune(self.run_dir / "best", keep=1, protect=(d,))

    def checkpoint_now(self) -> Path:
        n = int(self.model.num_timesteps)
        d = ck.save_model_dir(self.run_dir / "checkpoints" / ck.step_name(n), self.model,
                              self.model.get_vec_normalize_env(), self._meta(self.model),
                              replay_buffer=self.save_replay_buffer, rng=True)
        ck.write_pointer(self.run_dir, "latest", d, num_timesteps=n, wall_s=round(self.wall_s(), 2))
        ck.prune(self.run_dir / "checkpoints", keep=self.keep, protect=(d,))
        self.last_ckpt_step = n
        self.on_checkpoint(n, self.wall_s())
        self.on_event(f"step {n}: checkpoint {d.name}")
        return d
