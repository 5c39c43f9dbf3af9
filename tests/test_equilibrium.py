import equinox as eqx
import numpy as np
import pytest

import rodsde as rs

from .helpers import undriven_chain


def _chain(n_bonds=8, bend=80.0, twist=160.0, hydro=True):
    return undriven_chain(bend, twist, n_bonds, hydro)


@eqx.filter_jit
def _linearisation(rod, y):
    return rs.diffusion(rod, y), rs.force_jacobian(rod, 0.0, y)


def _blocks(rod, y):
    """Active coordinates, the elastic Hessian H and the mobility mu (G G^T / 2) on them."""
    g, dforce = map(np.asarray, _linearisation(rod, y))
    mu = 0.5 * g @ g.T
    active = np.nonzero(np.diag(mu) > 0)[0]
    block = np.ix_(active, active)
    return active, -dforce[block], mu[block]


@pytest.fixture(scope="module")
def chain():
    """N = 8, L_p/L = 10, Rotne-Prager, straight: rod, state, active set, H, mu."""
    rod = _chain()
    y = rs.straight(rod)
    return (rod, y) + _blocks(rod, y)


@pytest.mark.parametrize("hydro", [True, False])
def test_exact_covariance_is_the_inverse_hessian(chain, hydro):
    # Fluctuation-dissipation: J P + P J^T + G G^T = 0 with J = -mu H and G G^T = 2 mu
    # has the solution P = H^-1 (k_BT = 1), whatever the mobility.
    if hydro:
        rod, y, active, hess, _ = chain
    else:
        rod = _chain(hydro=False)
        y = rs.straight(rod)
        active, hess, _ = _blocks(rod, y)
    # 3 (N + 1) - 6 held positions, N - 1 undriven twists
    assert active.size == 3 * rod.n_beads - 6 + rod.n_bonds - 1
    p = rs.stationary_covariance(rod, y)[np.ix_(active, active)]
    np.testing.assert_allclose(p @ hess, np.eye(active.size), atol=1e-9)


@pytest.mark.parametrize("scheme, sign", [("implicit", 1.0), ("explicit", -1.0)])
def test_scheme_covariance_in_closed_form(chain, scheme, sign):
    # With J = -mu H, the modes z of mu^(1/2) H mu^(1/2) (rates lambda) decouple and a
    # fixed-step scheme gives each the variance 1 / (lambda (1 +- lambda dt / 2)), i.e.
    # P = (H +- dt/2 H mu H)^-1: the implicit scheme samples a stiffened energy, the
    # explicit one a softened one (unstable once lambda dt >= 2).
    rod, y, active, hess, mu = chain
    lam_max = np.max(np.linalg.eigvals(mu @ hess).real)
    dt = 0.6 / lam_max if scheme == "explicit" else 0.03
    p = rs.stationary_covariance(rod, y, dt, scheme)[np.ix_(active, active)]
    expected = np.linalg.inv(hess + sign * 0.5 * dt * hess @ mu @ hess)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(p, expected, atol=1e-9 * scale)


def test_scheme_covariance_converges_to_the_exact_one(chain):
    rod, y = chain[:2]
    exact = rs.stationary_covariance(rod, y)
    errors = []
    for dt in (1e-5, 1e-6):
        for scheme in ("explicit", "implicit"):
            p = rs.stationary_covariance(rod, y, dt, scheme)
            errors.append(np.max(np.abs(p - exact)) / np.max(np.abs(exact)))
    # first order in dt, in both directions
    assert errors[2] < 0.2 * errors[0] and errors[3] < 0.2 * errors[1]
    assert max(errors[2:]) < 1e-3


def test_clamped_chain_statistics_linear_limit():
    # For a stiff chain the exact averages approach those of the harmonic (linearised)
    # chain, i.e. the inverse Hessian, with corrections of relative order L / L_p.
    n, bend, twist = 8, 1e5, 2e5
    rod = _chain(n, bend, twist)
    y = rs.straight(rod)
    p = rs.stationary_covariance(rod, y)
    exact = rs.clamped_chain_statistics(n, bend, float(rod.stretch_modulus), twist)
    end = 3 * n  # x of the free bead N
    linear_transverse = p[end + 1, end + 1] + p[end + 2, end + 2]
    np.testing.assert_allclose(exact["end_transverse"], linear_transverse, rtol=1e-3)
    # the continuum cantilever: <R_perp^2> = 2 L^3 / (3 L_p) up to discreteness, O(1/N)
    assert abs(linear_transverse / (2 * n**3 / (3 * bend)) - 1) < 2.0 / n
    # stretch: <x_N - x_0> = a + (N - 1) <b> cos-averaged, <b> = 1 + 2/K + O(1/K^2)
    k = float(rod.stretch_modulus)
    b_mean = (exact["end_extension"] - 1) / np.sum(exact["tangent_correlation"][1:])
    np.testing.assert_allclose(b_mean, 1 + 2 / k, rtol=5 / k**2)
    n3 = 3 * rod.n_beads
    # twist: Omega_3 = psi_k - psi_(k-1) at linear order; its variance is 1/C
    w = np.zeros(rod.state_size)
    w[n3 + 3], w[n3 + 2] = 1.0, -1.0
    np.testing.assert_allclose(w @ p @ w, exact["twist"], rtol=1e-8)


def test_clamped_chain_statistics_flexible_limit():
    # A -> 0: the bond directions are uniform, so <t_0 . t_k> = 0 for k > 0 and
    # <R_perp^2> = (2/3) (N - 1) <b^2>.
    s = rs.clamped_chain_statistics(5, 1e-6, 1e6, 1.0)
    np.testing.assert_allclose(s["tangent_correlation"][1:], 0.0, atol=1e-6)
    np.testing.assert_allclose(s["end_transverse"], 2 / 3 * 4, rtol=1e-5)
    np.testing.assert_allclose(s["end_tilt"], 1.0, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_bonds=1), "n_bonds"),
        (dict(bend_modulus=-1.0), "bend_modulus"),
        (dict(stretch_modulus=np.nan), "stretch_modulus"),
        (dict(twist_modulus=0.0), "twist_modulus"),
    ],
)
def test_clamped_chain_statistics_refuses_bad_input(kwargs, match):
    args = dict(n_bonds=5, bend_modulus=10.0, stretch_modulus=100.0, twist_modulus=20.0)
    with pytest.raises(ValueError, match=match):
        rs.clamped_chain_statistics(**(args | kwargs))


def test_stationary_covariance_refuses_bad_input():
    rod = _chain(4)
    y = rs.straight(rod)
    with pytest.raises(ValueError, match="scheme"):
        rs.stationary_covariance(rod, y, 1e-3, "midpoint")
    with pytest.raises(ValueError, match="dt"):
        rs.stationary_covariance(rod, y, None, "implicit")
    with pytest.raises(ValueError, match="dt"):
        rs.stationary_covariance(rod, y, -1e-3, "explicit")
