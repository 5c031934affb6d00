"""Learned agents as policies: shipped ones by name (``ppo``, ``sac``, ``td3``, ``ppo-generalist``) or a path.

``load_agent(ref, trust_pickle=True)`` returns a :class:`LearnedAgent`, an object with stable-baselines3's
``predict(observation, state, episode_start, deterministic)`` that applies the saved
observation normalisation (``VecNormalize`` statistics) *inside* ``predict``, so
:func:`aero_env.evaluation.evaluate_policy` and ``aero-bench evaluate --policy REF`` use it as
they use any baseline.  It unpickles the SB3 files, so it refuses without ``trust_pickle``;
the commands (``aero-bench evaluate``, ``leaderboard``) load agents with
:func:`agents.weights_only.load_agent` instead: weights-only by default.

``ref`` may be

* ``ppo`` / ``sac`` / ``td3``: the shipped agent in ``agents/zoo/<algo>/`` (package data, found
  with :mod:`importlib.resources`, so it works from an installed wheel);
* a run directory of ``aero-bench train`` (its best model, else its latest checkpoint);
* a model directory (``model.zip`` [+ ``vecnormalize.pkl``] [+ ``meta.json``]), e.g. a
  checkpoint or an exported agent;
* a ``.zip`` file (``vecnormalize.pkl`` beside it is used if present);
* an rl_zoo3 log directory (``best_model.zip`` or ``AeroQuarterCar-v0.zip`` with
  ``AeroQuarterCar-v0/vecnormalize.pkl``).

Layout of a model directory (written atomically by the trainer): ``model.zip`` (SB3),
``vecnormalize.pkl`` (normalisation statistics, if the config normalises), ``meta.json``
(algo, steps, env_kwargs), and for checkpoints ``replay_buffer.pkl`` / ``env_rng.json``.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from aero_env.provenance import dumps_strict
from aero_env import ENV_ID
from aero_env.policy import Policy

#: The shipped agents' directories (this package's data: ``agents/zoo/<name>/``).
ZOO_DIR = Path(str(resources.files(__name__)))
#: The shipped quarter-car agents (``AeroQuarterCar-v0``; the leaderboard's).  ``ppo-generalist``: PPO trained
#: over the paper's grid (``configs/ppo_generalist.yml``; directory ``ppo_generalist``).  ``ppo-residual``: PPO's
#: residual on ``lqg`` (``configs/ppo_residual.yml``, :mod:`agents.residual`; directory ``ppo_residual``).
SHIPPED = ("ppo", "sac", "td3", "ppo-generalist", "ppo-residual")
#: Shipped agents of other environments: name -> directory (``ppo-fullcar``: ``AeroFullCar-v0``, 4 actions).
SHIPPED_OTHER = {"ppo-fullcar": "ppo_fullcar"}
#: Every name that refers to a shipped agent (a name whose directory is absent is "not shipped yet").
SHIPPED_NAMES = SHIPPED + tuple(SHIPPED_OTHER)
#: Directories that are not the name itself (hyphens are not package-data directory names).
_DIRECTORIES = {"ppo-generalist": "ppo_generalist", "ppo-residual": "ppo_residual", **SHIPPED_OTHER}
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
META_FILE = "meta.json"
WEIGHTS_ONLY_FILE = "policy.json"


def shipped_dir(name: str) -> Path:
    """The directory of shipped agent ``name`` (it may not exist: see :func:`shipped_agents`)."""
    if name not in SHIPPED_NAMES:
        raise ValueError(f"unknown shipped agent {name!r}; shipped names: {', '.join(SHIPPED_NAMES)}")
    return ZOO_DIR / _DIRECTORIES.get(name, name)


def shipped_agents() -> list[str]:
    """The names of :data:`SHIPPED` whose directory is present."""
    return [n for n in SHIPPED if shipped_dir(n).is_dir()]


def weights_only_file(name: str) -> Path | None:
    """The weights-only manifest (``policy.json``) of shipped agent ``name``, or None."""
    p = shipped_dir(name) / WEIGHTS_ONLY_FILE
    return p if p.is_file() else None


def pickle_file(name: str) -> Path | None:
    """The SB3 zip (a pickle) of shipped agent ``name``, or None."""
    p = shipped_dir(name) / MODEL_FILE
    return p if p.is_file() else None


class ObsNormalizer:
    """``VecNormalize``'s observation transform, frozen (no statistics updates)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip_obs: float, epsilon: float) -> None:
        self.mean = np.asarray(mean, dtype=np.float64).copy()
        self.var = np.asarray(var, dtype=np.float64).copy()
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)

    @classmethod
    def from_vecnormalize(cls, vn) -> ObsNormalizer | None:
        if not getattr(vn, "norm_obs", False):
            return None
        return cls(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon)

    @classmethod
    def load(cls, path: str | Path) -> ObsNormalizer | None:
        with open(path, "rb") as f:
            vn = pickle.load(f)
        return cls.from_vecnormalize(vn)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs)
        return out.astype(np.float32)


