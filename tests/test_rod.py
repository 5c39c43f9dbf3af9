import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod


@pytest.mark.parametrize("frame", [rs.TransportFrame(), rs.LabFrame()])
def test_forces_match_finite_differences(getkey, frame):
    # f . dr = -dE for a displacement that carries the material frames without spin:
    # the twist angles follow by the finite kinematic update (independent of autodiff).
    rod = random_rod(7, frame=frame, base="free", intrinsic_strain=(0.1, 0.05, -0.1))
    r, theta = random_configuration(rod, getkey())
    force, torque = rod.forces(r, theta)
    dr = jax.random.normal(getkey(), r.shape)
    h = 1e-5

    def energy(s):
        r2 = r + s * dr
        return rod.energy(r2, theta + rs.kinematic_twist(rod.frame, r, r2)).total

    fd = (energy(h) - energy(-h)) / (2 * h)
    assert float(fd) == pytest.approx(-float(jnp.sum(force * dr)), rel=1e-6)
    dth = jax.random.normal(getkey(), theta.shape)
    fd = (rod.energy(r, theta + h * dth).total - rod.energy(r, theta - h * dth).total) / (2 * h)
    assert float(fd) == pytest.approx(-float(jnp.sum(torque * dth)), rel=1e-6)


def test_kinematic_twist_matches_drift_rates(getkey):
    # The finite kinematic update tends to -b . n' dt for small steps.
    rod = random_rod(7, base="free")
    r, _ = random_configuration(rod, getkey())
    v = jax.random.normal(getkey(), r.shape)
    h = 1e-6
    np.testing.assert_allclose(
        rs.kinematic_twist(rod.frame, r, r + h * v) / h,
        rs.twist_rates(rod.frame, r, v),
        rtol=1e-4,
        atol=1e-6,
    )


@pytest.mark.parametrize("hydro", [True, False])
def test_twirling_steady_state(hydro):
    # Straight rod with the linear twist profile: no bead moves, every bond spins at
    # omega (psi' = 0), and the base torque balances the rotational drag of all N bonds,
    # M = N omega / mu_r, with C Omega_3(s) = omega (s - L) / mu_r.
    params = rs.ReducedParameters.from_omega_ratio(20, 100.0, 0.8)
    rod = rs.Rod.from_reduced(params, hydrodynamics=hydro)
    y = rs.twirling_state(rod)
    dy = rod.drift(0.0, y)
    np.testing.assert_allclose(dy, 0.0, atol=1e-8 * params.omega)
    m = rod.base_torque(0.0, y)
    assert float(m) == pytest.approx(20 * params.omega / 3.0, rel=1e-12)
    r, theta = rod.configuration(0.0, y)
    s = jnp.arange(1, 20, dtype=float)  # arclength of the interior beads
    expected = params.omega * (s - 20) / (3.0 * params.twist_modulus)
    np.testing.assert_allclose(rs.strains(r, theta, rod.frame).twist, expected, rtol=1e-12)


@pytest.mark.slow  # about a minute on two cores
def test_twirling_state_is_reached_dynamically():
    # From an untwisted straight rod below omega_c the twist relaxes onto the profile.
    params = rs.ReducedParameters.from_omega_ratio(8, 10.0, 0.5)
    rod = rs.Rod.from_reduced(params, hydrodynamics=False)
    sol = rs.solve_deterministic(rod, rs.straight(rod), jnp.array([0.0, 5.0]), rtol=1e-8, atol=1e-8)
    _, psi = rod.unpack(sol.ys[-1])
    np.testing.assert_allclose(psi - psi[0], rs.twirling_profile(rod), atol=1e-6)


