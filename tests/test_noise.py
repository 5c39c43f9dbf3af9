import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import (
    folded_configuration,
    HELD,
    random_configuration,
    random_rod,
    rotne_prager_matrix,
    schur_mobility,
    thermal_steps,
)


def _configuration(rod, shape, key):
    if shape == "folded":
        return folded_configuration(rod), 0.3 * jax.random.normal(key, (rod.n_bonds,))
    return random_configuration(rod, key)


def _symmetric_root(matrix):
    lam, q = np.linalg.eigh(matrix)
    return (q * np.sqrt(np.clip(lam, 0, None))) @ q.T


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
@pytest.mark.parametrize("shape", ["random", "folded"])
def test_lanczos_is_the_symmetric_square_root(getkey, base, shape):
    # Against mu_eff^(1/2) z from the eigendecomposition of the Schur complement built
    # here from the pair formula: relative error below the tolerance, and nothing on
    # the held coordinates whatever z holds there.
    rod = random_rod(8, base=base)
    r, _ = _configuration(rod, shape, getkey())
    free, schur, _ = schur_mobility(r, base)
    root = _symmetric_root(schur)
    zs = jax.random.normal(getkey(), (3, 3 * rod.n_beads))
    for tolerance in (1e-3, 1e-7):
        noise = rs.LanczosNoise(tolerance, 60)
        sqrt_product = jax.vmap(
            lambda z: noise.sqrt_product(rod.base_condition, rod.mobility, r, z)
        )
        xs, iterations, change = sqrt_product(zs)
        exact = np.asarray(zs)[:, free] @ root
        err = np.linalg.norm(np.asarray(xs)[:, free] - exact, axis=1)
        assert np.all(err < tolerance * np.linalg.norm(exact, axis=1)), (err, iterations)
        assert np.all(change <= tolerance) and np.all((2 <= iterations) & (iterations < 60))
        np.testing.assert_array_equal(np.asarray(xs)[:, HELD[base]], 0.0)
    # the dense square root the rod reports for it is the same one
    dense = np.asarray(noise.factor(rod.base_condition, rod.mobility, r))
    np.testing.assert_allclose(dense[np.ix_(free, free)], root, atol=1e-10)
    np.testing.assert_array_equal(dense[HELD[base]], 0.0)


def test_lanczos_sqrt_is_exact_on_an_invariant_space_and_for_zero(getkey):
    # Free draining: mu_eff = I on the free coordinates, exact after one product.
    rod = random_rod(5, mobility=rs.FreeDraining())
    r, _ = random_configuration(rod, getkey())
    z = jax.random.normal(getkey(), (3 * rod.n_beads,))
    noise = rs.LanczosNoise(1e-6, 20)
    x, iterations, change = noise.sqrt_product(rod.base_condition, rod.mobility, r, z)
    free = rod.layout.free
    np.testing.assert_allclose(x[free], z[free], rtol=1e-12)
    assert int(iterations) == 1 and float(change) == 0.0
    x, iterations, _ = rs.lanczos_sqrt(lambda v: 2 * v, jnp.zeros(4), 1e-6, 10)
    np.testing.assert_array_equal(x, 0.0)
    assert int(iterations) == 0
    # a diagonal matrix with 4 distinct eigenvalues: an invariant space after 4 products
    d = jnp.array([1.0, 2.0, 3.0, 4.0])
    x, iterations, _ = rs.lanczos_sqrt(lambda v: d * v, jnp.ones(4), 1e-14, 10)
    np.testing.assert_allclose(x, jnp.sqrt(d), rtol=1e-12)
    assert int(iterations) <= 5


def test_lanczos_under_vmap_matches_one_at_a_time(getkey):
    # A batched while loop runs until the slowest member converges; the others must
    # keep the result they stopped at.
    rod = random_rod(8)
    r, _ = random_configuration(rod, getkey())
    noise = rs.LanczosNoise(1e-5, 40)
    zs = jax.random.normal(getkey(), (5, 3 * rod.n_beads)) * jnp.arange(5.0)[:, None]

    def one(z):
        return noise.sqrt_product(rod.base_condition, rod.mobility, r, z)

    xs, its, _ = jax.vmap(one)(zs)
    for z, x, it in zip(zs, xs, its):
        x1, it1, _ = one(z)
        np.testing.assert_allclose(x, x1, rtol=1e-12, atol=1e-14)
        assert int(it) == int(it1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tolerance=0.0), r"^tolerance must be a number in \(0, 1\), got 0.0.$"),
        (dict(tolerance=1.5), r"^tolerance must be a number in \(0, 1\), got 1.5.$"),
        (dict(tolerance=float("nan")), r"^tolerance must be a number in \(0, 1\), got nan.$"),
        (dict(max_iterations=1), r"^max_iterations must be an integer >= 2, got 1.$"),
        (dict(max_iterations=True), r"^max_iterations must be an integer >= 2, got True.$"),
    ],
)
def test_bad_lanczos_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rs.LanczosNoise(**kwargs)


