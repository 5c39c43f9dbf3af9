import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod, rotation


def _turned(rod, y, angle):
    """`y` with its positions turned by `angle` about x (psi unchanged)."""
    r, psi = rod.unpack(y)
    return rod.pack(r @ rotation([1.0, 0.0, 0.0], angle).T, psi)


@pytest.fixture(scope="module")
def whirled():
    # A driven rod with an axially sliding base in a bent, twisted state (it moves, so
    # chi and V_par are nonzero), the same state turned by 0.7 rad about x, and the
    # straight twirling state; their observables in one call.
    rod = random_rod(6, base="axial")
    r, theta = random_configuration(rod, jax.random.PRNGKey(3))
    y = rod.pack(r, theta)
    ys = jnp.stack([y, _turned(rod, y, 0.7), rs.twirling_state(rod)])
    ts = jnp.array([0.0, 0.1, 0.2])
    azimuth = jnp.array([0.2, 0.5, 1.4])
    return rod, ys, rs.observables(rod, ts, ys, azimuth)


def test_observables_of_a_state_and_its_turned_copy(whirled):
    # A turn about x changes no observable of a rod without intrinsic curvature (the
    # drift turns with it in the transport frame): to rounding.
    rod, ys, obs = whirled
    assert len(obs) == 3
    for name in ("end_radius", "chi_instantaneous", "base_torque", "base_velocity"):
        value = getattr(obs, name)
        assert value[1] == pytest.approx(value[0], rel=1e-10, abs=1e-12), name
    for name in ("energy_stretch", "energy_bend", "energy_twist", "extension"):
        value = getattr(obs, name)
        assert value[1] == pytest.approx(value[0], rel=1e-12), name
    np.testing.assert_allclose(obs.twist_density[1], obs.twist_density[0], rtol=1e-12)
    assert abs(obs.chi_instantaneous[0]) > 1e-2 and abs(obs.base_velocity[0]) > 1e-4
    r = np.asarray(ys[0][: 3 * rod.n_beads]).reshape(-1, 3)
    assert obs.end_radius[0] == pytest.approx(np.hypot(r[-1, 1], r[-1, 2]), rel=1e-15)
    assert obs.extension[0] == pytest.approx((r[-1, 0] - r[0, 0]) / 6, rel=1e-15)
    np.testing.assert_array_equal(obs.omega, 2.0)


def test_observables_of_the_twirling_state(whirled):
    # Straight: R = 0, extension 1, no bend or stretch energy, and the motor torque of a
    # rod whose every bond spins at omega, M = N omega / mu_r (eq. of twirling_torque).
    rod, _, obs = whirled
    assert obs.end_radius[2] == 0 and obs.extension[2] == pytest.approx(1.0, rel=1e-15)
    assert obs.energy_bend[2] == pytest.approx(0.0, abs=1e-20)
    assert obs.energy_stretch[2] == pytest.approx(0.0, abs=1e-20)
    assert obs.energy_twist[2] > 0
    assert obs.base_torque[2] == pytest.approx(6 * 2.0 / 3.0, rel=1e-10)


def test_chi_is_the_rate_of_the_accumulated_azimuth(whirled):
    # Centred differences of end_azimuth inside, one-sided at the ends.
    _, _, obs = whirled
    np.testing.assert_allclose(obs.chi, [3.0, 6.0, 9.0], rtol=1e-13)
    np.testing.assert_array_equal(obs.end_azimuth, [0.2, 0.5, 1.4])
    np.testing.assert_array_equal(obs.time, [0.0, 0.1, 0.2])


@eqx.filter_jit
def _along_the_drift(rod, y, h):
    # chi and V_par of `y`, and the end's azimuth and the base's x a step h back and
    # forward along the deterministic velocities
    v = rod.drift(0.0, y)

    def moved(s):
        r, _ = rod.unpack(y + s * v)
        return jnp.arctan2(r[-1, 2], r[-1, 1]), r[0, 0]

    back, forward = moved(-h), moved(h)
    return rs.crankshaft_frequency(rod, 0.0, y), rs.base_velocity(rod, 0.0, y), back, forward


