"""Convergence orders on common Brownian paths (`rodsde.convergence`)."""

import jax
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_rod


def test_log_slope_recovers_a_power_law():
    # errors = c dt^p exactly: the fitted slope is p, per row, to rounding
    dts = 2.0 ** -np.arange(5, 10)
    p = np.array([0.5, 1.0, 1.5])
    errors = np.array([3.0, 0.1, 7.0])[:, None] * dts[None, :] ** p[:, None]
    np.testing.assert_allclose(rs.log_slope(dts, errors), p, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_free_draining_rod_converges_at_order_one_on_common_paths():
    # Free draining, the noise is additive, so Euler-Maruyama's strong order is 1: halving
    # dt halves the error (measured: 2.4, 1.8 and 2.1 for the positions, twists and the
    # whole state on these 8 paths). Paths that were not common to all steps would
    # leave an error of order sqrt(t1) that does not shrink.
    kwargs = dict(bend_modulus=5.0, twist_modulus=10.0, temperature=1.0)
    rod = random_rod(2, mobility=rs.FreeDraining(), **kwargs)
    keys = jax.random.split(jax.random.PRNGKey(1), 8)
    dts = [2.0**-7, 2.0**-8]
    res = rs.convergence(
        rs.GeometricEulerMaruyama(), rod, rs.twirling_state(rod), dts, 2.0**-10, keys,
        t1=2.0**-5, n_boot=100,
    )  # fmt: skip
    for part in ("positions", "twists", "state"):
        coarse, fine = res["strong"][part]["errors"]
        assert 1.5 < coarse / fine < 2.8, (part, coarse, fine)
        assert abs(res["strong"][part]["order"]["slope"] - np.log2(coarse / fine)) < 1e-12
    assert set(res["weak"]) == set(rs.WEAK_OBSERVABLES)
    for entry in res["weak"].values():
        np.testing.assert_allclose(entry["errors"], np.abs(entry["bias"]), rtol=0, atol=0)
