"""Training configs: rl-baselines3-zoo hyperparameter files validated into typed, frozen objects.

File format (``configs/ppo.yml``; the same file works with ``aero-bench train`` and with
``python -m rl_zoo3.train --algo ppo --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file ...``)::

    AeroQuarterCar-v0:            # one section per environment id (rl_zoo3's layout)
      n_timesteps: !!float 1e6    # required
      policy: 'MlpPolicy'         # required
      n_envs: 8
      normalize: true             # or "dict(norm_obs=True, norm_reward=False)" or a mapping
      env_kwargs:                 # keyword arguments of gym.make (aero_env.config.make_config)
        speed_kmh: 200
      policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"   # a string, as in rl_zoo3
      learning_rate: lin_3e-4     # a number or rl_zoo3's "lin_<initial>" schedule
      ...                         # the algorithm's constructor arguments
    aero-bench:                   # optional; read by aero-bench train only (rl_zoo3 ignores it)
      eval_freq: 50000            # env steps between evaluations by J_RH on held-out roads
      ...

Every key is checked before anything trains: an unknown key, a wrong type or value, or a
missing file raises :class:`ConfigError` naming the file and the field (``configs/ppo.yml:
AeroQuarterCar-v0.n_steps: expected an integer >= 2, got '64'``).  ``env_kwargs`` is validated by
:func:`aero_env.config.make_config` itself.
"""

from __future__ import annotations

import ast
import copy
import difflib
import inspect
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from aero_env import ENV_ID
from agents.residual import OBSERVERS, RESIDUAL_BASES

ALGOS = ("ppo", "sac", "td3")
RUN_SECTION = "aero-bench"
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")
# rl_zoo3 keys that aero-bench train does not implement (kept out of the shipped configs)
ZOO_ONLY_KEYS = ("env_wrapper", "vec_env_wrapper", "callback", "frame_stack", "monitor_kwargs",
                 "replay_buffer_class", "replay_buffer_kwargs", "normalize_kwargs")
ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus", "Identity")
OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD")
#: What PPO's critic reads besides the policy's observation (``aero-bench.critic_observation``;
#: :class:`agents.envs.PrivilegedCriticVecEnv`).
CRITIC_OBSERVATIONS = ("sensors", "state")
#: PPO's action distributions (``aero-bench.action_distribution``; agents/policies.py)
ACTION_DISTRIBUTIONS = ("gaussian", "bounded_mean_gaussian", "squashed_gaussian")


class ConfigError(ValueError):
    """A training config is invalid; the message names the file and the field."""


# ---------------------------------------------------------------------- value checkers
class _Bad(Exception):
    """Raised by a checker: ``expected`` describes what the field accepts."""

    def __init__(self, expected: str) -> None:
        super().__init__(expected)
        self.expected = expected


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def c_int(lo: int | None = None, hi: int | None = None, also: tuple[int, ...] = ()) -> Callable[[Any], int]:
    desc = "an integer" + (f" >= {lo}" if lo is not None else "") + (f" <= {hi}" if hi is not None else "")
    if also:
        desc += " or " + " or ".join(map(str, also))

    def check(v: Any) -> int:
        if _is_num(v) and float(v).is_integer() and not _is_int(v) and isinstance(v, float):
            v = int(v)  # 1e5 written as !!float
        if not _is_int(v):
            raise _Bad(desc)
        if v in also:
            return v
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise _Bad(desc)
        return v

    check.desc = desc  # type: ignore[attr-defined]
    return check


def c_float(lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> Callable[[Any], float]:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"<= {hi:g}")
    desc = "a number" + (" " + " and ".join(parts) if parts else "")

    def check(v: Any) -> float:
        if not _is_num(v):
            raise _Bad(desc)
        v = float(v)
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise _Bad(desc)
        if hi is not None and v > hi:
            raise _Bad(desc)
        return v

    return check


def c_bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _Bad("true or false")
    return v


def c_choice(*choices: str) -> Callable[[Any], str]:
    def check(v: Any) -> str:
        if v not in choices:
            raise _Bad(f"one of {list(choices)}")
        return v

    return check


