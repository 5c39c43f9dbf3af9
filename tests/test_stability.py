import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def _rod(n, ratio=1e3, twist_ratio=2.0, hydro=True, omega_ratio=1.0):
    params = rs.ReducedParameters.from_omega_ratio(n, ratio, omega_ratio, twist_ratio=twist_ratio)
    return rs.Rod.from_reduced(params, hydrodynamics=hydro), params


def test_fixed_point_is_stationary():
    rod, params = _rod(8, omega_ratio=1.3)
    y = rs.twirling_fixed_point(rod)
    np.testing.assert_allclose(rod.drift(0.0, y), 0.0, atol=1e-9 * params.omega)


def test_stability_jacobian_is_the_jacobian_at_the_fixed_point():
    # One loop of forward products does the Newton and then the columns: the same
    # fixed point and the same matrix as the direct jacfwd there.
    from rodsde._stability import _analysis_rod

    rod, _ = _rod(5, omega_ratio=1.2)
    lab = _analysis_rod(rod)
    y = rs.twirling_fixed_point(lab)
    idx = rod.layout.free_state
    direct = jax.jit(jax.jacfwd(lambda z: lab.drift(0.0, z)))(y)[np.ix_(idx, idx)]
    np.testing.assert_allclose(
        rs.stability_jacobian(rod), direct, rtol=0, atol=1e-12 * float(jnp.abs(direct).max())
    )


@pytest.mark.slow  # the frames' agreement on the drift itself is in test_frames.py
def test_spectrum_does_not_depend_on_reference_frame():
    # The lab and transport frames describe the same dynamics; near the x axis the
    # change of variables between them is smooth, so the spectra coincide.
    rod, _ = _rod(6, omega_ratio=1.1)
    jac_lab = rs.stability_jacobian(rod)  # computed in the lab frame
    idx = rod.layout.free_state
    y = rs.twirling_fixed_point(rod)
    jac_tr = jax.jit(jax.jacfwd(lambda z: rod.drift(0.0, z)))(y)[np.ix_(idx, idx)]
    ev_lab = np.sort_complex(np.linalg.eigvals(np.asarray(jac_lab)))
    ev_tr = np.sort_complex(np.linalg.eigvals(np.asarray(jac_tr)))
    np.testing.assert_allclose(ev_lab, ev_tr, rtol=1e-8, atol=1e-8 * np.abs(ev_lab).max())


@pytest.mark.slow  # one to three minutes on two cores
def test_critical_frequency_matches_slender_body_theory():
    # Eq. (6), omega_c = 8.9 mu_r A / L^2, is asymptotically exact for slender rods: the
    # bead model with hydrodynamics lands within 2 % for N = 30 and closer than N = 10.
    rod30, p30 = _rod(30)
    cp = rs.critical_frequency(rod30)
    assert abs(cp.omega_c / p30.omega_c_theory - 1) < 0.02
    # a Hopf pair: the leading eigenvalue crosses zero with a finite imaginary part
    assert cp.chi_c > 0 and abs(cp.residual) < 1e-6 * cp.chi_c
    g_below, _ = rs.growth_rate(rod30, 0.99 * cp.omega_c)
    g_above, _ = rs.growth_rate(rod30, 1.01 * cp.omega_c)
    assert g_below < 0 < g_above
    rod10, p10 = _rod(10)
    ratio10 = rs.critical_frequency(rod10).omega_c / p10.omega_c_theory
    assert abs(cp.omega_c / p30.omega_c_theory - 1) < abs(ratio10 - 1)
    # the critical point carries eq. (6) for its own rod
    assert cp.omega_c_theory == pytest.approx(p30.omega_c_theory, rel=1e-14)
    assert cp.ratio == pytest.approx(cp.omega_c / p30.omega_c_theory, rel=1e-14)


@pytest.mark.slow
def test_critical_frequency_independent_of_twist_rigidity():
    # omega_c ~ mu_r A / L^2 does not depend on C (the paper's scaling argument).
    a = rs.critical_frequency(_rod(10, twist_ratio=1.0)[0]).omega_c
    b = rs.critical_frequency(_rod(10, twist_ratio=2.0)[0]).omega_c
    assert a == pytest.approx(b, rel=1e-5)


