"""Record (``python tests/reference_episodes.py``) or replay the stored reference episodes.

The file ``tests/data/reference_episodes.npz`` was written by this script on the commit
before the one-model redesign (issue 10); ``tests/test_reference_episodes.py`` replays every
case and asks for the same observations, rewards and end-of-episode metrics bit for bit.
Each case is (env id, backend, vector or single, keywords); actions are a fixed
pseudo-random sequence (seeded numpy ``Generator``) so that the stall, the servo and the
saturation all take part.

Every case was re-recorded on 2026-12-24 (``python tests/reference_episodes.py``, OpenBLAS's ``Haswell``
kernels, an AMD Zen 5), when the quarter car's passive normalisers and observation scales moved to the
balanced Lyapunov solve and its noise factors to canonical signs (CHANGELOG): on a CPU whose OpenBLAS kernels
differ from the recording's (``blas_architecture`` in the file) the episodes agree to round-off, not bit for
bit (``tests/test_reference_episodes.py``).

Before that, one column was re-recorded by a named change: ``power_rms_w`` moved from the control
instants to every physics sample (issue 11, by a ``--power`` option since removed).

The ``fullcar_*`` cases (``AeroFullCar-v0``, four actions per step) were added when the full car got
its numba kernel (issue 12, ``kernels.sparse_step``): recorded on that commit by
``python tests/reference_episodes.py --missing`` (which records the cases the file lacks and leaves
every stored number as it is), they pin the kernel's bits for later refactors.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import aero_env  # noqa: F401  (registers the envs)

DATA = Path(__file__).with_name("data") / "reference_episodes.npz"
STEPS = 400
METRIC_KEYS = ("J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
               "tire_deflection_rms_m", "alpha_saturation_fraction")

CASES = {
    "single_default_numba": ("AeroQuarterCar-v0", "numba", 0, dict(duration_s=2.0)),
    "single_default_numpy": ("AeroQuarterCar-v0", "numpy", 0, dict(duration_s=2.0)),
    "single_options_numba": ("AeroQuarterCar-v0", "numba", 0, dict(
        duration_s=2.0, speed_kmh=160, iri=5.0, airfoil_area=0.2, control_hz=100, sensor_noise=0.01,
        comfort_weight=0.5, effort_weight=0.1, observation="full_state")),
    "single_options_numpy": ("AeroQuarterCar-v0", "numpy", 0, dict(
        duration_s=2.0, speed_kmh=160, iri=5.0, airfoil_area=0.2, control_hz=100, sensor_noise=0.01,
        comfort_weight=0.5, effort_weight=0.1, observation="full_state")),
    "vector_stream_numba": ("AeroQuarterCar-v0", "numba", 8, dict(duration_s=2.0)),
    "vector_random_numba": ("AeroQuarterCar-v0", "numba", 8, dict(
        duration_s=2.0, randomize={"speed_kmh": (150, 250), "iri": (2, 6), "airfoil_area": (0.05, 0.2)})),
    "vector_random_numpy": ("AeroQuarterCar-v0", "numpy", 8, dict(
        duration_s=2.0, randomize={"speed_kmh": (150, 250), "iri": (2, 6), "airfoil_area": (0.05, 0.2)})),
    "damper_single": ("AeroQuarterCarDamper-v0", None, 0, dict(duration_s=2.0)),
    # (the old damper vector env always recorded Welch metrics; the one vector env defaults to streaming)
    "damper_vector": ("AeroQuarterCarDamper-v0", None, 4, dict(duration_s=2.0, sensor_noise=0.01, metrics="welch")),
    "fullcar_single_numba": ("AeroFullCar-v0", "numba", 0, dict(duration_s=1.0)),
    "fullcar_single_numpy": ("AeroFullCar-v0", "numpy", 0, dict(duration_s=1.0)),
    "fullcar_options_numba": ("AeroFullCar-v0", "numba", 0, dict(
        duration_s=1.0, speed_kmh=160, iri=5.0, airfoil_area=0.2, sensor_noise=0.01, comfort_weight=0.5,
        effort_weight=0.1, reward="variance")),
    "fullcar_vector_numba": ("AeroFullCar-v0", "numba", 20, dict(duration_s=1.0)),
    "fullcar_vector_random_numba": ("AeroFullCar-v0", "numba", 6, dict(
        duration_s=1.0, randomize={"speed_kmh": (150, 250), "iri": (2, 6), "airfoil_area": (0.05, 0.2)})),
}


def _actions(n: int, shape: tuple[int, ...]) -> np.ndarray:
    rng = np.random.default_rng(1234)
    return (1.6 * rng.standard_normal((n, *shape))).clip(-2, 2).astype(np.float32)


def _metrics(info: dict) -> np.ndarray:
    m = info.get("metrics")
    if m is None:
        return np.full(len(METRIC_KEYS), np.nan)
    return np.stack([np.asarray(m.get(k, np.nan), dtype=float) for k in METRIC_KEYS], axis=-1)


def run_case(env_id: str, backend: str | None, n: int, kwargs: dict) -> dict[str, np.ndarray]:
    """Observations, rewards and final metrics of one reference case."""
    kw = dict(kwargs)
    if backend is not None:
        kw["backend"] = backend
    steps = int(round(kw["duration_s"] * kw.get("control_hz", 200)))
    if n:
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        acts = _actions(steps, (n, env.single_action_space.shape[0]))
    else:
        env = gym.make(env_id, max_episode_steps=steps, **kw)
        acts = _actions(steps, env.action_space.shape)
    obs, _ = env.reset(seed=7)
    o, r = [obs], []
    info = {}
    for t in range(steps):
        obs, rew, _, _, info = env.step(acts[t])
        o.append(obs)
        r.append(rew)
    env.close()
    return {"obs": np.asarray(o), "reward": np.asarray(r, dtype=float), "metrics": _metrics(info)}


def blas_architecture() -> str:
    """The BLAS kernels numpy runs (OpenBLAS picks them by CPU: ``Haswell``, ``SkylakeX`` ...), or ``unknown``."""
    from threadpoolctl import threadpool_info

    archs = sorted({str(i.get("architecture")) for i in threadpool_info() if i.get("user_api") == "blas"})
    return ",".join(archs) or "unknown"


def record() -> None:
    out = {"blas_architecture": np.array(blas_architecture())}
    for name, case in CASES.items():
        for key, val in run_case(*case).items():
            out[f"{name}/{key}"] = val
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **out)
    print(f"wrote {DATA} ({len(CASES)} cases)")


def record_missing() -> None:
    """Record the cases the file does not hold yet; every stored number stays as it is."""
    ref = dict(np.load(DATA))
    if str(ref.get("blas_architecture")) != blas_architecture():
        raise SystemExit(f"{DATA} was recorded on the {ref.get('blas_architecture')} BLAS kernels, this machine runs "
                         f"{blas_architecture()}: record every case (no argument) instead")
    added = [name for name in CASES if f"{name}/obs" not in ref]
    for name in added:
        for key, val in run_case(*CASES[name]).items():
            ref[f"{name}/{key}"] = val
    np.savez_compressed(DATA, **ref)
    print(f"added {added} to {DATA}")


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(record_missing() if args == ["--missing"] else record())
