"""``hinf-comfort`` (issue 13): the comfort ratio T_c = H2CL / H2OL and the design's comfort bound."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import hinf

#: |T_c| may exceed 1 by this much below BOUND_STRICT_HZ (docs/baselines.md, hinf-comfort: at the
#: gamma optimum |T_c| = 1 + 9e-5 near 0.2 Hz; no slack is left there, the 1/w^2 Bode integral)
LOW_BAND_TOL = 1e-4
BOUND_STRICT_HZ = 0.7


@pytest.mark.parametrize("name", hinf.known_designs())
def test_comfort_ratio_is_eq16_over_the_open_loop(name):
    """1 - G3 R S (the wheel's total force, :func:`hinf.comfort_plant_ss`) equals eq. (16) / H2OL."""
    K = hinf.load_controller(name)
    f = np.logspace(-2, 2, 400)
    d = hinf.closed_loop_responses(K, f)
    np.testing.assert_allclose(hinf.comfort_ratio(K, f), d["H2CL"] / d["H2OL"], rtol=1e-9, atol=1e-12)
    # with no controller the closed loop is the open loop
    zero = {"A": np.zeros((1, 1)) - 1.0, "B": np.zeros((1, 1)), "C": np.zeros((1, 1)), "D": np.zeros((1, 1))}
    np.testing.assert_allclose(hinf.comfort_ratio(zero, f), 1.0, atol=1e-15)


def test_hinf_comfort_does_not_amplify_chassis_acceleration():
    """|H2CL| <= |H2OL| over 0.7-20 Hz on a fine grid (and within LOW_BAND_TOL below), by eq. (16)."""
    K = hinf.load_controller("hinf-comfort")
    f = np.linspace(1e-4, 20.0, 100001)
    d = hinf.closed_loop_responses(K, f)
    ratio = np.abs(d["H2CL"]) / np.abs(d["H2OL"])
    hi = f >= BOUND_STRICT_HZ
    assert ratio[hi].max() <= 1.0, (ratio[hi].max(), f[hi][ratio[hi].argmax()])
    assert ratio.max() <= 1.0 + LOW_BAND_TOL
    # the weighted norm is what the synthesis reports, and it is the comfort term that sets gamma
    assert K["norm_W3Tc"] == pytest.approx(hinf.weighted_norms("hinf-comfort", K)["norm_W3Tc"], rel=1e-9)
    assert K["norm_W3Tc"] == pytest.approx(K["gamma"], rel=1e-3)


def test_wheelhop_amplifies_chassis_acceleration_where_hinf_comfort_does_not():
    f = np.linspace(2.0, 6.0, 401)
    assert np.abs(hinf.comfort_ratio(hinf.load_controller("hinf-wheelhop"), f)).max() > 1.05
    assert np.abs(hinf.comfort_ratio(hinf.load_controller("hinf-comfort"), f)).max() < 1.0
