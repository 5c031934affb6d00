"""Sweep files: an rl-zoo3 training config plus a ``sweep`` section (search space, seeds, scheduler).

::

    AeroQuarterCar-v0:              # the training config (configs/ppo.yml's format), the sweep's base
      n_timesteps: !!float 1e6
      ...
    aero-bench:                     # its run settings (evaluation, checkpoints)
      ...
    sweep:
      algo: ppo                     # required: ppo, sac or td3
      seeds: [0, 1, 2]              # training seeds every configuration runs with (or {first: 0, count: 3})
      num_samples: 4                # samples of the random dimensions per grid point (--num-samples)
      sample_seed: 0                # seed of those samples (the same file gives the same configurations)
      scheduler: none               # none, asha or median (--scheduler): early stopping by best J_RH
      grace_period: 200000          # env steps a trial runs before the scheduler may stop it
      reduction_factor: 3           # asha's
      space:                        # keys of the environment section (dotted into env_kwargs); each one of
        gamma: {grid: [0.95, 0.98]}                    # every value, crossed with the other grids
        n_epochs: {choice: [5, 10]}                    # one value at random per sample
        clip_range: {uniform: [0.1, 0.3]}              # uniform in [lo, hi]
        learning_rate: {loguniform: [1.0e-4, 1.0e-3], schedule: linear}   # log-uniform; "lin_<v>"

The configurations are the grid points x ``num_samples`` draws of the random dimensions (Ray
Tune's semantics of grid search and ``num_samples``), drawn here with ``numpy`` from
``sample_seed`` rather than by Tune, so that every configuration repeats over the same seeds and a
resumed sweep has the same configurations.  Drawn numbers are rounded to
:data:`SIGNIFICANT_DIGITS` significant digits, so a configuration's file, its table row and its
training use the same value.  Every configuration is validated as a training config
(:func:`agents.config.config_from_dict`) before anything runs; a bad field is an error naming the
file and the field.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import ALGOS, RUN_SECTION, ConfigError, TrainConfig, config_env_id, config_from_dict, load_yaml

SWEEP_SECTION = "sweep"
KINDS = ("grid", "choice", "uniform", "loguniform")
SCHEDULERS = ("none", "asha", "median")
SIGNIFICANT_DIGITS = 4
_SWEEP_KEYS = ("algo", "seeds", "num_samples", "sample_seed", "scheduler", "grace_period", "reduction_factor", "space")


@dataclass(frozen=True)
class Dimension:
    """One searched key: ``kind`` in :data:`KINDS`, ``values`` (grid / choice) or ``(lo, hi)``;
    ``schedule="linear"`` writes a number ``v`` as rl-zoo3's linear schedule ``lin_<v>``."""

    key: str
    kind: str
    values: tuple[Any, ...]
    schedule: str | None = None

    @property
    def random(self) -> bool:
        return self.kind != "grid"

    def draw(self, rng) -> Any:
        """One value of a random dimension from the numpy generator ``rng``."""
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        lo, hi = self.values
        x = rng.uniform(lo, hi) if self.kind == "uniform" else math.exp(rng.uniform(math.log(lo), math.log(hi)))
        return float(f"{x:.{SIGNIFICANT_DIGITS}g}")

    def written(self, value: Any) -> Any:
        """The value as it goes into the config file."""
        return f"lin_{value:g}" if self.schedule == "linear" else value


@dataclass(frozen=True)
class Configuration:
    """One point of the search space: its values (as written into the config: ``lin_0.001`` for a linear
    schedule), the config's data and the validated config."""

    index: int
    values: dict[str, Any]
    data: dict[str, Any]
    cfg: TrainConfig

    @property
    def id(self) -> str:
        return f"c{self.index:03d}"


@dataclass(frozen=True)
class Trial:
    """One (configuration, seed): an ``aero-bench train`` run directory ``trials/<id>``."""

    config: Configuration
    seed: int

    @property
    def id(self) -> str:
        return f"{self.config.id}_seed{self.seed}"


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    source: str
    sha256: str
    algo: str
    env_id: str
    base: dict[str, Any]
    dims: tuple[Dimension, ...]
    seeds: tuple[int, ...]
    num_samples: int
    sample_seed: int
    scheduler: str
    grace_period: int | None
    reduction_factor: int

    @property
    def name(self) -> str:
        return Path(self.source).stem


def _err(source: str, where: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: {SWEEP_SECTION}.{where}: {msg}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _positive_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def _dimension(source: str, key: Any, spec: Any) -> Dimension:
    where = f"space.{key}"
    if not isinstance(key, str) or not key:
        raise _err(source, where, "a key of the environment section (dotted into env_kwargs) is a non-empty string")
    if not isinstance(spec, Mapping) or not (set(spec) & set(KINDS)) or set(spec) - {*KINDS, "schedule"} \
            or len(set(spec) & set(KINDS)) != 1:
        raise _err(source, where, f"expected a mapping with one of {list(KINDS)} (and optionally schedule), "
                                  f"got {spec!r}")
    kind = next(k for k in KINDS if k in spec)
    vals, schedule = spec[kind], spec.get("schedule")
    if schedule not in (None, "linear"):
        raise _err(source, f"{where}.schedule", f"expected 'linear', got {schedule!r}")
    if kind in ("grid", "choice"):
        if not isinstance(vals, list) or not vals:
            raise _err(source, f"{where}.{kind}", f"expected a non-empty list of values, got {vals!r}")
        if schedule and not all(_positive_number(v) for v in vals):
            raise _err(source, f"{where}.{kind}", f"a linear schedule needs positive numbers, got {vals!r}")
        return Dimension(key, kind, tuple(vals), schedule)
    numbers = isinstance(vals, list) and len(vals) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in vals)
    ok = numbers and vals[0] < vals[1]
    if not ok or (kind == "loguniform" and vals[0] <= 0):
        raise _err(source, f"{where}.{kind}", f"expected [lo, hi] with lo < hi{' and lo > 0' * (kind == 'loguniform')},"
                                              f" got {vals!r}")
    if schedule and vals[0] <= 0:
        raise _err(source, f"{where}.{kind}", f"a linear schedule needs lo > 0, got {vals!r}")
    return Dimension(key, kind, (float(vals[0]), float(vals[1])), schedule)


