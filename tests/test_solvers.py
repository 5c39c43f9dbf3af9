import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import pytest

import rodsde as rs
from rodsde._solve import MAX_KEPT_JACOBIAN_DISPLACEMENT

from .helpers import random_configuration, random_rod, thermal_steps


@pytest.mark.slow  # about a minute on two cores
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


def _rod_and_state(base="clamped"):
    rod = rs.Rod(
        n_bonds=3, bend_modulus=40.0, twist_modulus=70.0, drive=2.0, temperature=1.0, base=base
    )
    y0 = rs.arc(rod, 0.8, azimuth=0.4)
    y0 = y0.at[9:12].add(jnp.array([0.02, -0.03, 0.01])).at[12:].add(jnp.array([0.1, -0.2, 0.3]))
    return rod, y0


# Two steps of dt = 1e-3 tau0 from t0 = 0.25 with StepBrownianPath(key = PRNGKey(7)).
# Their first step equals the one recorded with the solvers that read the rod from
# `args`; the second is a full step of dt (a solve in tau0 with diffrax's
# ConstantStepSize took 3 steps of 2/3 dt there, see
# `test_fixed_steps_are_exact_from_any_start`).
_RECORDED = {
    ("clamped", "GeometricEulerMaruyama"): [
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        1.9079581793728388,
        0.32911460875771936,
        0.255131453560248,
        2.65313173274014,
        0.9073292376896609,
        0.5638965201356961,
        0.1,
        0.07867564452542014,
        0.19022515653019667,
    ],  # noqa: E501
    ("axial", "GeometricEulerMaruyama"): [
        0.05960577284309284,
        0.0,
        0.0,
        1.010678182691455,
        0.0,
        0.0,
        1.914741685325629,
        0.32929607537870664,
        0.2551416735131919,
        2.661235857243334,
        0.9082633125427392,
        0.5643847370945556,
        0.1,
        0.07879412474852038,
        0.19031882199106515,
    ],  # noqa: E501
    ("clamped", "LinearlyImplicitEulerMaruyama"): [
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        1.9145666234956698,
        0.3315818230026101,
        0.2499182837720705,
        2.6547980728182012,
        0.9063593710659716,
        0.5645263092869904,
        0.1,
        0.003323431511342914,
        0.23019638261256534,
    ],  # noqa: E501
}


@pytest.mark.parametrize("base, scheme", list(_RECORDED))
def test_steps_match_recorded(base, scheme):
    rod, y0 = _rod_and_state(base)
    sol = rs.solve_thermal(
        rod,
        y0,
        jnp.asarray(0.25),
        2,
        jnp.asarray(1e-3),
        jax.random.PRNGKey(7),
        solver=getattr(rs, scheme)(),
    )
    np.testing.assert_allclose(sol.ys[-1], _RECORDED[base, scheme], rtol=0, atol=1e-13)


@pytest.mark.parametrize("t0", [0.0, 0.1, 0.25, 7.0, 123.4])
def test_fixed_steps_are_exact_from_any_start(t0):
    # n steps of dt from any t0 land on t0 + k dt and succeed. (A solve in tau0 lets
    # ConstantStepSize count ceil((t1 - t0) / dt) steps, which rounds up to n + 1 when
    # t1 = t0 + n dt is inexact, and max_steps = n then stops it short of t1.)
    rod, y0 = _rod_and_state()
    sol = rs.solve_thermal(
        rod, y0, jnp.asarray(t0), 5, jnp.asarray(1e-3), jax.random.PRNGKey(7), save_every=1
    )
    assert sol.result == dfx.RESULTS.successful
    np.testing.assert_allclose(sol.ts, t0 + 1e-3 * np.arange(1, 6), rtol=1e-15, atol=1e-15)


class _ScaledDrift(rs.AbstractRodDrift):
    """The rod's drift (and Ito drift, and stiff Jacobian) times `scale`."""

    drift: rs.RodDrift
    scale: float

    def vf(self, t, y, args):
        return self.scale * self.drift.vf(t, y, args)

    def contr(self, t0, t1, **kwargs):
        return self.drift.contr(t0, t1, **kwargs)

    def prod(self, vf, control):
        return self.drift.prod(vf, control)

    def rates(self, t, y, args):
        return self.scale * self.drift.rates(t, y, args)

    def ito_drift(self, t, y, args):
        return self.scale * self.drift.ito_drift(t, y, args)

    def advance(self, t0, t1, y0, dy):
        return self.drift.advance(t0, t1, y0, dy)

    def stiff_jacobian(self, t, y, args, dense):
        return self.scale * self.drift.stiff_jacobian(t, y, args, dense)

    def stiff_operator(self, t, y, args):
        op = self.drift.stiff_operator(t, y, args)
        return eqx.tree_at(lambda o: o.scale, op, self.scale * op.scale)

    def axial_rotation(self, y_from, y_to):
        return self.drift.axial_rotation(y_from, y_to)

    def turn(self, dy, angle):
        return self.drift.turn(dy, angle)