@pytest.mark.parametrize("base", ["clamped", "axial"])
def test_clamp_holds(getkey, base):
    rod = random_rod(6, base=base)
    r, theta = random_configuration(rod, getkey())
    dy = rod.drift(0.3, rod.pack(r, theta))
    v, _ = rod.unpack(dy)
    held = np.zeros(3 * 7, bool)
    held[list(rod.layout.held)] = True
    np.testing.assert_array_equal(np.asarray(v).ravel()[held], 0.0)
    assert bool(jnp.all(jnp.abs(v.ravel()[~held]) > 0))
    g = rs.diffusion(rod, rod.pack(r, theta))
    np.testing.assert_array_equal(np.asarray(g)[np.flatnonzero(held)], 0.0)


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
def test_effective_mobility_is_schur_complement(getkey, base):
    # mu_eff on the free coordinates equals ((mu^-1)_ff)^-1, positive definite.
    rod = random_rod(6, base=base)
    r, _ = random_configuration(rod, getkey())
    f = rod.layout.free
    meff = rod.effective_mobility(r)[np.ix_(f, f)]
    inv = jnp.linalg.inv(rs.rotne_prager(r))[np.ix_(f, f)]
    np.testing.assert_allclose(meff, jnp.linalg.inv(inv), rtol=1e-10, atol=1e-12)
    assert float(jnp.min(jnp.linalg.eigvalsh(meff))) > 0
    chol = rod.base_condition.noise_factor(rod.mobility, r)[np.ix_(f, f)]
    np.testing.assert_allclose(chol @ chol.T, meff, atol=1e-12)


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
def test_ito_drift_is_divergence_of_mobility(getkey, base):
    rod = random_rod(6, base=base, temperature=1.0)
    r, theta = random_configuration(rod, getkey())
    ito = rs.ito_drift(rod, rod.pack(r, theta))[: 3 * 7]
    jac = jax.jacfwd(lambda x: rod.effective_mobility(x.reshape(-1, 3)))(r.ravel())
    free = np.zeros(21)
    free[rod.layout.free] = 1.0
    np.testing.assert_allclose(ito, jnp.einsum("ijj,j->i", jac, free) * free, atol=1e-13)


def test_external_force_moves_axial_base():
    rod = random_rod(6, base="axial", external_force=-2.0, drive=0.0)
    v, _ = rod.unpack(rod.drift(0.0, rs.straight(rod)))
    assert float(v[0, 0]) < 0 and float(v[-1, 0]) < 0  # the whole rod is pulled along -x
    np.testing.assert_allclose(v[:, 1:], 0.0, atol=1e-14)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="n_bonds"):
        rs.Rod(n_bonds=1, bend_modulus=1.0, twist_modulus=1.0)
    with pytest.raises(ValueError, match="bend_modulus"):
        rs.Rod(n_bonds=5, bend_modulus=-1.0, twist_modulus=1.0)
    with pytest.raises(ValueError, match="omega"):
        rs.Rod(n_bonds=5, bend_modulus=1.0, twist_modulus=1.0, drive=float("nan"))
    with pytest.raises(ValueError, match="base"):
        rs.Rod(n_bonds=5, bend_modulus=1.0, twist_modulus=1.0, base="glued")


class _DenseRotnePrager(rs.AbstractMobility):
    """Rotne-Prager from the full matrix alone: columns by slicing it, their Jacobian by
    differentiating it."""

    def __call__(self, positions):
        return rs.rotne_prager(positions)

    def apply(self, positions, force):
        return (self(positions) @ force.reshape(-1)).reshape(force.shape)

    def columns(self, positions, beads):
        return self(positions)[:, [3 * b + a for b in beads for a in range(3)]]

    def column_jacobian(self, positions, beads):
        def rows(x, i):
            return self.columns(positions.at[i].set(x), beads)[3 * i : 3 * i + 3]

        return jnp.stack([jax.jacfwd(rows)(positions[i], i) for i in range(positions.shape[0])])


@pytest.mark.parametrize("base", ["clamped", "axial"])
def test_ito_drift_dense_mobility(getkey, base):
    rod = random_rod(5, base=base, temperature=1.0)
    generic = random_rod(5, base=base, temperature=1.0, mobility=_DenseRotnePrager())
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    ito = eqx.filter_jit(lambda m, y: rs.ito_drift(m, y))
    drift = eqx.filter_jit(lambda m, y: m.drift(0.0, y))
    np.testing.assert_allclose(ito(generic, y), ito(rod, y), atol=1e-14)
    np.testing.assert_allclose(drift(generic, y), drift(rod, y), rtol=1e-12, atol=1e-12)