def test_growth_rate_linear_in_supercriticality():
    # Gamma / chi ~ eps near onset (Fig. 2a): doubling a small eps doubles Gamma.
    rod, _ = _rod(10)
    cp = rs.critical_frequency(rod)
    g1, c1 = rs.growth_rate(rod, cp.omega_c * 1.01)
    g2, c2 = rs.growth_rate(rod, cp.omega_c * 1.02)
    assert (g2 / c2) / (g1 / c1) == pytest.approx(2.0, rel=0.05)


@pytest.mark.slow
def test_critical_frequency_gradient_matches_finite_differences():
    rod, _ = _rod(6, ratio=10.0)

    def omega_c(bend):
        return rs.critical_frequency_value(eqx.tree_at(lambda m: m.bend_modulus, rod, bend))

    bend = rod.bend_modulus
    grad = float(jax.grad(omega_c)(bend))
    h = 1e-4 * float(bend)
    fd = (float(omega_c(bend + h)) - float(omega_c(bend - h))) / (2 * h)
    assert grad == pytest.approx(fd, rel=1e-5)
    # and omega_c scales nearly linearly with A at fixed stretch modulus
    assert grad * float(bend) / float(omega_c(bend)) == pytest.approx(1.0, rel=0.05)


def test_stability_refuses_unsupported_setups():
    params = rs.ReducedParameters.from_omega_ratio(6, 1e3, 1.0)
    with pytest.raises(ValueError, match="base"):
        rs.critical_frequency(rs.Rod.from_reduced(params, base="axial"))
    with pytest.raises(ValueError, match="intrinsic_strain"):
        rs.critical_frequency(rs.Rod.from_reduced(params, intrinsic_strain=(0.1, 0.0, 0.0)))
    for guess in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match=r"^guess must be a finite omega_c > 0"):
            rs.critical_frequency(rs.Rod.from_reduced(params), guess=guess)


def test_critical_frequency_from_a_guess_is_the_same_root():
    # A guess only moves the first bracket (+-2 %, widened until it changes sign), on
    # either side of the root and even outside that first bracket.
    rod, _ = _rod(10)
    omega_c = rs.critical_frequency(rod).omega_c
    for factor in (0.9, 0.99, 1.01, 1.3):
        cp = rs.critical_frequency(rod, guess=factor * omega_c)
        assert cp.omega_c == pytest.approx(omega_c, rel=1e-9)
        assert abs(cp.residual) < 1e-6 * cp.chi_c


@pytest.mark.slow  # two dense Jacobians, eagerly
def test_twist_jacobian_on_the_straight_shape_is_tridiagonal():
    # twirling_fixed_point builds it from three forward passes, which is exact only if
    # no twist angle reaches beyond its neighbours (off the root, both mobilities).
    from rodsde._stability import _analysis_rod, _tridiagonal, _tridiagonal_seeds

    for hydro in (True, False):
        rod = _analysis_rod(_rod(7, hydro=hydro)[0])
        y0 = rs.twirling_state(rod)
        idx = 3 * rod.n_beads + np.arange(1, rod.n_bonds)
        y0 = y0.at[idx].add(0.01 * jnp.sin(jnp.arange(len(idx), dtype=float)))

        def residual(psi, rod=rod, y0=y0, idx=idx):
            return rod.drift(0.0, y0.at[idx].set(psi))[idx]

        full = jax.jacfwd(residual)(y0[idx])
        assert float(jnp.max(jnp.abs(jnp.diagonal(full, 1)))) > 0  # the coupling is there
        seeds = jnp.asarray(_tridiagonal_seeds(len(idx)))
        _, products = jax.vmap(lambda v, r=residual, p=y0[idx]: jax.jvp(r, (p,), (v,)))(seeds)
        np.testing.assert_allclose(
            _tridiagonal(products, len(idx)),
            full,
            rtol=0,
            atol=1e-12 * float(jnp.max(jnp.abs(full))),
        )