class LearnedAgent(Policy):
    """A trained SB3 model behind the controller interface :class:`aero_env.policy.Policy`.

    The adapter from a raw ``BaseAlgorithm`` to the interface: the saved observation
    normalisation is applied inside :meth:`predict`; the agent reads ``sensors`` at any rate.

    Attributes
    ----------
    name : str
    algo : str
    model : stable_baselines3 BaseAlgorithm
    normalizer : ObsNormalizer or None
    meta : dict
        ``meta.json`` of the model (algo, num_timesteps, env_kwargs of training ...).
    path : str
    """

    observation_set = "sensors"

    def __init__(self, model, normalizer: ObsNormalizer | None, name: str, algo: str,
                 meta: dict[str, Any] | None = None, path: str | None = None, env_id: str | None = None) -> None:
        self.env_id = env_id or (meta or {}).get("env_id") or ENV_ID
        self.model = model
        self.normalizer = normalizer
        self.name = name
        self.algo = algo
        self.meta = dict(meta or {})
        self.path = path

    @property
    def training_env_kwargs(self) -> dict[str, Any]:
        """The environment keyword arguments the agent was trained with (if recorded)."""
        return dict(self.meta.get("env_kwargs") or {})

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict`` on the normalised observation (see :meth:`aero_env.policy.Policy.predict`)."""
        from agents.policies import with_critic_entries

        obs = with_critic_entries(np.asarray(observation, dtype=np.float32), self.model)  # (a privileged critic's)
        if self.normalizer is not None:
            obs = self.normalizer(obs)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def is_agent_reference(name: str) -> bool:
    """True if ``name`` designates a learned agent (a shipped name or an existing path)."""
    if name in SHIPPED_NAMES:
        return True
    return ("/" in name or name.endswith((".zip", ".json", ".safetensors")) or os.path.lexists(name))


def resolve_model(ref: str | Path) -> tuple[Path, Path | None, dict[str, Any]]:
    """(model.zip, vecnormalize.pkl or None, meta) of a reference; ValueError if there is none."""
    if isinstance(ref, str) and ref in SHIPPED_NAMES:
        d = shipped_dir(ref)
        if not d.exists():
            raise ValueError(
                f"the {ref!r} agent is not shipped yet ({d} does not exist): train one with "
                f"`aero-bench train --algo {ref} --config configs/{ref}.yml` and pass its run directory "
                f"as --policy PATH")
        return resolve_model(d)
    p = Path(ref)
    if not p.exists():
        raise ValueError(f"no agent at {str(ref)!r}: not a shipped name ({', '.join(SHIPPED_NAMES)}) "
                         f"nor an existing path")
    if p.is_file():
        if p.suffix != ".zip":
            raise ValueError(f"{p}: expected a model .zip file or a directory")
        vn = p.parent / VECNORM_FILE
        if not vn.exists():
            vn = p.parent / ENV_ID / VECNORM_FILE  # rl_zoo3's layout
        return p, (vn if vn.exists() else None), _read_meta(p.parent)
    for pointer in ("best.json", "latest.json"):  # a run directory of aero-bench train
        if (p / pointer).exists():
            target = p / _read_json(p / pointer, p).get("path", "")
            if (target / MODEL_FILE).exists():
                _inside(target, p, pointer)
                return resolve_model(target)
    if (p / MODEL_FILE).exists():
        vn = p / VECNORM_FILE
        return p / MODEL_FILE, (vn if vn.exists() else None), _read_meta(p)
    for name in ("best_model.zip", f"{ENV_ID}.zip"):  # an rl_zoo3 log directory
        if (p / name).exists():
            return resolve_model(p / name)
    if (p / "run.json").exists():
        raise ValueError(f"{p}: the run has no checkpoint or best model yet")
    raise ValueError(f"{p}: no model found (expected {MODEL_FILE}, best.json/latest.json of a run, "
                     f"or an rl_zoo3 log directory)")


def _read_json(f: Path, agent_dir: Path) -> dict[str, Any]:
    """A JSON object of an agent's directory, read as data (a bounded regular file inside ``agent_dir``)."""
    from agents.weights_only import MAX_MANIFEST_BYTES, read_agent_file

    raw = read_agent_file(f, agent_dir, MAX_MANIFEST_BYTES, f.name)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{f}: not a valid UTF-8 JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{f}: expected a JSON object")
    return data


