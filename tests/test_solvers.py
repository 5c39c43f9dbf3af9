import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod, thermal_steps


def test_linearly_implicit_scheme_is_stable_far_beyond_the_explicit_limit(getkey):
    # N = 30, L_p/L = 1e3: Euler-Maruyama is unstable above ~2.8e-6 tau0 (the twist
    # mode); the linearly implicit scheme runs at 1000x that, with the bonds held at
    # their thermal length and the rod near the twirling state below omega_c.
    params = rs.ReducedParameters.from_omega_ratio(30, 1e3, 0.9)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y0 = rs.twirling_state(rod)
    limit = rs.max_stable_step(rod, y0)
    dt = 1000 * limit
    sol = rs.solve_thermal(
        rod,
        y0,
        jnp.asarray(0.0),
        400,
        jnp.asarray(dt),
        getkey(),
        save_every=40,
        solver=rs.LinearlyImplicitEulerMaruyama(),
    )
    ys = np.asarray(sol.ys)
    assert np.all(np.isfinite(ys))
    r = ys[:, : 3 * rod.n_beads].reshape(len(ys), rod.n_beads, 3)
    bonds = np.linalg.norm(np.diff(r, axis=1), axis=-1)
    # Thermal bond-length fluctuations are sqrt(k_BT / K) ~ 2e-3 a.
    assert np.max(np.abs(bonds - 1.0)) < 0.02
    assert np.max(np.hypot(r[:, -1, 1], r[:, -1, 2])) < 0.1 * rod.n_bonds


@pytest.mark.parametrize(
    "solver", [rs.GeometricEulerMaruyama(), rs.LinearlyImplicitEulerMaruyama()]
)
def test_noiseless_step_follows_the_drift(getkey, solver):
    # At zero temperature one step of either scheme is y0 + dt rod.drift + O(dt^2): the
    # twist angles move by the spin rates mu_r m plus the geometric rates -b . n' (the
    # scheme's kinematic twist update), the positions by mu_eff F. From a generic bent,
    # stretched, twisted and hence moving configuration, (y1 - y0) / dt - drift must
    # vanish linearly in dt. A soft twist (C = 5) keeps the torque-driven spin
    # comparable to the geometric rates, so that dropping the latter shows.
    rod = random_rod(8, twist_modulus=5.0, temperature=0.0)
    r, theta = random_configuration(rod, getkey())
    y0 = rod.pack(r, theta)
    rate = np.asarray(rod.drift(0.0, y0))
    n3 = 3 * rod.n_beads
    geometric = np.asarray(rod.twist_rates(r, rod.unpack(jnp.asarray(rate))[0]))
    assert np.max(np.abs(geometric)) > 0.1 * np.max(np.abs(rate[n3:]))
    # dt well inside the explicit stability limit, so the stiffest mode's lambda dt is
    # small and the O(dt^2) remainder is dominated by its leading term
    limit = rs.max_stable_step(rod, y0)
    errors = []
    for dt in (0.02 * limit, 0.005 * limit):
        y1 = np.asarray(thermal_steps(rod, y0, dt, getkey()[None], solver)[0])
        excess = (y1 - y0) / dt - rate
        errors.append((np.max(np.abs(excess[:n3])), np.max(np.abs(excess[n3:]))))
    (pos0, psi0), (pos1, psi1) = errors
    # First order: a 4x smaller step gives a 4x smaller error per unit time, up to the
    # next order's share, O(lambda dt) = O(0.02 * 2) relative. Dropping the twist update
    # leaves an error of the size of the geometric rates that does not shrink (ratio 1).
    assert 3.5 < psi0 / psi1 < 4.5, errors
    # a broken update errs by ~100 % of the geometric rates; intact, below 1 %
    assert psi1 < 0.05 * np.max(np.abs(geometric)), errors
    # The explicit position update is exactly r0 + mu_eff F dt (error at round-off,
    # 1e-16 |r| / dt); the implicit one adds dt^2 J mu_eff F, first order as above.
    speed = np.max(np.abs(rate[:n3]))
    if pos0 > 1e-8 * speed:
        assert 3.5 < pos0 / pos1 < 4.5, errors
    assert pos1 < 0.05 * speed, errors