def test_rod_noise_method_and_its_diffusion(getkey):
    rod = random_rod(6, temperature=1.0)
    assert isinstance(rod.noise, rs.CholeskyNoise)
    assert rod.noise.settings() == dict(method="cholesky")
    lanczos = random_rod(6, temperature=2.0, noise=rs.LanczosNoise(1e-8, 50))
    assert lanczos.noise.settings() == dict(method="lanczos", tolerance=1e-8, max_iterations=50)
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    g = rs.diffusion(lanczos, y)
    n3 = 3 * rod.n_beads
    meff = rod.effective_mobility(r)
    np.testing.assert_allclose((g @ g.T)[:n3, :n3], 2 * 2.0 * meff, atol=1e-10)
    # G dW and the matrix-free increment agree to the tolerance
    dw = jax.random.normal(getkey(), (rod.noise_size,))
    np.testing.assert_allclose(rs.noise_to_state(lanczos, y, dw), g @ dw, atol=1e-7)


@pytest.mark.parametrize("shape", ["random", "folded"])
def test_lanczos_step_noise_has_the_schur_complement_covariance(getkey, shape):
    # The position increments of one explicit step: covariance 2 k_BT dt mu_eff on the
    # free coordinates (mu_eff from the pair formula, independently of the package).
    # n samples: entry (i, j) has standard error s_ij = sqrt((S_ii S_jj + S_ij^2) / n);
    # the bound is 5 s_ij (so the largest of ~ 200 entries passes) plus the increments'
    # own error, relative 2 x tolerance of the covariance, sqrt(S_ii S_jj) each.
    tolerance = 1e-3
    rod = random_rod(6, temperature=1.0, noise=rs.LanczosNoise(tolerance, 40))
    r, theta = _configuration(rod, shape, getkey())
    y0 = rod.pack(r, theta)
    free, schur, plain = schur_mobility(r, "clamped")
    held = np.setdiff1d(np.arange(3 * rod.n_beads), free)
    n, dt = 16000, 1e-6
    ys = np.asarray(thermal_steps(rod, y0, dt, jax.random.split(getkey(), n)))
    dr = ys[:, : 3 * rod.n_beads] - np.asarray(y0)[None, : 3 * rod.n_beads]
    np.testing.assert_array_equal(dr[:, held], 0.0)
    dr = dr[:, free] - dr[:, free].mean(axis=0)
    cov = dr.T @ dr / (n - 1) / (2 * dt)
    d = np.diag(schur)
    scale = np.sqrt(np.outer(d, d))
    tol = 5 * np.sqrt((np.outer(d, d) + schur**2) / n) + 2 * tolerance * scale
    assert np.all(np.abs(cov - schur) < tol), np.max(np.abs(cov - schur) / tol)
    # and the test can fail: the base's correction is resolved
    assert np.max(np.abs(plain - schur) / tol) > 2


@pytest.mark.parametrize("n_bonds", [20, pytest.param(200, marks=pytest.mark.slow)])
def test_lanczos_centre_of_mass_diffusion_is_kirkwood(getkey, n_bonds):
    # A free straight chain of M beads: its centre of mass moves in one step by
    # sqrt(2 dt) (1/M) sum_i (S z)_i, variance 2 dt (1/M^2) sum_ij mu_ij,aa along each
    # axis a: the Kirkwood short-time diffusion coefficient, here from the pair formula.
    # With n samples a variance has relative standard error sqrt(2 / n); the bound is 5 of
    # them plus twice the tolerance.
    tolerance = 1e-4
    rod = random_rod(n_bonds, base="free", temperature=1.0, noise=rs.LanczosNoise(tolerance, 60))
    y0 = rs.straight(rod)
    r, _ = rod.unpack(y0)
    mu = rotne_prager_matrix(r)
    m = rod.n_beads
    kirkwood = np.array([mu[a::3, a::3].sum() for a in range(3)]) / m**2
    n = 4000
    dws = jax.random.normal(getkey(), (n, rod.noise_size))
    step = eqx.filter_jit(jax.vmap(lambda dw: rs.noise_to_state(rod, y0, dw)))
    dr = np.asarray(step(dws))[:, : 3 * m].reshape(n, m, 3)
    com = dr.mean(axis=1)  # in units of sqrt(2 k_BT dt) = 1
    var = np.mean(com**2, axis=0) / 2  # <dR_a^2> / (2 dt)
    assert np.all(np.abs(var / kirkwood - 1) < 5 * np.sqrt(2 / n) + 2 * tolerance), (
        var,
        kirkwood,
    )
    # along the chain the coefficient differs from across it by more than the bound
    assert abs(kirkwood[0] / kirkwood[1] - 1) > 10 * np.sqrt(2 / n)
