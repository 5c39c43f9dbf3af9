import jax.numpy as jnp
import numpy as np

import rodsde as rs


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
