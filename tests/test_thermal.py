import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import (
    bend_and_twist_samples,
    boltzmann_bends,
    normals,
    random_configuration,
    random_rod,
    schur_mobility,
    thermal_steps,
    undriven_chain,
)


def _ensemble(rod, y0, n_steps, dt, keys, save_every, solver=None):
    run = eqx.filter_vmap(
        lambda k: (
            rs.solve_thermal(
                rod,
                y0,
                jnp.asarray(0.0),
                n_steps,
                jnp.asarray(dt),
                k,
                save_every=save_every,
                solver=solver,
            ).ys
        )
    )
    return run(keys)


@pytest.mark.parametrize(
    "solver",
    [
        rs.GeometricEulerMaruyama(),
        # at its own (large) step the implicit scheme is checked below
        pytest.param(rs.LinearlyImplicitEulerMaruyama(), marks=pytest.mark.slow),
    ],
)
def test_equilibrium_bend_and_twist_statistics(getkey, solver):
    # Undriven clamped chain at k_BT = 1: each interior bead's turning angle phi has
    # p(u) ~ exp(-A u) on u = 1 - cos(phi) in [0, 2], and each twist Omega_3 is Gaussian
    # with mean 0 and variance 1/C. Errors from 32 independent trajectories (each one's
    # time average is one sample), tolerance 4 standard errors plus the O(dt) bias of
    # either scheme on the fastest twist mode (lambda dt / 2 < 2 %; explicit Euler
    # overestimates the variance, the linearly implicit scheme underestimates it).
    bend, twist = 3.0, 3.0
    rod = undriven_chain(bend, twist)
    y0 = rs.straight(rod)
    dt, n_steps = 1e-3, 20000
    assert dt < 0.5 * rs.max_stable_step(rod, y0)
    keys = jax.random.split(getkey(), 32)
    ys = _ensemble(rod, y0, n_steps, dt, keys, save_every=10, solver=solver)
    ys = ys[:, ys.shape[1] // 10 :]  # drop the first 10 % (equilibration)
    u, omega3 = bend_and_twist_samples(rod, ys)

    def check(samples, expected, bias):
        per_run = jnp.mean(samples, axis=(1, 2))
        mean = float(jnp.mean(per_run))
        err = float(jnp.std(per_run) / np.sqrt(len(per_run)))
        assert abs(mean - expected) < 4 * err + bias * abs(expected), (mean, expected, err)

    u_exact = 1 / bend - 2 * np.exp(-2 * bend) / (1 - np.exp(-2 * bend))
    check(u, u_exact, 0.02)
    check(omega3, 0.0, 0.0)  # no spurious twist drift
    check(omega3**2, 1 / twist, 0.02)


def test_bond_length_at_the_clamp_is_boltzmann(getkey):
    # The Ito drift k_BT div(mu_eff) is what makes the held base sample the Boltzmann
    # distribution: mu is divergence-free, mu_eff is not, through the hydrodynamic
    # coupling to the held beads. It is largest next to the clamp. N = 2: only bead 2
    # moves, on a soft bond (K = 16) at bead 1, so its length b has the exact average
    # of p(b) ~ b^2 exp(-K (b - 1)^2 / 2), whatever the (soft, A = 1) bending does.
    # Without the Ito drift the missing outward push shortens the bond: <b> comes out
    # 0.0077 a low, 7 standard errors of this sample (32 runs x 20000 steps, the first
    # 10 % dropped; b decorrelates in ~5 steps).
    stretch = 16.0
    rod = rs.Rod(
        n_bonds=2, bend_modulus=1.0, twist_modulus=3.0, stretch_modulus=stretch, temperature=1.0
    )
    y0 = rs.straight(rod)
    # lambda dt = 0.2 on the stretch mode: the explicit scheme's bias on <b> is
    # below the statistical error here
    dt = 0.1 * rs.max_stable_step(rod, y0)
    ys = _ensemble(rod, y0, 20000, dt, jax.random.split(getkey(), 32), save_every=10)
    r = np.asarray(ys[:, ys.shape[1] // 10 :, : 3 * rod.n_beads]).reshape(32, -1, 3, 3)
    per_run = np.linalg.norm(r[:, :, 2] - r[:, :, 1], axis=-1).mean(axis=1)
    mean, err = per_run.mean(), per_run.std(ddof=1) / np.sqrt(len(per_run))
    b = np.linspace(1e-6, 1 + 40 / np.sqrt(stretch), 200_001)
    w = b**2 * np.exp(-0.5 * stretch * (b - 1) ** 2)
    exact = np.sum(w * b) / np.sum(w)  # uniform grid, smooth integrand: converged
    assert err < 0.0077 / 5  # the sample resolves the Ito drift's effect
    assert abs(mean - exact) < 3 * err, (mean, exact, err)


def _linear_sample(rod, y0, cov, key, n):
    """`n` states y0 + x, x Gaussian with covariance `cov` (zero on held coordinates)."""
    active = np.nonzero(np.diag(cov) > 0)[0]
    chol = np.linalg.cholesky(cov[np.ix_(active, active)])
    z = np.asarray(jax.random.normal(key, (n, active.size)))
    x = np.zeros((n, rod.state_size))
    x[:, active] = z @ chol.T
    return jnp.asarray(y0)[None] + jnp.asarray(x)


def _chain_observables(rod, ys):
    """Per saved frame (runs, frames): end transverse (y_N^2 + z_N^2), end extension
    x_N - x_0, end tilt 1 - t_(N-1) . x, the lengths of the free bonds, and per interior
    bead 1 - cos(phi) and Omega_3."""
    r = ys[..., : 3 * rod.n_beads].reshape(*ys.shape[:2], rod.n_beads, 3)
    psi = ys[..., 3 * rod.n_beads :]
    t = jax.vmap(jax.vmap(rs.tangents))(r)
    return dict(
        end_transverse=r[..., -1, 1] ** 2 + r[..., -1, 2] ** 2,
        end_extension=r[..., -1, 0] - r[..., 0, 0],
        end_tilt=1 - t[..., -1, 0],
        bond=jnp.linalg.norm(jnp.diff(r[..., 1:, :], axis=-2), axis=-1),
        bend=1 - jnp.sum(t[..., :-1, :] * t[..., 1:, :], axis=-1),
        twist=jax.vmap(jax.vmap(lambda r, th: rs.strains(r, th, rod.frame).twist))(r, psi),
    )


def _quadratic(rod, cov, rows):
    """Sum over `rows` of w^T cov w, each w given as (index, coefficient) pairs."""
    total = 0.0
    for row in rows:
        w = np.zeros(rod.state_size)
        for i, c in row:
            w[i] += c
        total += w @ cov @ w
    return total


@pytest.mark.slow
@pytest.mark.parametrize(
    "scheme, jacobian_every", [("implicit", 1), ("implicit", rs.JACOBIAN_EVERY), ("explicit", None)]
)
def test_slow_observables_at_the_offered_step(getkey, scheme, jacobian_every):
    # Undriven clamped chain, N = 6, L_p/L = 100, at the step `choose_thermal_step` offers
    # (implicit: 1/omega_c, 15 x the explicit limit here; explicit: half the limit).
    # The end-point fluctuations live in the slowest bending mode (lambda_1 dt = 0.02
    # for the implicit step) and come out right; local bend and twist fluctuations live
    # in stiff modes and are damped by the implicit step, by the factor the scheme's
    # linear-noise theory (`stationary_covariance`) gives. References: the exact
    # discrete-chain averages, times that factor. Errors: 32 runs from Gaussian starts
    # drawn from the linearised equilibrium, ~50 slowest relaxation times each;
    # tolerance 4 standard errors plus 2 % (scheme bias on the slow mode and the
    # nonlinearity of the factor, both O(L / L_p) = 1 %). A Jacobian kept for a few steps
    # is taken near the same rest state, so the same factors hold.
    n, bend = 6, 600.0
    rod = undriven_chain(bend, 2 * bend, n_bonds=n)
    y0 = rs.straight(rod)
    dt = rs.choose_thermal_step(rod, y0, scheme).dt
    exact = rs.stationary_covariance(rod, y0)
    sampled = rs.stationary_covariance(rod, y0, dt, scheme)
    n3 = 3 * rod.n_beads
    rows = dict(
        end_transverse=[[(3 * n + c, 1.0)] for c in (1, 2)],
        end_tilt=[[(3 * n + c, 1.0), (3 * (n - 1) + c, -1.0)] for c in (1, 2)],
        bend=[
            [(3 * (i + 1) + c, 1.0), (3 * i + c, -2.0), (3 * (i - 1) + c, 1.0)]
            for i in range(1, n)
            for c in (1, 2)
        ],
        twist=[[(n3 + i, 1.0), (n3 + i - 1, -1.0)] for i in range(1, n)],
        shortening=[
            [(3 * (k + 1) + c, 1.0), (3 * k + c, -1.0)] for k in range(1, n) for c in (1, 2)
        ],
    )
    factor = {k: _quadratic(rod, sampled, v) / _quadratic(rod, exact, v) for k, v in rows.items()}
    assert abs(factor["end_transverse"] - 1) < 0.015
    if scheme == "implicit":
        # what the large step gets wrong: stiff-mode fluctuations are damped
        assert factor["bend"] < 0.6 and factor["twist"] < 0.3
    truth = rs.clamped_chain_statistics(n, bend, float(rod.stretch_modulus), 2 * bend)
    slowest = 9.45  # 1/tau0, the slowest rate of stiff_jacobian here (twice degenerate)
    n_steps = 4 * round(12.5 / (slowest * dt))  # ~50 relaxation times
    key, start_key = jax.random.split(getkey())
    starts = _linear_sample(rod, y0, exact, start_key, 32)
    solver = None
    if scheme == "implicit":
        solver = rs.LinearlyImplicitEulerMaruyama(jacobian_every=jacobian_every)
    save_every = n_steps // 500
    n_steps -= n_steps % save_every  # solve_thermal saves every save_every steps
    run = eqx.filter_vmap(
        lambda y, k: (
            rs.solve_thermal(
                rod,
                y,
                jnp.asarray(0.0),
                n_steps,
                jnp.asarray(dt),
                k,
                save_every=save_every,
                solver=solver,
            ).ys
        )
    )
    ys = run(starts, jax.random.split(key, 32))
    obs = _chain_observables(rod, ys[:, ys.shape[1] // 10 :])

    def check(name, expected, rtol=0.02):
        samples = obs[name].reshape(obs[name].shape[0], -1)  # (runs, frames x sites)
        per_run = np.mean(np.asarray(samples), axis=1)
        mean, err = per_run.mean(), per_run.std(ddof=1) / np.sqrt(len(per_run))
        assert abs(mean - expected) < 4 * err + rtol * abs(expected), (name, mean, expected, err)
        return mean, err

    check("end_transverse", truth["end_transverse"])
    check("end_tilt", truth["end_tilt"] * factor["end_tilt"])
    bend_mean, _ = check("bend", truth["bend"] * factor["bend"])
    check("twist", 0.0, 0.0)  # <Omega_3> = 0: no spurious twist drift
    obs["twist"] = obs["twist"] ** 2
    check("twist", truth["twist"] * factor["twist"])
    # Bond lengths: exactly <b> = 1 + 2/K. A step's thermal displacement stretches the
    # bonds geometrically (by |transverse displacement|^2 / 2), which the stiff stretch
    # mode undoes within the step; the linearly implicit step undoes it only at the next
    # step, so it samples the bonds too long, by O(dt) (here 5e-4 a, 27 standard errors).
    k = float(rod.stretch_modulus)
    excess, err = check("bond", 1 + 2 / k, rtol=2e-3)
    excess -= 1 + 2 / k
    if scheme == "implicit" and jacobian_every == 1:
        assert 10 * err < excess < 1e-3
    elif scheme == "implicit":
        # A kept Jacobian stretches them less (1.8e-4 a, 9 standard errors, measured).
        assert -4 * err < excess < 1e-3
    else:
        assert abs(excess) < 4 * err
    # thermal shortening n - <x_N - x_0>: the bonds' tilts, less that excess
    obs["shortening"] = n - obs.pop("end_extension")
    check("shortening", (n - truth["end_extension"]) * factor["shortening"] - (n - 1) * excess)
    if scheme == "implicit":
        assert bend_mean < 0.8 * truth["bend"]  # the damping is seen, not only predicted


def test_short_time_diffusion_matches_mobility(getkey):
    # <dr dr^T> over one step = 2 k_BT mu_eff dt (plus O(dt^2) drift).
    rod = undriven_chain(n_bonds=5)
    y0 = rs.arc(rod, 0.5)
    dt = 1e-6
    keys = jax.random.split(getkey(), 4000)
    ys = _ensemble(rod, y0, 1, dt, keys, save_every=1)[:, 0]
    dr = (ys - y0[None, :])[:, : 3 * rod.n_beads]
    cov = dr.T @ dr / len(keys) / (2 * dt)
    meff = rod.effective_mobility(rod.unpack(y0)[0])
    # sampling error of a covariance entry ~ sqrt((mu_ii mu_jj + mu_ij^2) / samples)
    tol = 5 * np.sqrt(2.0 / len(keys))
    np.testing.assert_allclose(cov, meff, atol=tol)


@pytest.mark.parametrize("base", ["clamped", "axial"])
def test_step_noise_has_the_schur_complement_covariance(getkey, base):
    # Holding the base coordinates c by virtual forces leaves the free ones f with the
    # mobility mu_ff - mu_fc mu_cc^-1 mu_cf, and fluctuation-dissipation gives one step's
    # position increments the covariance 2 k_BT dt times it. The reference is built
    # here from the Rotne-Prager pair formula, independently of the package.
    rod = random_rod(6, base=base, temperature=1.0)
    r, theta = random_configuration(rod, getkey())
    y0 = rod.pack(r, theta)
    free, schur, plain = schur_mobility(r, base)
    held = np.setdiff1d(np.arange(3 * rod.n_beads), free)
    # exactly, the noise factor: L L^T = Schur complement, L zero on held coordinates
    chol = np.asarray(rod.base_condition.noise_factor(rod.mobility, r))
    np.testing.assert_allclose((chol @ chol.T)[np.ix_(free, free)], schur, atol=1e-12)
    np.testing.assert_array_equal(chol[held], 0.0)
    # statistically, from the increments the solver takes
    n, dt = 16000, 1e-6
    ys = np.asarray(thermal_steps(rod, y0, dt, jax.random.split(getkey(), n)))
    dr = ys[:, : 3 * rod.n_beads] - np.asarray(y0)[None, : 3 * rod.n_beads]
    np.testing.assert_array_equal(dr[:, held], 0.0)
    # The drift part of the explicit step is the same for every sample and drops out
    # of the centred covariance.
    dr = dr[:, free] - dr[:, free].mean(axis=0)
    cov = dr.T @ dr / (n - 1) / (2 * dt)
    # sampling error of entry (i, j): sqrt((S_ii S_jj + S_ij^2) / n); 5 of them, for
    # the largest of ~ 200 independent entries to pass
    d = np.diag(schur)
    tol = 5 * np.sqrt((np.outer(d, d) + schur**2) / n)
    assert np.all(np.abs(cov - schur) < tol), np.max(np.abs(cov - schur) / tol)
    # and the base's correction is resolved: in its worst entry plain mu_ff is more
    # than twice the tolerance (10 standard errors) away, so sampling it would fail
    assert np.max(np.abs(plain - schur) / tol) > 2


def test_thermal_run_through_z_axis_stays_finite(getkey):
    # Bent by 90 deg in the x-z plane, the outer tangents point along +z, where the
    # paper's lab frame is singular; the default transport frame is not.
    rod = rs.Rod(n_bonds=6, bend_modulus=20.0, twist_modulus=40.0, temperature=1.0, drive=5.0)
    y0 = rs.arc(rod, np.pi / 2, azimuth=np.pi / 2)
    t = rs.tangents(rod.unpack(y0)[0])
    assert float(jnp.min(jnp.linalg.norm(jnp.cross(t, jnp.array([0.0, 0, 1])), axis=-1))) < 1e-12
    lab = eqx.tree_at(lambda m: m.frame, rod, rs.LabFrame())
    r0 = rod.unpack(y0)[0]
    # there the lab frame's normals are ill-defined (their derivative blows up) ...
    assert float(jnp.max(jnp.abs(jax.jacfwd(lambda r: normals(lab, r))(r0)))) > 1e8
    assert float(jnp.max(jnp.abs(jax.jacfwd(lambda r: normals(rod, r))(r0)))) < 10
    dt = 0.3 * rs.max_stable_step(rod, y0)
    sol = rs.solve_thermal(
        rod, y0, jnp.asarray(0.0), 3000, jnp.asarray(dt), getkey(), save_every=100
    )
    assert bool(jnp.all(jnp.isfinite(sol.ys)))
    lengths = jnp.linalg.norm(jnp.diff(rod.unpack(sol.ys[-1])[0], axis=0), axis=-1)
    # bond lengths fluctuate with standard deviation 1/sqrt(K), K = 16 A = 320
    np.testing.assert_allclose(lengths, 1.0, atol=5 / np.sqrt(320.0))


def test_chunks_continue_the_same_realisation(getkey):
    rod = undriven_chain(n_bonds=4)
    y0, key, dt = rs.arc(rod, 0.3), getkey(), jnp.asarray(1e-3)
    whole = rs.solve_thermal(rod, y0, jnp.asarray(0.0), 200, dt, key, save_every=100)
    first = rs.solve_thermal(rod, y0, jnp.asarray(0.0), 100, dt, key, save_every=100)
    second = rs.solve_thermal(rod, first.ys[-1], jnp.asarray(0.1), 100, dt, key, save_every=100)
    np.testing.assert_allclose(second.ys[-1], whole.ys[-1], rtol=1e-12, atol=1e-12)


@pytest.mark.slow  # four integrators to compile, for three kinds of path
def test_given_brownian_path(getkey):
    rod = undriven_chain(n_bonds=4)
    y0, key, dt = rs.arc(rod, 0.3), getkey(), jnp.asarray(1e-3)
    t0 = jnp.asarray(0.0)
    default = rs.solve_thermal(rod, y0, t0, 20, dt, key, save_every=20)
    step_path = rs.StepBrownianPath((rod.noise_size,), key, dt)
    given = rs.solve_thermal(rod, y0, t0, 20, dt, None, save_every=20, path=step_path)
    np.testing.assert_array_equal(given.ys, default.ys)
    # a tree is evaluated at the steps' times: two chunks see the noise of one run
    tree = dfx.VirtualBrownianTree(0.0, 0.02, tol=5e-4, shape=(rod.noise_size,), key=key)
    whole = rs.solve_thermal(rod, y0, t0, 20, dt, None, save_every=20, path=tree)
    first = rs.solve_thermal(rod, y0, t0, 10, dt, None, save_every=10, path=tree)
    second = rs.solve_thermal(
        rod, first.ys[-1], jnp.asarray(0.01), 10, dt, None, save_every=10, path=tree
    )
    np.testing.assert_allclose(second.ys[-1], whole.ys[-1], rtol=1e-12, atol=1e-12)
    assert not np.allclose(whole.ys[-1], default.ys[-1])
    with pytest.raises(ValueError, match="key"):
        rs.solve_thermal(rod, y0, t0, 20, dt, None)


@pytest.mark.slow  # about a minute on two cores
def test_ensembles_batch_over_keys_and_parameters(getkey):
    rod = undriven_chain(n_bonds=4)
    y0, dt = rs.arc(rod, 0.3), jnp.asarray(1e-3)
    keys = jax.random.split(getkey(), 3)
    ys = _ensemble(rod, y0, 50, dt, keys, save_every=50)
    assert not np.allclose(ys[0], ys[1])
    single = rs.solve_thermal(rod, y0, jnp.asarray(0.0), 50, dt, keys[1], save_every=50).ys
    np.testing.assert_allclose(ys[1], single, rtol=1e-12, atol=1e-14)
    # over parameters: a batch of rods with different drive frequencies
    omegas = jnp.array([0.0, 3.0, 6.0])
    rods = eqx.filter_vmap(lambda w: eqx.tree_at(lambda m: m.drive, rod, rs.ConstantDrive(w)))(
        omegas
    )
    batch = eqx.filter_vmap(
        lambda m: rs.solve_thermal(m, y0, jnp.asarray(0.0), 50, dt, keys[0], save_every=50).ys
    )(rods)
    ref = rs.solve_thermal(
        eqx.tree_at(lambda m: m.drive, rod, rs.ConstantDrive(6.0)),
        y0,
        jnp.asarray(0.0),
        50,
        dt,
        keys[0],
        save_every=50,
    ).ys
    np.testing.assert_allclose(batch[2], ref, rtol=1e-12, atol=1e-14)


def test_unstable_step_is_refused(tmp_path):
    rod = undriven_chain(n_bonds=4)
    y0 = rs.straight(rod)
    limit = rs.max_stable_step(rod, y0)
    with pytest.raises(ValueError, match="largest stable step is"):
        rs.simulate(rod, y0, rs.RunConfig(t_end=1.0, dt=3 * limit), tmp_path / "x.nc")


@pytest.mark.slow  # about 3 min on two cores
def test_equilibrium_bends_of_a_long_chain_with_lanczos_noise(getkey):
    # N = 200 with Krylov increments. A flexible chain (A = 3) coils up, so the mobility
    # is that of a compact, partly overlapping configuration. From a straight start the
    # long-wavelength bending modes need far longer than a test to equilibrate (a
    # turning angle rotates all of the chain beyond it), and every mode carries the same
    # share of <1 - cos phi>; so each trajectory starts from an exact Boltzmann sample of
    # the bends (untwisted), and the test is that the dynamics keeps it: a wrong noise
    # amplitude or Ito drift moves the ~3/4 of the modes that relax within the run.
    # Errors from 8 independent trajectories (each one's average over beads and time one
    # sample); 4 standard errors plus the scheme's O(dt) bias (2 %) and twice the
    # tolerance. The mean twist must stay 0 (no spurious twist drift).
    bend, twist, tolerance = 3.0, 3.0, 1e-4
    rod = rs.Rod(
        n_bonds=200,
        bend_modulus=bend,
        twist_modulus=twist,
        temperature=1.0,
        noise=rs.LanczosNoise(tolerance, 40),
    )
    starts = jnp.stack(
        [rod.pack(boltzmann_bends(rod, seed), jnp.zeros(rod.n_bonds)) for seed in range(8)]
    )
    dt, n_steps = 1e-3, 2000
    assert dt < 0.5 * rs.max_stable_step(rod, starts[0])
    keys = jax.random.split(getkey(), 8)
    run = eqx.filter_vmap(
        lambda y0, k: (
            rs.solve_thermal(
                rod, y0, jnp.asarray(0.0), n_steps, jnp.asarray(dt), k, save_every=20
            ).ys
        )
    )
    ys = run(starts, keys)
    u, omega3 = bend_and_twist_samples(rod, ys)

    def check(samples, expected, bias):
        per_run = jnp.mean(samples, axis=(1, 2))
        mean = float(jnp.mean(per_run))
        err = float(jnp.std(per_run) / np.sqrt(len(per_run)))
        bound = 4 * err + (bias + 2 * tolerance) * abs(expected)
        assert abs(mean - expected) < bound, (mean, expected, err)

    u_exact = 1 / bend - 2 * np.exp(-2 * bend) / (1 - np.exp(-2 * bend))
    check(u[:, ys.shape[1] // 2 :], u_exact, 0.02)  # the second half of the run
    check(omega3, 0.0, 0.0)
    # and the test can fail: the same run with the noise halved cools the bends
    cold = eqx.tree_at(lambda r: r.temperature, rod, jnp.asarray(0.25))
    ys = eqx.filter_vmap(
        lambda y0, k: (
            rs.solve_thermal(
                cold, y0, jnp.asarray(0.0), n_steps, jnp.asarray(dt), k, save_every=20
            ).ys
        )
    )(starts[:2], keys[:2])
    r = ys[..., : 3 * rod.n_beads].reshape(*ys.shape[:2], rod.n_beads, 3)
    t = jax.vmap(jax.vmap(rs.tangents))(r)
    u_cold = 1 - jnp.sum(t[..., :-1, :] * t[..., 1:, :], axis=-1)
    assert float(jnp.mean(u_cold[:, ys.shape[1] // 2 :])) < 0.8 * u_exact
