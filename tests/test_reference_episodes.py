"""Bit-identity with the stored reference episodes (re-recorded on 2026-12-24, see tests/reference_episodes.py).

On a machine whose BLAS kernels are the recording's: the numba kernel (the default backend) and the damper
env reproduce the recorded episodes bit for bit.  The numpy backend now evaluates the same documented
functions as the kernel
(``airfoil.lift_residual_force_of`` multiplies by 1 / (3 a_s^2) where the old numpy copy
divided by 3 a_s^2), so its rewards moved by round-off: they are held to 1e-12 relative, its
observations still bit for bit.  The damper variant now runs on the one batch core: its initial
state is the core's stationary draw (the airfoil chain exactly at rest, where the old damper
core's factor product left ~1e-17 rad), its normalisers the core's, so it is held to the
round-off of those (1e-9 relative, 1e-12 absolute; the metrics, percentages near zero among
them, 1e-7).  The ``power_rms_w`` column was re-recorded when the power RMS moved to the
physics rate (a named change, ``reference_episodes.record_power``).  The numpy backend's products
are fixed-order sparse products since the full car (a car's bits independent of the batch size): its metrics get an
absolute bound of 1e-12 besides the relative one (100 (1 - J) is near zero).  The Welch estimate moved from
``scipy.signal.welch`` to one numpy FFT of every segment (the full car's episode end, 13 -> 1.5 ms): the
spectra agree to round-off, so every case's metrics are held to 1e-12 relative and absolute; observations and
rewards stay bit for bit.  On other kernels (another CPU): round-off bounds, :data:`OTHER_KERNELS`.
"""

import numpy as np
import pytest

from reference_episodes import CASES, DATA, blas_architecture, run_case


#: Bounds when this machine's BLAS kernels are not the recording's (``blas_architecture``): the models agree to
#: ~1e-10 (balanced Lyapunov solves, canonical factors), the float32 observations and rewards to an ulp on the
#: quarter car; the full car's rear corners start from a delay-line state that agrees to ~1e-5 relative (seen:
#: Haswell against SkylakeX kernels, obs 9e-5, rewards 9e-5, metrics 1e-6 relative).  (absolute, relative)
OTHER_KERNELS = {"quarter": {"obs": (1e-5, 1e-5), "reward": (1e-6, 1e-5), "metrics": (1e-8, 1e-7)},
                 "full": {"obs": (1e-3, 1e-3), "reward": (1e-3, 1e-3), "metrics": (1e-6, 1e-5)}}


def _same_kernels(ref) -> bool:
    return str(ref["blas_architecture"]) == blas_architecture()


@pytest.mark.parametrize("name", sorted(CASES))
def test_reference_episode(name):
    ref = np.load(DATA)
    got = run_case(*CASES[name])
    if not _same_kernels(ref):
        bounds = OTHER_KERNELS["full" if CASES[name][0] == "AeroFullCar-v0" else "quarter"]
        for key, val in got.items():
            atol, rtol = bounds[key]
            np.testing.assert_allclose(val, ref[f"{name}/{key}"], rtol=rtol, atol=atol, err_msg=f"{name}/{key}")
        return
    numpy_backend = CASES[name][1] == "numpy"
    damper = CASES[name][0] == "AeroQuarterCarDamper-v0"
    for key, val in got.items():
        want = ref[f"{name}/{key}"]
        if damper:
            np.testing.assert_allclose(val, want, rtol=1e-9 if key != "metrics" else 1e-7, atol=1e-12,
                                       err_msg=f"{name}/{key}")
        elif key == "metrics" or (numpy_backend and key != "obs"):
            # (percentages near zero, 100 (1 - J), and rewards near zero get an absolute round-off bound too)
            np.testing.assert_allclose(val, want, rtol=1e-12, atol=1e-12 if key == "metrics" else 1e-15,
                                       err_msg=f"{name}/{key}")
        else:
            np.testing.assert_array_equal(val, want, err_msg=f"{name}/{key}")