def _seeds(source: str, v: Any) -> tuple[int, ...]:
    if isinstance(v, Mapping) and set(v) == {"first", "count"} and _is_int(v["first"]) and _is_int(v["count"]) \
            and v["first"] >= 0 and v["count"] >= 1:
        return tuple(range(v["first"], v["first"] + v["count"]))
    if isinstance(v, list) and v and all(_is_int(s) and s >= 0 for s in v) and len(set(v)) == len(v):
        return tuple(v)
    raise _err(source, "seeds", f"expected a list of distinct integers >= 0 or {{first: N, count: M}}, got {v!r}")


def _int_field(source: str, sec: Mapping[str, Any], key: str, default: int | None, least: int) -> int | None:
    v = sec.get(key, default)
    if v is None:
        return None
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not _is_int(v) or v < least:
        raise _err(source, key, f"expected an integer >= {least}, got {v!r}")
    return v


def load_sweep(path: str | Path, scheduler: str | None = None) -> SweepSpec:
    """Read and validate the sweep file ``path`` (its search space; the configurations are validated by
    :func:`configurations`); ``scheduler`` overrides the file's."""
    source = str(path)
    data = load_yaml(path)
    sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    if SWEEP_SECTION not in data:
        raise ConfigError(f"{source}: no '{SWEEP_SECTION}' section: a sweep file is a training config plus a "
                          f"'{SWEEP_SECTION}' section (docs/scale.md)")
    sec = data.pop(SWEEP_SECTION)
    if not isinstance(sec, Mapping):
        raise ConfigError(f"{source}: {SWEEP_SECTION}: expected a mapping, got {sec!r}")
    unknown = [k for k in sec if k not in _SWEEP_KEYS]
    if unknown:
        raise _err(source, str(unknown[0]), f"unknown key; known keys: {list(_SWEEP_KEYS)}")
    algo = sec.get("algo")
    if algo not in ALGOS:
        raise _err(source, "algo", f"expected one of {list(ALGOS)}, got {algo!r}")
    space = sec.get("space")
    if not isinstance(space, Mapping) or not space:
        raise _err(source, "space", f"expected a non-empty mapping of keys to dimensions, got {space!r}")
    sched = scheduler if scheduler is not None else sec.get("scheduler", "none")
    if sched not in SCHEDULERS:
        raise _err(source, "scheduler", f"expected one of {list(SCHEDULERS)}, got {sched!r}")
    return SweepSpec(
        source=source, sha256=sha, algo=algo, env_id=config_env_id(data, source), base=data,
        dims=tuple(_dimension(source, k, v) for k, v in space.items()),
        seeds=_seeds(source, sec.get("seeds", [0])),
        num_samples=_int_field(source, sec, "num_samples", 1, 1),
        sample_seed=_int_field(source, sec, "sample_seed", 0, 0),
        scheduler=sched, grace_period=_int_field(source, sec, "grace_period", None, 1),
        reduction_factor=_int_field(source, sec, "reduction_factor", 3, 2),
    )


def _set(data: dict[str, Any], env_id: str, key: str, value: Any) -> None:
    """Set ``key`` (dotted: ``env_kwargs.speed_kmh``; ``aero-bench.eval_freq`` for the run section) in ``data``."""
    parts = key.split(".")
    cur = data.setdefault(RUN_SECTION, {}) if parts[0] == RUN_SECTION else data[env_id]
    parts = parts[1:] if parts[0] == RUN_SECTION else parts
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key}: {p!r} is not a mapping in the base config")
        cur = nxt
    cur[parts[-1]] = value


def configurations(spec: SweepSpec, num_samples: int | None = None,
                   n_timesteps: int | None = None) -> list[Configuration]:
    """The sweep's configurations, each validated: grid points x ``num_samples`` draws (default the file's).

    ``n_timesteps`` overrides the training length (``--timesteps``), written into every configuration.
    """
    import numpy as np

    n = spec.num_samples if num_samples is None else num_samples
    if n < 1:
        raise ConfigError(f"--num-samples must be >= 1, got {n}")
    grid = [d for d in spec.dims if not d.random]
    rand = [d for d in spec.dims if d.random]
    rng = np.random.default_rng(spec.sample_seed)
    out = []
    for _ in range(n):
        for point in itertools.product(*(d.values for d in grid)):
            values = dict(zip((d.key for d in grid), point, strict=True))
            values.update({d.key: d.draw(rng) for d in rand})
            values = {d.key: d.written(values[d.key]) for d in spec.dims}  # as written, in the file's order
            data = copy.deepcopy(spec.base)
            for d in spec.dims:
                _set(data, spec.env_id, d.key, values[d.key])
            if n_timesteps is not None:
                data[spec.env_id]["n_timesteps"] = n_timesteps
            index = len(out)
            cfg = config_from_dict(data, spec.algo, spec.env_id, source=f"{spec.source} (configuration c{index:03d}: "
                                   f"{', '.join(f'{k}={v!r}' for k, v in values.items())})")
            out.append(Configuration(index, values, data, cfg))
    return out


def trials(configs: list[Configuration], seeds: tuple[int, ...]) -> list[Trial]:
    """Every (configuration, seed), configuration-major (the order trials start in)."""
    return [Trial(c, s) for c in configs for s in seeds]
