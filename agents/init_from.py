"""``aero-bench train --init-from MODEL --trust-pickle``: a new run that starts from a trained model's weights.

Fine-tuning (``ppo-generalist`` is the nominal ``ppo`` trained on over the paper's grid: agents/README.md, "PPO
with a Kalman filter's memory").  The run is the config's own in every other respect: its hyperparameters, seed,
training roads, evaluations and learning-rate schedule from step 0, and a fresh optimiser (Adam's moments start
at zero).  What the source gives is the policy's weights (actor and critic) and the observation normalisation's
running statistics, so the run's step-0 evaluation is the source's policy on the run's own evaluation roads.

The source is a model directory, a training run or a zip that :func:`agents.weights_only.resolve_sb3_files`
resolves.  It is a pickle (SB3's zip, VecNormalize's pkl), so it is opened only with ``--trust-pickle``; before
that, at planning time, its ``meta.json`` is read as data and must agree with the config: the algorithm, the
environment and the front end (:mod:`agents.residual`).  The networks must have the same shapes; a mismatch is
a :class:`agents.config.ConfigError` naming ``--init-from`` before the first training step.  ``run.json`` records
the source's path and sha256s (``init_from``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import ConfigError, TrainConfig
from agents.residual import front_entries


@dataclass(frozen=True)
class InitSource:
    """A validated ``--init-from`` source (no pickle opened yet)."""

    path: Path
    model_zip: Path
    vecnormalize: Path | None

    def record(self) -> dict[str, Any]:
        """``run.json``'s ``init_from``: the path as given and the sha256 of each file."""
        from agents.weights_only import sha256_file

        return {"path": str(self.path), "model_sha256": sha256_file(self.model_zip),
                "vecnormalize_sha256": None if self.vecnormalize is None else sha256_file(self.vecnormalize)}


def check_init_from(path: str | Path, trust_pickle: bool, algo: str, cfg: TrainConfig) -> InitSource:
    """The source of ``--init-from path`` for a new ``algo`` run of ``cfg``; :class:`ConfigError` naming
    ``--init-from`` if it is not one (opens no pickle)."""
    from agents.weights_only import resolve_sb3_files

    if not trust_pickle:
        raise ConfigError(f"--init-from {str(path)!r}: the model is a pickle (SB3's zip, VecNormalize's pkl), which "
                          f"can run code when opened; pass --trust-pickle if you trust it")
    try:
        zp, vn, meta = resolve_sb3_files(path)
    except (OSError, ValueError) as e:
        raise ConfigError(f"--init-from {str(path)!r}: {e}") from None
    want = {"algo": algo, "env_id": cfg.env_id, "front end": cfg.run.front}
    got = {"algo": meta.get("algo", algo), "env_id": meta.get("env_id", cfg.env_id), "front end": front_entries(meta)}
    for key in want:
        if got[key] != want[key]:
            raise ConfigError(f"--init-from {str(path)!r}: its {key} is {got[key]!r}, the config's {want[key]!r}")
    if cfg.normalize is not None and cfg.normalize.norm_obs and vn is None:
        raise ConfigError(f"--init-from {str(path)!r}: the config normalises the observations and the model has no "
                          f"VecNormalize statistics beside it")
    return InitSource(Path(path), Path(zp), None if vn is None else Path(vn))


def apply_init_from(src: InitSource, algo: str, model, venv) -> None:
    """UNPICKLES ``src`` (trusted by ``--trust-pickle``): its policy's weights into ``model``, its observation
    statistics into ``venv`` (the run's VecNormalize, if it normalises).  The global torch generator is forked,
    so the run's own draws (its action noise) are those of a run without ``--init-from``."""
    import torch

    from agents.weights_only import load_sb3_trusted

    with torch.random.fork_rng(devices=[]):
        source, vn, _ = load_sb3_trusted(src.model_zip, src.vecnormalize, algo)
    try:
        model.policy.load_state_dict(source.policy.state_dict())
    except RuntimeError as e:
        raise ConfigError(f"--init-from {str(src.path)!r}: its networks do not fit this config's: {e}") from None
    if vn is not None and hasattr(venv, "obs_rms"):
        if vn.obs_rms.mean.shape != venv.obs_rms.mean.shape:
            raise ConfigError(f"--init-from {str(src.path)!r}: its observation statistics have shape "
                              f"{vn.obs_rms.mean.shape}, this run's observations {venv.obs_rms.mean.shape}")
        venv.obs_rms, venv.ret_rms = copy.deepcopy(vn.obs_rms), copy.deepcopy(vn.ret_rms)