@pytest.mark.slow
def test_solvers_step_the_drift_they_are_given():
    # The position update is linear in the drift: with the same noise, doubling the
    # drift moves the beads by as much again as the rod's own drift does.
    rod, y0 = _rod_and_state()
    dt = 1e-3
    path = rs.StepBrownianPath((rod.noise_size,), jax.random.PRNGKey(3), dt)
    n3 = 3 * rod.n_beads

    @eqx.filter_jit
    def step(solver, scale):
        terms = dfx.MultiTerm(_ScaledDrift(rs.RodDrift(rod), scale), rs.RodNoise(rod, path))
        return solver.step(terms, 0.25, 0.25 + dt, y0, None, None, False)[0]

    explicit = rs.GeometricEulerMaruyama()
    y = {s: step(explicit, jnp.asarray(s)) for s in (0.0, 1.0, 2.0)}
    assert float(jnp.max(jnp.abs(y[2.0] - y[1.0]))) > 1e-6
    np.testing.assert_allclose(
        (y[2.0] - y[1.0])[:n3], (y[1.0] - y[0.0])[:n3], rtol=1e-9, atol=1e-13
    )
    # the rod's own drift term gives the rod's step
    terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
    own = eqx.filter_jit(explicit.step)(terms, 0.25, 0.25 + dt, y0, None, None, False)[0]
    np.testing.assert_allclose(own, y[1.0], rtol=0, atol=1e-15)
    # without drift the implicit scheme has J = 0 too: the same noise-only step, with
    # either linear solver
    for linear_solver in ("lu", "gmres"):
        implicit = rs.LinearlyImplicitEulerMaruyama(linear_solver=linear_solver)
        np.testing.assert_allclose(step(implicit, jnp.asarray(0.0)), y[0.0], rtol=0, atol=1e-14)
    # and diffeqsolve passes the given drift through to the scheme
    sol = dfx.diffeqsolve(
        dfx.MultiTerm(_ScaledDrift(rs.RodDrift(rod), 2.0), rs.RodNoise(rod, path)),
        explicit,
        t0=0.25,
        t1=0.25 + dt,
        dt0=dt,
        y0=y0,
    )
    np.testing.assert_allclose(sol.ys[-1], y[2.0], rtol=0, atol=1e-14)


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
    geometric = np.asarray(rs.twist_rates(rod.frame, r, rod.unpack(jnp.asarray(rate))[0]))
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


def _primitives_under_cond(jaxpr, inside=False, found=None):
    """Names of the primitives of `jaxpr` (recursively) that sit inside a `cond`."""
    found = set() if found is None else found
    for eqn in jaxpr.eqns:
        if inside:
            found.add(eqn.primitive.name)
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            _primitives_under_cond(sub, inside or eqn.primitive.name == "cond", found)
    return found


def _turn(rod, dy, angle):
    """dy with each bead's vector turned by `angle` about x (numpy)."""
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    out = np.array(dy, dtype=float)
    n3 = 3 * rod.n_beads
    out[:n3] = (out[:n3].reshape(-1, 3) @ turn.T).reshape(-1)
    return out


def test_kept_jacobian_is_refreshed_every_k_steps_and_turned_with_the_rod():
    # jacobian_every = 3: step i uses (I - dt R J(y_3m) R^T)^-1, m = i // 3, with R the
    # rotation about x by the least-squares angle from the beads of y_3m to those of
    # y_i, applied to the explicit increment at y_i. Rebuilt here step by step.
    rod, y0 = _rod_and_state()
    dt, t0, n = 1e-3, 0.25, 7
    key = jax.random.PRNGKey(7)
    solver = rs.LinearlyImplicitEulerMaruyama(jacobian_every=3)
    sol = rs.solve_thermal(
        rod, y0, jnp.asarray(t0), n, jnp.asarray(dt), key, save_every=1, solver=solver
    )
    path = rs.StepBrownianPath((rod.noise_size,), key, dt)
    terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
    n3 = 3 * rod.n_beads

    @jax.jit
    def pieces(t, y):
        step = rs.GeometricEulerMaruyama().step(terms, t, t + dt, y, None, None, False)[0]
        return step - y, rs.stiff_jacobian(rod, t, y)

    y, expected, angles = np.asarray(y0), [], []
    for i in range(n):
        increment, jac = (np.asarray(x) for x in pieces(jnp.asarray(t0 + i * dt), jnp.asarray(y)))
        if i % 3 == 0:
            matrix = np.eye(y.size) - dt * jac
            ref = y[:n3].reshape(-1, 3)[:, 1:]
        cur = y[:n3].reshape(-1, 3)[:, 1:]
        angle = np.arctan2(np.sum(ref[:, 0] * cur[:, 1] - ref[:, 1] * cur[:, 0]), np.sum(ref * cur))
        angles.append(angle)
        y = y + _turn(rod, np.linalg.solve(matrix, _turn(rod, increment, -angle)), angle)
        expected.append(y)
    assert max(abs(a) for a in angles) > 1e-4  # the rod turns, so the turn is tested
    np.testing.assert_allclose(sol.ys, np.stack(expected), rtol=0, atol=1e-12)
    # and it is not the scheme with a Jacobian every step
    every = rs.solve_thermal(
        rod,
        y0,
        jnp.asarray(t0),
        n,
        jnp.asarray(dt),
        key,
        save_every=1,
        solver=rs.LinearlyImplicitEulerMaruyama(),
    )
    np.testing.assert_allclose(every.ys[:1], sol.ys[:1], rtol=0, atol=1e-14)
    assert float(jnp.max(jnp.abs(every.ys[-1] - sol.ys[-1]))) > 1e-9


