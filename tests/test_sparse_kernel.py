"""The block-sparse numba kernel (``kernels.sparse_step``) generated from a model's sparsity.

It serves any collapsed-scheme model with C >= 1 corners: the full car (``AeroFullCar-v0``, its default
numba kernel) and, packed the same way, the quarter car (which keeps its fused kernel in the envs).
Checked: the block pattern holds exactly the model's non-zeros and refuses others; on the quarter car the
generated kernel agrees with the hand-tuned one; on the full car with the numpy backend (the kernel fuses
multiply-adds and sums each transition entry over its inputs in one pass: round-off apart, stated below).
"""

import numpy as np
import pytest

from aero_env import kernels as kn
from aero_env import stepper
from aero_env.config import make_config
from aero_env.core import QuarterCarBatch
from aero_env.kernels import sparsity

NUMBA = pytest.mark.skipif(not kn.HAVE_NUMBA, reason="numba is not installed")


def test_block_pattern_holds_exactly_the_non_zeros():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(21, 30)) * (rng.uniform(size=(21, 30)) < 0.3)
    p = sparsity.block_pattern(a != 0)
    assert p.rows.size % sparsity.BLOCK == 0 and sorted(p.rows[p.rows >= 0]) == list(range(21))
    v = p.values(a).reshape(-1, sparsity.BLOCK)
    assert np.count_nonzero(v) == np.count_nonzero(a)  # every non-zero once, padding zeros only
    for b in range(p.n_blocks):  # each block's columns ascending: the summation order
        assert np.all(np.diff(p.cols[p.ptr[b]:p.ptr[b + 1]]) > 0)
    b = a.copy()
    b[a == 0] = 1.0
    with pytest.raises(ValueError, match="outside the batch's block pattern"):
        p.values(b)


def _run(core, steps, seed=4):
    n = core.n
    core.reset_cars(np.arange(n), [np.random.default_rng(seed + i) for i in range(n)])
    rng = np.random.default_rng(1)
    obs, rew = [], []
    for _ in range(steps):
        r = core.step(rng.uniform(-1.5, 1.5, (n, core.C)) if core.C > 1 else rng.uniform(-1.5, 1.5, n))
        obs.append(r["obs"])
        rew.append(r["reward"])
    m = core.episode_metric_arrays(np.arange(n), steps)
    return np.array(obs), np.array(rew), core.x.copy(), m


@NUMBA
@pytest.mark.parametrize("metrics", ["welch", "streaming"])
def test_generated_kernel_on_the_quarter_car_agrees_with_the_hand_tuned_one(metrics, monkeypatch):
    cfg = make_config(duration_s=0.5, comfort_weight=0.3, effort_weight=0.1, sensor_noise=0.02)
    ref = QuarterCarBatch(cfg, 21, backend="numba", threads=1, metrics=metrics)
    assert ref.table.kernel == "fixed"
    monkeypatch.setattr(stepper, "_fits", lambda models: False)
    gen = QuarterCarBatch(cfg, 21, backend="numba", threads=1, metrics=metrics)
    assert gen.table.kernel == "sparse"
    (o1, r1, x1, m1), (o2, r2, x2, m2) = _run(ref, 100), _run(gen, 100)
    # measured: states 1e-14 relative (the same fused sums, grouped differently), observations to a
    # float32 ulp, metrics 1e-13
    np.testing.assert_allclose(o2, o1, rtol=2.0**-21, atol=1e-6)
    assert np.abs(r2 - r1).max() <= 1e-11 * np.abs(r1).max()
    assert (np.abs(x2 - x1).max(axis=0) <= 1e-10 * np.abs(x1).max(axis=0) + 1e-300).all()
    for k in ("J_RH", "J_C", "power_rms_w", "alpha_saturation_fraction"):
        np.testing.assert_allclose(m2[k], m1[k], rtol=1e-10)


@NUMBA
@pytest.mark.parametrize("metrics", ["welch", "streaming"])
def test_full_car_kernel_agrees_with_numpy(metrics):
    cfg = make_config(vehicle="full_car", duration_s=0.5, reward="variance", comfort_weight=0.2)
    fast = QuarterCarBatch(cfg, 5, backend="numba", metrics=metrics)
    slow = QuarterCarBatch(cfg, 5, backend="numpy", metrics=metrics)
    assert fast.table.kernel == "sparse"
    (o1, r1, x1, m1), (o2, r2, x2, m2) = _run(slow, 100), _run(fast, 100)
    # not bit for bit (fused multiply-adds, one pass over each entry's inputs against numpy's sparse
    # products block by block): measured states 3e-13 relative, observations bit for bit in float32
    np.testing.assert_allclose(o2, o1, rtol=2.0**-22, atol=1e-12)
    assert np.abs(r2 - r1).max() <= 1e-12 * np.abs(r1).max()
    assert (np.abs(x2 - x1).max(axis=0) <= 1e-10 * np.abs(x1).max(axis=0) + 1e-300).all()
    for k, v in m1.items():
        np.testing.assert_allclose(m2[k], v, rtol=1e-10, atol=1e-14, err_msg=k)
    assert np.all(m1["fl_power_rms_w"] > 0)


@NUMBA
def test_full_car_serial_and_parallel_kernels_agree_bit_for_bit():
    cfg = make_config(vehicle="full_car", duration_s=0.5)
    a = QuarterCarBatch(cfg, 300, backend="numba", threads=1, metrics="streaming", store_outputs=False)
    b = QuarterCarBatch(cfg, 300, backend="numba", threads=2, metrics="streaming", store_outputs=False)
    (o1, r1, x1, _), (o2, r2, x2, _) = _run(a, 30), _run(b, 30)
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes() and x1.tobytes() == x2.tobytes()