def c_optional(inner: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if v is None:
            return None
        try:
            return inner(v)
        except _Bad as e:
            raise _Bad(e.expected + " or null") from None

    return check


_LIN = re.compile(r"^lin_([0-9.eE+-]+)$")


def c_schedule(lo_open: bool = True) -> Callable[[Any], float | str]:
    """A positive number or rl_zoo3's linear schedule string ``lin_<initial value>``."""
    desc = "a positive number or 'lin_<initial value>'"

    def check(v: Any) -> float | str:
        if isinstance(v, str):
            m = _LIN.match(v.strip())
            try:
                ok = m is not None and float(m.group(1)) > 0
            except ValueError:
                ok = False
            if not ok:
                raise _Bad(desc)
            return v.strip()
        if not _is_num(v) or v <= 0:
            raise _Bad(desc)
        return float(v)

    return check


def c_train_freq(v: Any) -> int | tuple[int, str]:
    desc = "a positive integer or [n, 'step' | 'episode']"
    if _is_int(v) and v >= 1:
        return v
    if isinstance(v, (list, tuple)) and len(v) == 2 and _is_int(v[0]) and v[0] >= 1 and v[1] in ("step", "episode"):
        return (int(v[0]), str(v[1]))
    raise _Bad(desc)


def c_ent_coef(v: Any) -> float | str:
    desc = "a non-negative number, 'auto' or 'auto_<initial value>'"
    if isinstance(v, str):
        if v == "auto":
            return v
        if v.startswith("auto_"):
            try:
                if float(v[5:]) > 0:
                    return v
            except ValueError:
                pass
        raise _Bad(desc)
    if _is_num(v) and v >= 0:
        return float(v)
    raise _Bad(desc)


def c_target_entropy(v: Any) -> float | str:
    if v == "auto":
        return v
    if _is_num(v):
        return float(v)
    raise _Bad("'auto' or a number")


# ---------------------------------------------------------------------- algorithm hyperparameters
_GAMMA = c_float(0.0, 1.0, lo_open=True)
_SCHED = c_schedule()
_OFF_POLICY_COMMON = {
    "learning_rate": _SCHED,
    "buffer_size": c_int(1),
    "learning_starts": c_int(0),
    "batch_size": c_int(1),
    "tau": c_float(0.0, 1.0, lo_open=True),
    "gamma": _GAMMA,
    "train_freq": c_train_freq,
    "gradient_steps": c_int(1, also=(-1,)),
    "optimize_memory_usage": c_bool,
    "n_steps": c_int(1),   # n-step returns (SB3 >= 2.6's NStepReplayBuffer); default 1
    "stats_window_size": c_int(1),
    "noise_type": c_optional(c_choice(*NOISE_TYPES)),   # rl_zoo3's action-noise keys
    "noise_std": c_float(0.0),
}
ALGO_KEYS: dict[str, dict[str, Callable[[Any], Any]]] = {
    "ppo": {
        "learning_rate": _SCHED,
        "n_steps": c_int(2),
        "batch_size": c_int(2),
        "n_epochs": c_int(1),
        "gamma": _GAMMA,
        "gae_lambda": c_float(0.0, 1.0),
        "clip_range": _SCHED,
        "clip_range_vf": c_optional(_SCHED),
        "normalize_advantage": c_bool,
        "ent_coef": c_float(0.0),
        "vf_coef": c_float(0.0),
        "max_grad_norm": c_float(0.0, lo_open=True),
        "use_sde": c_bool,
        "sde_sample_freq": c_int(-1),
        "target_kl": c_optional(c_float(0.0, lo_open=True)),
        "stats_window_size": c_int(1),
    },
    "sac": {
        **_OFF_POLICY_COMMON,
        "ent_coef": c_ent_coef,
        "target_update_interval": c_int(1),
        "target_entropy": c_target_entropy,
        "use_sde": c_bool,
        "sde_sample_freq": c_int(-1),
        "use_sde_at_warmup": c_bool,
    },
    "td3": {
        **_OFF_POLICY_COMMON,
        "policy_delay": c_int(1),
        "target_policy_noise": c_float(0.0),
        "target_noise_clip": c_float(0.0),
    },
}
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")


# ---------------------------------------------------------------------- typed objects
@dataclass(frozen=True)
class NormalizeConfig:
    """``VecNormalize`` settings (rl_zoo3's ``normalize``); ``gamma`` follows the algorithm's."""

    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    epsilon: float = 1e-8

    def kwargs(self, gamma: float) -> dict[str, Any]:
        return {**asdict(self), "gamma": gamma}


_NORMALIZE_KEYS = {
    "norm_obs": c_bool, "norm_reward": c_bool, "clip_obs": c_float(0.0, lo_open=True),
    "clip_reward": c_float(0.0, lo_open=True), "epsilon": c_float(0.0, lo_open=True),
    "gamma": _GAMMA,
}


@dataclass(frozen=True)
class NoiseConfig:
    """Action noise of TD3/SAC (rl_zoo3's ``noise_type`` / ``noise_std``)."""

    kind: str
    std: float


@dataclass(frozen=True)
class RunSettings:
    """The ``aero-bench`` section: how ``aero-bench train`` runs (rl_zoo3 ignores it).

    Attributes
    ----------
    eval_freq : int
        Environment steps between periodic evaluations (J_RH on held-out road seeds).
    n_eval_episodes : int
        Held-out road seeds per evaluation (``agents.seeds.eval_seeds``).
    eval_duration_s : float
        Episode length of the evaluation episodes [s].
    checkpoint_freq : int
        Environment steps between checkpoints.
    keep_checkpoints : int
        Checkpoints kept (older ones are deleted once a newer one is complete).
    save_replay_buffer : bool
        Save the replay buffer with each checkpoint (off-policy algorithms: exact resume).
    torch_threads : int
        ``torch.set_num_threads`` (1 is fastest for these small networks on 2 cores).
    device : str
        Torch device.
    backend : {"native", "dummy"}
        Vector-env backend of :func:`agents.envs.make_training_vec_env`: ``"native"`` (default; the
        batched native vector env through the SB3 adapter, one core for all cars: PPO's shipped
        config learns ~8x faster on it than the 8 ``DummyVecEnv`` envs before, benchmarks/sb3_throughput.py)
        or ``"dummy"`` (``DummyVecEnv`` over single envs, what rl_zoo3 builds).
    reward_baseline : {"none", "passive_twin"}
        ``"passive_twin"`` trains on the env's reward minus the reward a passive car earns on
        the same road (:class:`agents.envs.PassiveBaselineReward`): the subtracted term does not
        depend on the policy, so the optimum is unchanged, and most of the road-driven variance
        of the return cancels.
    corner_weights : list of float or None
        ``AeroFullCar-v0`` with ``backend: native`` only: weights (FL, FR, RL, RR) of the corners'
        road-holding reward terms in training (default None: their mean, the env's reward);
        :class:`agents.envs.PassiveTwinVecEnv`.  A training device: it changes the objective.
    action_distribution : {"gaussian", "bounded_mean_gaussian", "squashed_gaussian"}
        PPO's action distribution: ``"gaussian"`` (SB3's ``MlpPolicy``: the sample is clipped to
        the bounds), ``"bounded_mean_gaussian"`` (:class:`agents.policies.BoundedMeanMlpPolicy`: the
        same with the mean ``tanh``-bounded to the action bounds) or ``"squashed_gaussian"``
        (:class:`agents.policies.SquashedMlpPolicy`: ``tanh`` of a Gaussian, every sample inside the
        bounds).  rl_zoo3 ignores this section and
        trains the clipped Gaussian.
    learning_rate_floor : list [floor, steps] or None
        PPO only, with a numeric ``learning_rate``: the rate falls linearly from ``learning_rate`` to
        ``floor`` (> 0, <= ``learning_rate``) over the first ``steps`` env steps and is then held at
        ``floor`` (:class:`agents.schedules.FloorSchedule`; a function of the step count, so a resumed
        run continues it).  Default None: the constant ``learning_rate``.  Not a decay to 0: the policy
        keeps learning at ``floor`` for the rest of the run (agents/README.md, "No drift").
        rl_zoo3 ignores it (constant rate).
    eval_conditions : list of dict or None
        Conditions of the periodic evaluation, each a mapping of some of ``speed_kmh``, ``iri`` and
        ``airfoil_area`` laid over the training ``env_kwargs`` without ``randomize``: every one runs on
        the same held-out roads and the best model minimises the mean over all of those episodes (the
        same number of roads per condition: the mean over conditions).  Default None: one evaluation
        in the training condition itself (with ``randomize``, a random draw per road).  For a
        generalist trained with ``randomize``: select on the grid it is scored on (agents/README.md,
        "A generalist").
    residual_on : {"lqg"} or None
        PPO on ``AeroQuarterCar-v0`` only: learn a residual on ``lqg`` (:mod:`agents.residual`): the policy reads
        the sensors, ``lqg``'s command and its Kalman estimate, and the command is ``clip(a_lqg + residual_scale r,
        -1, 1)``; the agent starts as ``lqg``.  Default None: the policy's output is the command.  rl_zoo3 ignores it.
    residual_scale : float
        The residual's scale (> 0; default 1: ``r`` spans the whole command range).
    log_std_min : float or None
        PPO with ``action_distribution`` ``bounded_mean_gaussian`` / ``squashed_gaussian`` or ``critic_observation:
        state`` (the policy classes of :mod:`agents.policies`): a floor under the Gaussian's log std
        (:class:`agents.policies.LogStdFloorMixin`).  Default None: SB3's free log std.  rl_zoo3 ignores it.
    observer : {"kalman"} or None
        On ``AeroQuarterCar-v0`` only: the policy also reads ``lqg``'s Kalman estimate, a filter of the sensors
        (:mod:`agents.residual`, :class:`baselines.residual.KalmanObserver`): a policy with memory; its output is
        the command.  Not with ``residual_on`` (which reads the estimate already).  Default None: the sensors
        alone.  rl_zoo3 ignores it.
    critic_observation : {"sensors", "state"}
        PPO with ``backend: native`` only: what the value network reads.  ``"sensors"`` (default): the
        policy's observation, as SB3 does.  ``"state"``: the observation followed by the simulator's
        states of the car and of its passive twin (:class:`agents.envs.PrivilegedCriticVecEnv`); the
        actor still reads the observation alone (:class:`agents.policies.ActorCriticExtractor`), so
        the trained and exported policy needs only the sensors (agents/README.md, "A privileged
        critic").  rl_zoo3 ignores it.
    action_range : float or None
        SAC / TD3 only: the policy acts in ``[-action_range, action_range]`` instead of the env's
        ``[-1, 1]``; :class:`agents.envs.ActionRangeVecEnv` clips its actions to the stop (``[-1, 1]``)
        before the env sees them.  With ``action_range > 1`` the squashed actor reaches the stop with
        a finite pre-tanh mean, so a saturated command no longer costs entropy (agents/README.md,
        "SAC: action range").  The saved model's action space is the wider Box; its weights-only
        export stores it as ``action_low`` / ``action_high`` and every evaluation env clips to the
        stop, so the evaluated actions are the trained ones.  Default None: the env's bounds.
        rl_zoo3 ignores it.
    """

    eval_freq: int = 50_000
    n_eval_episodes: int = 10
    eval_duration_s: float = 10.0
    checkpoint_freq: int = 100_000
    keep_checkpoints: int = 2
    save_replay_buffer: bool = True
    torch_threads: int = 1
    device: str = "cpu"
    backend: str = "native"
    reward_baseline: str = "none"
    corner_weights: list[float] | None = None
    action_distribution: str = "gaussian"
    learning_rate_floor: list[float] | None = None
    eval_conditions: list[dict[str, float]] | None = None
    action_range: float | None = None
    critic_observation: str = "sensors"
    residual_on: str | None = None
    residual_scale: float = 1.0
    observer: str | None = None
    log_std_min: float | None = None

    @property
    def front(self) -> dict[str, Any]:
        """The run's front end as the weights-only manifest records it (:func:`agents.residual.front_of`):
        ``{"residual": {"base": ..., "scale": ...}}``, ``{"observer": ...}`` or ``{}``."""
        if self.residual_on is not None:
            return {"residual": {"base": self.residual_on, "scale": self.residual_scale}}
        return {} if self.observer is None else {"observer": self.observer}


def c_action_range(v: Any) -> float:
    desc = "a finite number > 0 (the policy's action bound; the env clips to its stop at 1)"
    if not _is_num(v) or not math.isfinite(float(v)) or float(v) <= 0.0:
        raise _Bad(desc)
    return float(v)


def c_learning_rate_floor(v: Any) -> list[float]:
    desc = "[floor, steps]: floor > 0 (a learning rate), steps an integer >= 1 (env steps)"
    if not isinstance(v, (list, tuple)) or len(v) != 2 or not all(_is_num(x) for x in v):
        raise _Bad(desc)
    floor, steps = float(v[0]), float(v[1])
    if not (math.isfinite(floor) and floor > 0.0 and math.isfinite(steps) and steps >= 1 and steps.is_integer()):
        raise _Bad(desc)
    return [floor, int(steps)]


#: The condition keys ``eval_conditions`` may set (``make_config``'s names).
EVAL_CONDITION_KEYS = ("speed_kmh", "iri", "airfoil_area")


def c_eval_conditions(v: Any) -> list[dict[str, float]]:
    desc = f"a non-empty list of mappings of {list(EVAL_CONDITION_KEYS)} to numbers"
    if not isinstance(v, (list, tuple)) or not v:
        raise _Bad(desc)
    out = []
    for c in v:
        if not isinstance(c, dict) or not c or not all(k in EVAL_CONDITION_KEYS and _is_num(x) for k, x in c.items()):
            raise _Bad(desc)
        out.append({k: float(x) for k, x in c.items()})
    return out


def c_corner_weights(v: Any) -> list[float]:
    desc = "4 non-negative numbers [FL, FR, RL, RR], not all 0"
    if not isinstance(v, (list, tuple)) or len(v) != 4 or not all(_is_num(x) and x >= 0 for x in v) or sum(v) <= 0:
        raise _Bad(desc)
    return [float(x) for x in v]


_RUN_KEYS = {
    "eval_freq": c_int(1), "n_eval_episodes": c_int(1, 10_000), "eval_duration_s": c_float(0.0, lo_open=True),
    "checkpoint_freq": c_int(1), "keep_checkpoints": c_int(1), "save_replay_buffer": c_bool,
    "torch_threads": c_int(1), "device": c_choice("cpu", "cuda", "auto"), "backend": c_choice("dummy", "native"),
    "reward_baseline": c_choice("none", "passive_twin"), "corner_weights": c_optional(c_corner_weights),
    "action_distribution": c_choice(*ACTION_DISTRIBUTIONS),
    "learning_rate_floor": c_optional(c_learning_rate_floor), "eval_conditions": c_optional(c_eval_conditions),
    "action_range": c_optional(c_action_range), "critic_observation": c_choice(*CRITIC_OBSERVATIONS),
    "residual_on": c_optional(c_choice(*RESIDUAL_BASES)), "residual_scale": c_float(0.0, lo_open=True),
    "observer": c_optional(c_choice(*OBSERVERS)), "log_std_min": c_optional(c_float(-20.0, 2.0)),
}


@dataclass(frozen=True)
class TrainConfig:
    """A validated training config (one environment section of one file, plus the run section).

    ``hyperparams`` holds the algorithm's constructor arguments as written (numbers, schedule
    strings); :meth:`sb3_kwargs` turns them into stable-baselines3 objects.  ``section`` is the
    resolved environment section in rl_zoo3's format (what ``config.yml`` of a run holds).
    """

    algo: str
    env_id: str
    source: str
    n_timesteps: int
    policy: str
    n_envs: int
    normalize: NormalizeConfig | None
    env_kwargs: dict[str, Any]
    policy_kwargs_text: str | None
    hyperparams: dict[str, Any]
    noise: NoiseConfig | None
    run: RunSettings = field(default_factory=RunSettings)
    section: dict[str, Any] = field(default_factory=dict)

    @property
    def gamma(self) -> float:
        return float(self.hyperparams.get("gamma", 0.99))

    @property
    def action_dim(self) -> int:
        """Actions per environment step: 4 for ``AeroFullCar-v0`` (one per corner), else 1."""
        return 4 if self.env_id == "AeroFullCar-v0" else 1

    @property
    def is_full_car(self) -> bool:
        return self.env_id == "AeroFullCar-v0"

    def env_config(self):
        from aero_env.config import make_config

        return make_config(**({"vehicle": "full_car"} if self.is_full_car else {}), **self.env_kwargs)

    def policy_class(self):
        """The ``policy`` argument of the SB3 constructor: the config's policy name, or
        :class:`agents.policies.SquashedMlpPolicy` for ``action_distribution: squashed_gaussian``."""
        from agents import policies

        gaussian = policies.PrivilegedCriticMlpPolicy if self.run.critic_observation == "state" else self.policy
        return {"squashed_gaussian": policies.SquashedMlpPolicy,
                "bounded_mean_gaussian": policies.BoundedMeanMlpPolicy}.get(self.run.action_distribution, gaussian)

    def policy_kwargs(self) -> dict[str, Any]:
        return parse_policy_kwargs(self.policy_kwargs_text) if self.policy_kwargs_text else {}

    def sb3_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the SB3 algorithm constructor (without policy, env, seed)."""
        from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

        kw: dict[str, Any] = {}
        for k, v in self.hyperparams.items():
            if k in ("noise_type", "noise_std"):
                continue
            if k in SCHEDULE_KEYS and v is not None:
                if isinstance(v, str):
                    v = LinearSchedule(float(_LIN.match(v).group(1)), 0.0, 1.0)  # type: ignore[union-attr]
                elif k != "learning_rate":
                    v = ConstantSchedule(float(v))
            kw[k] = v
        if self.policy_kwargs_text:
            kw["policy_kwargs"] = self.policy_kwargs()
        if self.noise is not None and self.noise.std > 0:
            import numpy as np
            from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

            cls = NormalActionNoise if self.noise.kind == "normal" else OrnsteinUhlenbeckActionNoise
            kw["action_noise"] = cls(mean=np.zeros(self.action_dim), sigma=self.noise.std * np.ones(self.action_dim))
        return kw

    def to_yaml_dict(self) -> dict[str, Any]:
        """The resolved config as a file of the same format (``n_timesteps`` as trained)."""
        return {self.env_id: copy.deepcopy(self.section), RUN_SECTION: asdict(self.run)}

    def summary(self) -> dict[str, Any]:
        return {"algo": self.algo, "env_id": self.env_id, "source": self.source, **self.to_yaml_dict()}


# ---------------------------------------------------------------------- safe evaluation of strings
def _safe_eval(text: str, where: str, allow_names: bool) -> Any:
    """Evaluate a Python literal that may use ``dict(...)`` and ``nn.<Activation>`` (rl_zoo3 evals it)."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise _Bad(f"a Python expression such as \"dict(net_arch=[64, 64])\" ({e.msg})") from None

    def ev(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = ev(node.operand)
            if _is_num(v):
                return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, (ast.List, ast.Tuple)):
            vals = [ev(e) for e in node.elts]
            return vals if isinstance(node, ast.List) else tuple(vals)
        if isinstance(node, ast.Dict):
            return {ev(k): ev(v) for k, v in zip(node.keys, node.values, strict=True) if k is not None}
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
            return {kw.arg: ev(kw.value) for kw in node.keywords if kw.arg is not None}
        if allow_names and isinstance(node, ast.Attribute):
            dotted = ast.unparse(node)
            return _resolve_torch_name(dotted)
        raise _Bad(f"a literal (numbers, strings, lists, dict(...), nn.<activation>); "
                   f"{ast.unparse(node)!r} is not allowed")

    return ev(tree.body)