def _inside(target: Path, run_dir: Path, pointer: str) -> None:
    """ValueError unless ``target`` (named by ``run_dir/pointer``) is inside ``run_dir`` once links are resolved."""
    if not target.resolve().is_relative_to(run_dir.resolve()):
        raise ValueError(f"{run_dir / pointer}: points to {str(target)!r}, outside the run directory")


def _read_meta(d: Path) -> dict[str, Any]:
    f = d / META_FILE
    return _read_json(f, d) if f.exists() else {}


def detect_algo(model_zip: Path) -> str:
    """The algorithm of an SB3 zip, from its policy class's module."""
    with zipfile.ZipFile(model_zip) as z:
        data = json.loads(z.read("data").decode())
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in SHIPPED:
        if f".{algo}." in module:
            return algo
    if module in ("stable_baselines3.common.policies", "agents.policies"):
        return "ppo"  # ActorCriticPolicy and its subclasses (agents/policies.py): PPO (A2C is not supported)
    raise ValueError(f"{model_zip}: cannot tell the algorithm (policy module {module!r})")


def _zero_schedule(_progress: float) -> float:
    return 0.0


def load_agent(ref: str | Path, device: str = "cpu", name: str | None = None, *,
               trust_pickle: bool = False):
    """UNPICKLES: a :class:`LearnedAgent` (the SB3 model itself) from a shipped name or a path; with a front end in
    its ``meta.json`` (``residual``, ``observer``), the :class:`agents.residual.FrontEndAgent` around it.

    Only with ``trust_pickle=True`` (else :class:`agents.weights_only.UnsafeAgentFile` naming the
    files, none opened).  The commands load agents with :func:`agents.weights_only.load_agent`
    (weights-only by default); this is for Python code that needs the SB3 model of files it trusts.
    """
    from agents.algos import algo_class

    if not trust_pickle:
        from agents.weights_only import pickle_refusal

        raise pickle_refusal(ref)
    model_zip, vecnorm, meta = resolve_model(ref)
    algo = meta.get("algo") or detect_algo(model_zip)
    # inference only: the training schedules are not needed, and rl_zoo3's schedule objects would
    # need rl_zoo3 to unpickle
    custom = {"learning_rate": 0.0, "lr_schedule": _zero_schedule, "clip_range": _zero_schedule,
              "clip_range_vf": None}
    try:
        model = algo_class(algo).load(model_zip, device=device, custom_objects=custom)
    except Exception as e:  # noqa: BLE001 - name the file whatever went wrong
        raise ValueError(f"{model_zip}: cannot load the {algo} model ({type(e).__name__}: {e})") from e
    normalizer = ObsNormalizer.load(vecnorm) if vecnorm is not None else None
    agent = LearnedAgent(model, normalizer, name=name or str(ref), algo=algo, meta=meta, path=str(model_zip.parent))
    from agents.residual import FrontEndAgent, front_entries, front_of

    # a residual's or an observer's actor reads its front end's features, not the sensors
    return FrontEndAgent(agent, front_of(meta)) if front_entries(meta) else agent


def export_agent(run_or_model: str | Path, dest: str | Path) -> Path:
    """Copy a run's best model (with its normalisation, meta and the run's records) to ``dest``.

    ``dest`` (e.g. ``agents/zoo/ppo``) then loads with :func:`load_agent`; it holds ``model.zip``,
    ``vecnormalize.pkl``, ``meta.json`` and, from the run directory, ``run.json``, ``config.yml``
    and ``eval.csv``.  Written into a temporary directory, then renamed.
    """
    src = Path(run_or_model)
    model_zip, vecnorm, meta = resolve_model(src)
    dest = Path(dest)
    if dest.exists():
        raise ValueError(f"{dest} exists; remove it first")
    tmp = dest.parent / f".{dest.name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    shutil.copy2(model_zip, tmp / MODEL_FILE)
    if vecnorm is not None:
        shutil.copy2(vecnorm, tmp / VECNORM_FILE)
    meta = dict(meta)
    if "algo" not in meta:
        meta["algo"] = detect_algo(model_zip)
    meta["exported_from"] = str(model_zip.parent)
    (tmp / META_FILE).write_text(dumps_strict(meta, indent=2) + "\n")
    if src.is_dir():
        for f in ("run.json", "config.yml", "eval.csv"):
            if (src / f).exists():
                shutil.copy2(src / f, tmp / f)
    tmp.rename(dest)
    return dest


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.zoo export RUN_DIR DEST``."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m agents.zoo")
    sub = ap.add_subparsers(dest="cmd", required=True)
    ex = sub.add_parser("export", help="copy a run's best model to a shippable directory (e.g. agents/zoo/ppo)")
    ex.add_argument("run")
    ex.add_argument("dest")
    args = ap.parse_args(argv)
    print(export_agent(args.run, args.dest))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