def test_turned_jacobian_is_the_jacobian_of_the_turned_rod(getkey):
    # A rod without intrinsic curvature in the transported frame: the stiff Jacobian of
    # the state turned by phi about x is R J R^T, which the kept Jacobian relies on.
    rod = random_rod(6, temperature=0.0)
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    phi = 0.7
    turned = rs.turn_about_axis(rod, y, phi)
    np.testing.assert_allclose(float(rs.axial_rotation(rod, y, turned)), phi, rtol=1e-12)
    stiff = eqx.filter_jit(lambda y: rs.stiff_jacobian(rod, 0.0, y))
    jac = np.asarray(stiff(y))
    rot = np.stack([_turn(rod, e, phi) for e in np.eye(y.size)], axis=1)
    np.testing.assert_allclose(
        np.asarray(stiff(turned)),
        rot @ jac @ rot.T,
        rtol=0,
        atol=1e-9 * np.max(np.abs(jac)),
    )


def test_kept_jacobian_of_a_turned_state_is_the_fresh_one(getkey):
    # From the state turned by phi about x, one step with the Jacobian kept from the
    # unturned state equals the step with a fresh Jacobian, since J(R y) = R J(y) R^T
    # here: whatever way the scheme composes its rotations, a wrong sign or order would
    # leave the stiff part turned by 2 phi or not at all.
    rod = random_rod(6, temperature=1.0)
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    turned = rs.turn_about_axis(rod, y, 0.7)
    dt = 2e-3  # lambda dt ~ 1 for the stiffest modes: the Jacobian matters
    path = rs.StepBrownianPath((rod.noise_size,), getkey(), dt)
    terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
    kept = rs.LinearlyImplicitEulerMaruyama(jacobian_every=4)

    @eqx.filter_jit
    def steps(y, turned):
        state = kept.init(terms, 0.0, dt, y, None)  # the Jacobian at the unturned state
        with_kept = kept.step(terms, 0.0, dt, turned, None, state, False)[0]
        fresh = rs.LinearlyImplicitEulerMaruyama().step(terms, 0.0, dt, turned, None, None, False)
        explicit = rs.GeometricEulerMaruyama().step(terms, 0.0, dt, turned, None, None, False)
        matrix = jnp.eye(y.size) - dt * rs.stiff_jacobian(rod, 0.0, y)
        unturned = turned + jnp.linalg.solve(matrix, explicit[0] - turned)
        return with_kept, fresh[0], unturned

    with_kept, fresh, unturned = (np.asarray(x) for x in steps(y, turned))
    size = np.max(np.abs(fresh - np.asarray(turned)))
    np.testing.assert_allclose(with_kept, fresh, rtol=0, atol=1e-9 * size)
    assert np.max(np.abs(unturned - fresh)) > 1e-3 * size  # an unturned one is off


def test_kept_jacobian_skips_the_factorisation_under_vmap():
    # In a vmapped ensemble the refresh decision depends on the step count only, which
    # is the same for every member, so the step keeps a branch that holds the Jacobian
    # and its LU factorisation; a decision that differed per member would turn into a
    # select that factorises at every step.
    rod, y0 = _rod_and_state()
    dt = 1e-3
    path = rs.StepBrownianPath((rod.noise_size,), jax.random.PRNGKey(0), dt)
    terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
    solver = rs.LinearlyImplicitEulerMaruyama(jacobian_every=4)
    lu, step, age, y_ref = solver.init(terms, 0.0, dt, y0, None)
    ys = jnp.stack([y0, y0])

    def one(y, lu, age, y_ref):
        return solver.step(terms, 0.0, dt, y, None, (lu, step, age, y_ref), False)[0]

    def under_cond(age_axis):
        batch = jax.vmap(one, in_axes=(0, 0, age_axis, 0))
        ages = age if age_axis is None else jnp.stack([age, age])
        lus = jax.tree.map(lambda x: jnp.stack([x, x]), lu)
        return _primitives_under_cond(jax.make_jaxpr(batch)(ys, lus, ages, ys).jaxpr)

    assert "lu" in under_cond(None)
    assert "lu" not in under_cond(0)  # what a per-member decision would do