@pytest.mark.slow
def test_crankshaft_frequency_and_base_velocity_are_rates_along_the_drift(whirled):
    # chi = d(end azimuth)/dt and V_par = d(x_base)/dt along the bead velocities, by
    # centred differences to O(h^2) (h = 1e-5 tau0: relative error ~1e-8); the same values
    # as `observables` gives.
    rod, ys, obs = whirled
    h = 1e-5
    chi, velocity, (az0, x0), (az1, x1) = _along_the_drift(rod, ys[0], h)
    assert float(chi) == pytest.approx(float(az1 - az0) / (2 * h), rel=1e-6)
    assert float(velocity) == pytest.approx(float(x1 - x0) / (2 * h), rel=1e-6)
    assert float(chi) == pytest.approx(obs.chi_instantaneous[0], rel=1e-12)
    assert float(velocity) == pytest.approx(obs.base_velocity[0], rel=1e-12)


def test_observables_index_like_their_frames(whirled):
    _, _, obs = whirled
    assert list(obs.as_dict()) == [f.name for f in dataclasses.fields(rs.Observables)]
    first, last = obs[0], obs[-1]
    assert len(first) == 1 and first.twist_density.shape == (1, 5)
    assert first.time[0] == 0.0 and last.time[0] == 0.2 and len(last) == 1
    middle = obs[1:3]
    np.testing.assert_array_equal(middle.chi, obs.chi[1:3])
    assert len(middle) == 2


def test_states_of_another_rod_are_refused_with_one_line():
    # (A mismatch of the times is refused as well, here already by the tests' shape
    # checks of the annotations.)
    rod = random_rod(6)
    ys = jnp.stack([rs.straight(rod)] * 3)[:, :-1]
    with pytest.raises(
        ValueError, match=r"^ys must have shape \(len\(ts\), 27\) = \(3, 27\)"
    ) as err:
        rs.observables(rod, jnp.arange(3.0), ys, jnp.zeros(3))
    assert "\n" not in str(err.value)


def test_end_radius_is_the_distance_of_the_free_end_from_the_x_axis():
    rod = random_rod(4)
    r, psi = rod.unpack(rs.straight(rod))
    y = rod.pack(r.at[-1].set(jnp.array([2.0, 3.0, -4.0])), psi)
    assert float(rs.end_radius(rod, y)) == 5.0
    assert float(rs.end_radius(rod, rs.straight(rod))) == 0.0


def test_helicity_flips_sign_in_a_mirror():
    rng = np.random.default_rng(1)
    r = jnp.asarray(np.cumsum(rng.normal(size=(8, 3)), axis=0))
    mirror = r * jnp.array([[1.0, 1.0, -1.0]])
    assert float(rs.helicity(mirror)) == pytest.approx(-float(rs.helicity(r)))
    assert abs(float(rs.helicity(r))) > 1e-3


def test_helicity_of_a_helix_and_a_plane_curve():
    # A right-handed helix (x, cos, sin turning about +x) has positive helicity, the
    # same for every triple of bonds, so N - 2 times that of the first; a plane curve
    # has none; neither changes under rotations and translations.
    s = np.arange(9) * 0.6
    helix = jnp.asarray(np.stack([0.4 * s, np.cos(s), np.sin(s)], -1))
    value = float(rs.helicity(helix))
    assert value > 0.05
    assert value == pytest.approx(6 * float(rs.helicity(helix[:4])), rel=1e-12)
    q = rotation([0.3, -1.0, 2.0], 1.1)
    moved = helix @ q.T + jnp.array([[1.0, -2.0, 0.5]])
    assert float(rs.helicity(moved)) == pytest.approx(value, rel=1e-12)
    plane = helix.at[:, 2].set(0.0)
    assert abs(float(rs.helicity(plane))) < 1e-15
