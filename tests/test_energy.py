import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_rod


@pytest.mark.parametrize("alpha", [0.3, 1.5, 3.0])
@pytest.mark.parametrize("n_bonds", [5, 30])
def test_arc_bend_energy_exact(alpha, n_bonds):
    # Beads on a circle of radius rho with unit chords: kappa = 1/rho exactly at every
    # interior bead, so E = A/2 (N-1) a / rho^2 with 1/rho = 2 sin(phi/2), phi = alpha/(N-1).
    rod = random_rod(n_bonds, bend_modulus=7.0)
    r, psi = rod.unpack(rs.arc(rod, alpha, azimuth=0.7))
    e = rod.energy(r, psi)
    phi = alpha / (n_bonds - 1)
    expected = 0.5 * 7.0 * (n_bonds - 1) * (2 * np.sin(phi / 2)) ** 2
    assert float(e.bend) == pytest.approx(expected, rel=1e-12)
    assert float(e.twist) == pytest.approx(0.0, abs=1e-20)
    assert float(e.stretch) == pytest.approx(0.0, abs=1e-20)


def test_arc_energy_continuum_limit():
    # E -> A alpha^2 / (2 L) as N grows, with relative error alpha^2 / (12 (N-1)^2) ...
    alpha, bend = 2.0, 3.0
    for n in (10, 40, 160):
        rod = random_rod(n, bend_modulus=bend * n)  # A scaled so that A/L is fixed
        e = rod.energy(*rod.unpack(rs.arc(rod, alpha)))
        continuum = rod.bend_modulus * alpha**2 / (2 * (n - 1))
        assert abs(float(e.bend) / float(continuum) - 1) < alpha**2 / (12 * (n - 1) ** 2) * 1.01


@pytest.mark.parametrize("frame", [rs.TransportFrame(), rs.LabFrame()])
def test_uniform_twist_energy(frame):
    n, c, tau = 12, 9.0, 0.37
    rod = random_rod(n, twist_modulus=c, frame=frame)
    r, _ = rod.unpack(rs.straight(rod))
    theta = tau * jnp.arange(n, dtype=float)
    e = rod.energy(r, theta)
    assert float(e.twist) == pytest.approx(0.5 * c * (n - 1) * tau**2, rel=1e-12)
    np.testing.assert_allclose(rs.twist_density(r, theta, frame), tau, rtol=1e-12)
    # Twist beyond pi per bond is not folded back: no false minimum at +-pi.
    big = rod.energy(r, 4.0 * jnp.arange(n, dtype=float))
    assert float(big.twist) == pytest.approx(0.5 * c * (n - 1) * 16.0, rel=1e-12)


def test_intrinsic_ground_states():
    # An intrinsically twisted straight rod and an intrinsically curved ring arc cost
    # no energy in their ground state.
    n, tau = 10, 0.2
    rod = random_rod(n, intrinsic_strain=(0.0, 0.0, tau))
    r, _ = rod.unpack(rs.straight(rod))
    assert float(rod.energy(r, tau * jnp.arange(n, dtype=float)).total) < 1e-20

    alpha = 1.0
    kappa = 2 * np.sin(alpha / (2 * (n - 1)))
    # The arc bends towards +y; with theta = 0 the transport frame has d1 = y^ ... so
    # the curvature binormal kb = z^ kappa has components (kb.d1, kb.d2) = (0, kappa).
    rod = random_rod(n, intrinsic_strain=(0.0, kappa, 0.0))
    r, psi = rod.unpack(rs.arc(rod, alpha))
    s = rs.strains(r, psi, rod.frame)
    np.testing.assert_allclose(s.bend[..., 1], kappa, rtol=1e-12)
    np.testing.assert_allclose(s.bend[..., 0], 0.0, atol=1e-14)
    assert float(rod.energy(r, psi).total) < 1e-20
    # ... and the straight rod then costs A/2 (N-1) kappa^2.
    rs_, _ = rod.unpack(rs.straight(rod))
    e = rod.energy(rs_, psi)
    assert float(e.bend) == pytest.approx(0.5 * 40.0 * (n - 1) * kappa**2, rel=1e-12)


def test_stretch_energy():
    rod = random_rod(4, stretch_modulus=100.0)
    r, psi = rod.unpack(rs.straight(rod))
    e = rod.energy(r * 1.1, psi)
    assert float(e.stretch) == pytest.approx(4 * 0.5 * 100.0 * 0.1**2, rel=1e-12)