@pytest.mark.parametrize("every", [0, -2, True])
def test_jacobian_every_is_refused_outside_its_range(every):
    with pytest.raises(ValueError, match=r"jacobian_every must be an integer >= 1"):
        rs.LinearlyImplicitEulerMaruyama(jacobian_every=every)


@pytest.mark.parametrize("ratio", [1e3, pytest.param(10.0, marks=pytest.mark.slow)])
def test_gmres_steps_are_the_lu_steps(ratio):
    # The matrix-free solve reaches the dense one's trajectory to its tolerance, at the
    # Fig. 1(f) step (stiff rates times dt up to ~1e3) on a stiff and a flexible rod.
    params = rs.ReducedParameters.from_omega_ratio(12, ratio, 1.2)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y0 = rs.twirling_state(rod, rs.arc(rod, 0.3))
    dt, key = 0.8 / params.omega_c_theory, jax.random.PRNGKey(3)
    runs = {}
    for name in ("lu", "gmres"):
        solver = rs.LinearlyImplicitEulerMaruyama(linear_solver=name)
        sol = rs.solve_thermal(rod, y0, 0.0, 100, dt, key, save_every=50, solver=solver)
        assert sol.result == dfx.RESULTS.successful
        runs[name] = np.asarray(sol.ys)
    moved = np.max(np.abs(runs["lu"][-1] - np.asarray(y0)))
    assert moved > 0.1  # the rods moved
    np.testing.assert_allclose(runs["gmres"], runs["lu"], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(linear_solver="qr"), "linear_solver must be 'lu' or 'gmres'"),
        (dict(linear_solver="gmres", jacobian_every=4), "needs jacobian_every = 1"),
        (dict(linear_solver="gmres", gmres_rtol=1.5), r"gmres_rtol must be a float in \(0, 1\)"),
    ],
)
def test_linear_solver_settings_are_checked(kwargs, message):
    with pytest.raises(ValueError, match=message):
        rs.LinearlyImplicitEulerMaruyama(**kwargs)


def _kept_jacobian_radius(n, persistence, kept, steps=300):
    """Largest spectral radius of I + dt (I - dt J_0)^-1 J on a thermal trajectory at the
    Fig. 1(f) step 0.8 / omega_c, J_0 taken `kept` steps before J, and with J_0 = J."""
    params = rs.ReducedParameters.from_omega_ratio(n, persistence, 0.9)
    rod = rs.Rod.from_reduced(params, thermal=True)
    dt = 0.8 / params.omega_c_theory
    y0 = rs.twirling_state(rod, rs.arc(rod, 1e-3))
    ys = np.asarray(
        rs.solve_thermal(
            rod, y0, 0.0, steps, dt, jr.PRNGKey(2), solver=rs.LinearlyImplicitEulerMaruyama()
        ).ys
    )
    eye = np.eye(rod.state_size)

    def radius(j0, j):
        return np.max(np.abs(np.linalg.eigvals(eye + dt * np.linalg.solve(eye - dt * j0, j))))

    kept_r, fresh_r = [], []
    for s in range(steps // 2, steps - kept, 5):
        j0, j = (np.asarray(rs.stiff_jacobian(rod, 0.0, jnp.asarray(ys[i]))) for i in (s, s + kept))
        kept_r.append(radius(j0, j))
        fresh_r.append(radius(j, j))
    return max(kept_r), max(fresh_r), rs.thermal_displacement(dt)


@pytest.mark.slow  # two thermal runs and ~120 small eigensolves at N = 10
def test_a_kept_jacobian_is_stable_at_small_thermal_steps_and_not_at_large_ones():
    # benchmarks/kept_jacobian_stability.py, the reason for jacobian_interval's bound:
    # at 0.024 a per step (L_p/L = 1e3) a Jacobian 7 steps old damps like a fresh one;
    # at 0.245 a (L_p/L = 10) it amplifies errors that a fresh one does not (radius 3.2
    # against 1.02 here; asserted 0.5 apart)
    kept, fresh, moved = _kept_jacobian_radius(10, 1e3, 7)
    assert moved < MAX_KEPT_JACOBIAN_DISPLACEMENT and kept < fresh + 1e-3
    kept, fresh, moved = _kept_jacobian_radius(10, 10.0, 7)
    assert moved > MAX_KEPT_JACOBIAN_DISPLACEMENT and kept > fresh + 0.5
