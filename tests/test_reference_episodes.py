"""Bit-identity with the stored reference episodes (recorded before the one-model redesign)."""

import numpy as np
import pytest

from reference_episodes import CASES, DATA, run_case


@pytest.mark.parametrize("name", sorted(CASES))
def test_reference_episode_bit_identical(name):
    ref = np.load(DATA)
    got = run_case(*CASES[name])
    for key, val in got.items():
        np.testing.assert_array_equal(val, ref[f"{name}/{key}"], err_msg=f"{name}/{key}")