def _resolve_torch_name(dotted: str) -> Any:
    import torch

    parts = dotted.split(".")
    if parts[0] in ("th", "torch"):
        parts = parts[1:]
    if len(parts) == 2 and parts[0] == "nn" and parts[1] in ACTIVATIONS:
        return getattr(torch.nn, parts[1])
    if len(parts) == 2 and parts[0] == "optim" and parts[1] in OPTIMIZERS:
        return getattr(torch.optim, parts[1])
    raise _Bad(f"nn.<one of {list(ACTIVATIONS)}> or th.optim.<one of {list(OPTIMIZERS)}>, not {dotted!r}")


def parse_policy_kwargs(text: str) -> dict[str, Any]:
    v = _safe_eval(text, "policy_kwargs", allow_names=True)
    if not isinstance(v, dict):
        raise _Bad("a dict, e.g. \"dict(net_arch=[64, 64])\"")
    return v


def _check_policy_kwargs(algo: str, policy: str, kw: dict[str, Any]) -> None:
    """Keys against the SB3 policy class's constructor; light type checks of the common ones."""
    from agents.algos import algo_class

    cls = algo_class(algo).policy_aliases[policy]
    params = [p for p in inspect.signature(cls.__init__).parameters
              if p not in ("self", "observation_space", "action_space", "lr_schedule", "use_sde")]
    for k, v in kw.items():
        if k not in params:
            raise _Bad(f"keys among {params}; unknown key {k!r}" + _did_you_mean(k, params))
        if k == "net_arch":
            ok = isinstance(v, list) and all(_is_int(x) and x > 0 for x in v)
            ok = ok or (isinstance(v, dict) and set(v) <= {"pi", "vf", "qf"}
                        and all(isinstance(x, list) and all(_is_int(y) and y > 0 for y in x) for x in v.values()))
            if not ok:
                raise _Bad("net_arch as a list of layer sizes or dict(pi=[...], vf=[...]/qf=[...])")
        elif k in ("log_std_init",) and not _is_num(v):
            raise _Bad(f"{k} as a number")
        elif k in ("ortho_init", "squash_output", "share_features_extractor", "full_std", "use_expln") \
                and not isinstance(v, bool):
            raise _Bad(f"{k} as True or False")
        elif k == "n_critics" and not (_is_int(v) and v >= 1):
            raise _Bad("n_critics as a positive integer")
        elif k in ("optimizer_kwargs", "features_extractor_kwargs") and not isinstance(v, dict):
            raise _Bad(f"{k} as dict(...)")
        elif k == "activation_fn" and not (isinstance(v, type)):
            raise _Bad("activation_fn as nn.<activation>")
        elif k == "features_extractor_class":
            raise _Bad("no features_extractor_class (not supported by aero-bench train)")


def _did_you_mean(name: str, known: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


# ---------------------------------------------------------------------- loading
#: Largest config file read [bytes].
MAX_CONFIG_BYTES = 1 << 20


def load_yaml(path: str | Path) -> dict[str, Any]:
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {str(path)!r}" + ("" if not p.exists() else " (not a file)"))
    if p.stat().st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: {p.stat().st_size} bytes, more than {MAX_CONFIG_BYTES} for a config file")
    try:
        data = yaml.safe_load(p.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of environment ids to hyperparameters, "
                          f"got {type(data).__name__}")
    return data


def load_config(path: str | Path, algo: str, env_id: str | None = None, n_timesteps: int | None = None) -> TrainConfig:
    """Read and validate ``path`` for ``algo`` and ``env_id``; :class:`ConfigError` names any bad field.

    ``env_id=None``: the environment of the file's one section among :data:`TRAIN_ENV_IDS`
    (``AeroQuarterCar-v0`` for ``configs/ppo.yml``, ``AeroFullCar-v0`` for ``configs/ppo_fullcar.yml``).
    """
    if algo not in ALGOS:
        raise ConfigError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    data = load_yaml(path)
    if env_id is None:
        env_id = config_env_id(data, str(path))
    return config_from_dict(data, algo, env_id, source=str(path), n_timesteps=n_timesteps)


#: The environments a config may train (``agents.envs.TRAIN_ENV_IDS``).
TRAIN_ENV_IDS = ("AeroQuarterCar-v0", "AeroFullCar-v0")


def config_env_id(data: Mapping[str, Any], source: str = "<dict>") -> str:
    """The environment id a config trains: its one top-level section among :data:`TRAIN_ENV_IDS`
    (``AeroQuarterCar-v0`` when it has none, so that the error names the missing section)."""
    found = [k for k in data if k in TRAIN_ENV_IDS]
    if len(found) > 1:
        raise ConfigError(f"{source}: sections for several environments {found}; one config file trains "
                          f"one environment (split the file)")
    return found[0] if found else ENV_ID


def config_from_dict(data: Mapping[str, Any], algo: str, env_id: str = ENV_ID, source: str = "<dict>",
                     n_timesteps: int | None = None) -> TrainConfig:
    """Validate ``data`` (the parsed YAML) for ``algo`` and ``env_id``, one section / field group per step."""
    errors = _Errors(source)
    sec = _env_section(data, env_id, errors)
    p = env_id + "."
    _check_section_keys(sec, algo, p, errors)
    steps = _n_timesteps(sec, p, n_timesteps, errors)
    sec["n_timesteps"] = steps
    _check_policy(sec, algo, p, errors)
    n_envs = _n_envs(sec, p, errors)
    hyper = _hyperparams(sec, algo, p, errors)
    noise = _noise(hyper, p, errors)
    _check_ppo_batch_size(algo, hyper, n_envs, p, errors)
    normalize = None
    if "normalize" in sec:
        normalize = _normalize(sec["normalize"], p + "normalize", errors.bad)
    pk_text = _policy_kwargs_text(sec, algo, p, errors)
    env_kwargs = _env_kwargs(sec, p, errors, env_id)
    run = RunSettings()
    if RUN_SECTION in data:
        run = _run_settings(data[RUN_SECTION], errors.err, errors.bad)
    if run.corner_weights is not None and (env_id != "AeroFullCar-v0" or run.backend != "native"):
        raise errors.err(f"{RUN_SECTION}.corner_weights", "only for AeroFullCar-v0 with backend: native")
    if run.action_distribution != "gaussian" and algo != "ppo":
        raise errors.err(f"{RUN_SECTION}.action_distribution",
                         f"only for ppo ({algo}'s actor is squashed already); remove it")
    if run.action_range is not None and algo not in ("sac", "td3"):
        raise errors.err(f"{RUN_SECTION}.action_range",
                         f"only for sac and td3 (a squashed actor), got algo {algo!r}; remove it")
    if run.critic_observation != "sensors" and (algo != "ppo" or run.backend != "native"):
        raise errors.err(f"{RUN_SECTION}.critic_observation",
                         f"{run.critic_observation!r} only for ppo with backend: native (got algo {algo!r}, "
                         f"backend {run.backend!r}); remove it")
    if run.residual_on is not None and (algo != "ppo" or env_id != "AeroQuarterCar-v0"):
        raise errors.err(f"{RUN_SECTION}.residual_on",
                         f"{run.residual_on!r} only for ppo on AeroQuarterCar-v0 (got algo {algo!r}, {env_id}); "
                         f"remove it")
    if run.log_std_min is not None and (algo != "ppo" or (run.action_distribution == "gaussian"
                                                          and run.critic_observation == "sensors")):
        raise errors.err(f"{RUN_SECTION}.log_std_min",
                         f"only for ppo with action_distribution bounded_mean_gaussian / squashed_gaussian or "
                         f"critic_observation: state (aero-bench's policy classes; got algo {algo!r}, "
                         f"action_distribution {run.action_distribution!r}); remove it")
    if run.observer is not None and (env_id != "AeroQuarterCar-v0" or run.residual_on is not None):
        raise errors.err(f"{RUN_SECTION}.observer",
                         f"{run.observer!r} only on AeroQuarterCar-v0 and without residual_on (got {env_id}, "
                         f"residual_on {run.residual_on!r}); remove it")
    _check_learning_rate_floor(run, hyper, algo, errors)
    for i, cond in enumerate(run.eval_conditions or []):
        _check_env_kwargs(eval_condition(env_kwargs, cond), f"{RUN_SECTION}.eval_conditions[{i}]", errors.err, env_id)

    return TrainConfig(
        algo=algo, env_id=env_id, source=source, n_timesteps=steps, policy=sec["policy"], n_envs=n_envs,
        normalize=normalize, env_kwargs=copy.deepcopy(env_kwargs), policy_kwargs_text=pk_text,
        hyperparams=hyper, noise=noise, run=run, section=sec,
    )


def eval_condition(env_kwargs: Mapping[str, Any], condition: Mapping[str, float]) -> dict[str, Any]:
    """The env_kwargs of one ``eval_conditions`` entry: ``condition`` over ``env_kwargs`` without ``randomize``."""
    return {**{k: v for k, v in env_kwargs.items() if k != "randomize"}, **condition}


def _check_learning_rate_floor(run: RunSettings, hyper: Mapping[str, Any], algo: str, errors: _Errors) -> None:
    """``learning_rate_floor``: PPO only, below a numeric ``learning_rate``."""
    if run.learning_rate_floor is None:
        return
    where = f"{RUN_SECTION}.learning_rate_floor"
    if algo != "ppo":
        raise errors.err(where, f"only for ppo, got algo {algo!r}; remove it")
    lr = hyper.get("learning_rate", 3e-4)
    if isinstance(lr, str):
        raise errors.err(where, f"needs a numeric learning_rate (the start of the fall), got {lr!r}")
    if run.learning_rate_floor[0] > lr:
        raise errors.err(where, f"floor {run.learning_rate_floor[0]!r} is above learning_rate {lr!r}")


@dataclass(frozen=True)
class _Errors:
    """:class:`ConfigError` factories naming the config's ``source`` and the field."""

    source: str

    def err(self, where: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}: {msg}")

    def bad(self, where: str, expected: str, value: Any) -> ConfigError:
        return self.err(where, f"expected {expected}, got {value!r}")


def _env_section(data: Mapping[str, Any], env_id: str, errors: _Errors) -> dict[str, Any]:
    """The top-level keys (``env_id``, the run section, registered ids only); a copy of ``env_id``'s section."""
    import gymnasium as gym

    import aero_env  # noqa: F401  (registers the environment ids looked up in gym.registry)

    for top in data:
        if top == env_id or top == RUN_SECTION or top in ("default", "atari"):
            continue
        if not isinstance(top, str) or top not in gym.registry:
            raise errors.err(str(top), "unknown top-level key: neither a registered environment id nor "
                             f"{RUN_SECTION!r}" + _did_you_mean(str(top), [env_id, RUN_SECTION]))
    if env_id not in data:
        raise errors.err(env_id, f"missing section for environment {env_id!r} (top-level keys: {list(data)})")
    section = data[env_id]
    if not isinstance(section, dict):
        raise errors.bad(env_id, "a mapping of hyperparameters", section)
    return copy.deepcopy(dict(section))


def _check_section_keys(sec: dict[str, Any], algo: str, p: str, errors: _Errors) -> None:
    """No rl_zoo3-only or unknown keys for ``algo``; the required keys present."""
    common = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs"}
    algo_keys = ALGO_KEYS[algo]
    known = sorted(common | set(algo_keys))
    for k in sec:
        if k in ZOO_ONLY_KEYS:
            raise errors.err(p + str(k), "an rl_zoo3 key that aero-bench train does not support; remove it")
        if k not in common and k not in algo_keys:
            other = [a for a in ALGOS if a != algo and k in ALGO_KEYS[a]]
            hint = f" (it is a {'/'.join(other)} hyperparameter)" if other else _did_you_mean(str(k), known)
            raise errors.err(p + str(k), f"unknown key for {algo}{hint}; known keys: {known}")
    for req in ("n_timesteps", "policy"):
        if req not in sec:
            raise errors.err(p + req, "missing (required)")


def _n_timesteps(sec: dict[str, Any], p: str, n_timesteps: int | None, errors: _Errors) -> int:
    """The section's ``n_timesteps`` (validated), or the ``--timesteps`` override."""
    try:
        steps = c_int(1)(sec["n_timesteps"])
    except _Bad as e:
        raise errors.bad(p + "n_timesteps", e.expected, sec["n_timesteps"]) from None
    if n_timesteps is not None:
        if not _is_int(n_timesteps) or n_timesteps < 1:
            raise ConfigError(f"--timesteps must be a positive integer, got {n_timesteps!r}")
        steps = int(n_timesteps)
    return steps


def _check_policy(sec: dict[str, Any], algo: str, p: str, errors: _Errors) -> None:
    from agents.algos import algo_class

    policies = sorted(k for k in algo_class(algo).policy_aliases if k == "MlpPolicy")
    if sec["policy"] not in policies:
        raise errors.bad(p + "policy", f"one of {policies}", sec["policy"])


def _n_envs(sec: dict[str, Any], p: str, errors: _Errors) -> int:
    try:
        return c_int(1, 256)(sec.get("n_envs", 1))
    except _Bad as e:
        raise errors.bad(p + "n_envs", e.expected, sec.get("n_envs")) from None


def _hyperparams(sec: dict[str, Any], algo: str, p: str, errors: _Errors) -> dict[str, Any]:
    """``algo``'s hyperparameters present in the section, each through its checker (tuples back as lists)."""
    hyper: dict[str, Any] = {}
    for k, check in ALGO_KEYS[algo].items():
        if k in sec:
            try:
                hyper[k] = check(sec[k])
            except _Bad as e:
                raise errors.bad(p + k, e.expected, sec[k]) from None
            if isinstance(hyper[k], tuple):
                sec[k] = list(hyper[k])
    return hyper


def _noise(hyper: dict[str, Any], p: str, errors: _Errors) -> NoiseConfig | None:
    """The action noise: ``noise_type`` and ``noise_std`` both or neither."""
    if "noise_type" not in hyper and "noise_std" not in hyper:
        return None
    if hyper.get("noise_type") is None or "noise_std" not in hyper:
        raise errors.err(p + ("noise_std" if "noise_type" in hyper else "noise_type"),
                         "noise_type and noise_std go together")
    return NoiseConfig(hyper["noise_type"], hyper["noise_std"])


def _check_ppo_batch_size(algo: str, hyper: dict[str, Any], n_envs: int, p: str, errors: _Errors) -> None:
    """PPO: the minibatch must fit in one rollout (n_steps * n_envs)."""
    if algo != "ppo":
        return
    rollout = hyper.get("n_steps", 2048) * n_envs
    if hyper.get("batch_size", 64) > rollout:
        raise errors.err(p + "batch_size", f"{hyper.get('batch_size', 64)} exceeds n_steps * n_envs = {rollout}")


def _policy_kwargs_text(sec: dict[str, Any], algo: str, p: str, errors: _Errors) -> str | None:
    """``policy_kwargs`` as rl_zoo3's string (a mapping is turned into one), checked against the policy class."""
    if "policy_kwargs" not in sec or sec["policy_kwargs"] is None:
        return None
    v = sec["policy_kwargs"]
    if isinstance(v, dict):
        v = "dict(" + ", ".join(f"{k}={val!r}" for k, val in v.items()) + ")"
        sec["policy_kwargs"] = v
    if not isinstance(v, str):
        raise errors.bad(p + "policy_kwargs", "a string such as \"dict(net_arch=[64, 64])\" (rl_zoo3's format)", v)
    try:
        kw = parse_policy_kwargs(v)
        _check_policy_kwargs(algo, sec["policy"], kw)
    except _Bad as e:
        raise errors.bad(p + "policy_kwargs", e.expected, v) from None
    return v


def _env_kwargs(sec: dict[str, Any], p: str, errors: _Errors, env_id: str = ENV_ID) -> dict[str, Any]:
    env_kwargs = sec.get("env_kwargs", {}) or {}
    if not isinstance(env_kwargs, dict):
        raise errors.bad(p + "env_kwargs", "a mapping of environment keyword arguments", env_kwargs)
    _check_env_kwargs(env_kwargs, p + "env_kwargs", errors.err, env_id)
    return env_kwargs


def _normalize(v: Any, where: str, bad) -> NormalizeConfig | None:
    if isinstance(v, bool):
        return NormalizeConfig() if v else None
    if isinstance(v, str):
        try:
            v = _safe_eval(v, where, allow_names=False)
        except _Bad as e:
            raise bad(where, "true, false, a mapping or \"dict(norm_obs=..., norm_reward=...)\"; " + e.expected,
                      v) from None
    if not isinstance(v, dict):
        raise bad(where, "true, false, a mapping or \"dict(norm_obs=..., norm_reward=...)\"", v)
    out = {}
    for k, val in v.items():
        if k not in _NORMALIZE_KEYS:
            raise bad(f"{where}.{k}",
                      f"a key among {sorted(_NORMALIZE_KEYS)}" + _did_you_mean(str(k), list(_NORMALIZE_KEYS)), k)
        try:
            out[k] = _NORMALIZE_KEYS[k](val)
        except _Bad as e:
            raise bad(f"{where}.{k}", e.expected, val) from None
    out.pop("gamma", None)  # rl_zoo3 overrides it with the algorithm's gamma; so do we
    return NormalizeConfig(**out)


def _check_env_kwargs(env_kwargs: dict[str, Any], where: str, err, env_id: str = ENV_ID) -> None:
    from aero_env.config import make_config

    prof = env_kwargs.get("profile")
    if isinstance(prof, str) and not Path(prof).is_file():
        raise err(where + ".profile", f"file not found: {prof!r}")
    if "render_mode" in env_kwargs:
        raise err(where + ".render_mode", "training environments do not render")
    if "vehicle" in env_kwargs:
        raise err(where + ".vehicle", f"set by the environment id {env_id!r} (the section's name); remove it")
    vehicle = {"vehicle": "full_car"} if env_id == "AeroFullCar-v0" else {}
    try:
        make_config(**{**vehicle, **env_kwargs})
    except (TypeError, ValueError, OSError) as e:
        raise err(where, str(e)) from None


def _run_settings(v: Any, err, bad) -> RunSettings:
    if v is None:
        return RunSettings()
    if not isinstance(v, dict):
        raise bad(RUN_SECTION, "a mapping", v)
    names = [f.name for f in fields(RunSettings)]
    out = {}
    for k, val in v.items():
        if k not in _RUN_KEYS:
            raise err(f"{RUN_SECTION}.{k}", f"unknown key{_did_you_mean(str(k), names)}; known keys: {names}")
        try:
            out[k] = _RUN_KEYS[k](val)
        except _Bad as e:
            raise bad(f"{RUN_SECTION}.{k}", e.expected, val) from None
    return RunSettings(**out)
