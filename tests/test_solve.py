import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import count_compiles


@pytest.mark.slow  # the same identity above omega_c is in the Fig. 1 and Fig. 2(a) quick tests
def test_below_critical_frequency_a_small_arc_decays_at_the_linear_rate():
    # At omega = 0.9 omega_c of eq. (6) (0.83 of this bead model's threshold) a bent rod
    # returns to twirling; once the fast modes have relaxed, R decays at the rate of the
    # leading eigenvalue of the linearisation.
    params = rs.ReducedParameters.from_omega_ratio(10, 1e3, 0.9)
    rod = rs.Rod.from_reduced(params)
    gamma, _ = rs.growth_rate(rod, params.omega)
    assert gamma < 0
    y0 = rs.twirling_state(rod, rs.arc(rod, 0.05))
    ts = jnp.linspace(0.0, 6.0 / abs(gamma), 61)
    sol = rs.solve_deterministic(rod, y0, ts, rtol=1e-8, atol=1e-10)
    radius = np.asarray(rs.observables(rod, sol.ts, sol.ys, sol.end_azimuth).end_radius)
    assert radius[-1] < 0.01 * radius[0]
    late = slice(20, None)
    rate = np.polyfit(np.asarray(sol.ts)[late], np.log(radius[late]), 1)[0]
    assert rate == pytest.approx(gamma, rel=0.03)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_rotating_frame_refuses_bad_rate(bad):
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    with pytest.raises(ValueError, match="frame_rotation must be a finite scalar"):
        rs.solve_deterministic(rod, rs.straight(rod), jnp.array([0.0, 1.0]), frame_rotation=bad)


def test_rotating_frame_refuses_intrinsic_curvature():
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, intrinsic_strain=(0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match="intrinsic curvature"):
        rs.solve_deterministic(rod, rs.straight(rod), jnp.array([0.0, 1.0]), frame_rotation=2.0)


def test_rotating_frame_refuses_the_lab_frame():
    # n = t x z^ is tied to z^: a turned rod has other twist angles, so the turning frame
    # would not be exact; follow stays in the lab for such a rod.
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, frame=rs.LabFrame())
    y0 = rs.arc(rod, 1.0)
    with pytest.raises(ValueError, match="frame_rotation must be 0 for a rod with LabFrame"):
        rs.solve_deterministic(rod, y0, jnp.array([0.0, 1.0]), frame_rotation=2.0)
    assert rs.frame_rate(rod, 0.0, y0, 0.0) == 0.0


@pytest.mark.slow  # about a minute on two cores
def test_rotating_frame_gives_the_lab_trajectory(getkey):
    # The dynamics is invariant under rotations about the axis, so integrating in a
    # frame turning at any rate and turning back reproduces the lab-frame solution.
    from .helpers import random_configuration

    rod = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(8, 1e2, 1.2))
    r, theta = random_configuration(rod, getkey(), alpha=1.0, noise=0.0)
    y0 = rod.pack(r, theta)
    ts = jnp.linspace(0.0, 0.05, 6)
    lab = rs.solve_deterministic(rod, y0, ts, rtol=1e-9, atol=1e-9)
    turning = rs.solve_deterministic(rod, y0, ts, rtol=1e-9, atol=1e-9, frame_rotation=40.0)
    np.testing.assert_allclose(turning.ys, lab.ys, atol=1e-6)


@pytest.mark.slow  # about a minute on two cores
def test_new_tolerances_reuse_the_compiled_solve():
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    y0, ts = rs.arc(rod, 0.3), jnp.array([0.0, 0.5])
    loose = rs.solve_deterministic(rod, y0, ts, rtol=1e-4, atol=1e-4)
    with count_compiles() as compiles:
        tight = rs.solve_deterministic(rod, y0, ts, rtol=1e-9, atol=1e-9)
        jax.block_until_ready(tight.ys)
    assert not compiles
    # the tolerances are used, not only accepted: the tight run takes more steps and
    # both agree to the loose tolerance
    assert int(tight.num_steps) > int(loose.num_steps)
    np.testing.assert_allclose(tight.ys, loose.ys, atol=1e-3)


@pytest.mark.parametrize("name, value", [("rtol", 0.0), ("atol", -1e-6), ("rtol", float("nan"))])
def test_bad_tolerance_is_refused(name, value):
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    with pytest.raises(ValueError, match=f"{name} must be a finite scalar > 0"):
        rs.solve_deterministic(rod, rs.straight(rod), jnp.array([0.0, 1.0]), **{name: value})


def test_zero_temperature_solve_holds_no_host_callback():
    # A host callback (a run-time check) keeps a program out of JAX's persistent
    # compilation cache; the solve saves and starts without Diffrax's checks.
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)

    def solve(y0, ts, dt0, rotation):
        return rs.solve_deterministic(rod, y0, ts, dt0=dt0, frame_rotation=rotation)

    args = (rs.arc(rod, 0.3), jnp.linspace(0.0, 0.5, 3), jnp.asarray(1e-3), jnp.asarray(0.5))
    assert "callback" not in str(jax.make_jaxpr(solve)(*args))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ts=jnp.array([0.0, 0.5, 0.4])), "ts must be increasing"),
        (dict(ts=jnp.array([1.0, 1.0])), "ts must be increasing"),
        (dict(ts=jnp.array([0.0])), "ts must be at least two finite save times"),
        (dict(ts=jnp.array([0.0, jnp.nan])), "ts must be at least two finite save times"),
        (dict(dt0=0.0), "dt0 must be a finite scalar > 0"),
        (dict(dt0=-1e-3), "dt0 must be a finite scalar > 0"),
    ],
)
def test_bad_save_times_or_first_step_are_refused(kwargs, match):
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    kwargs = dict(dict(ts=jnp.array([0.0, 1.0])), **kwargs)
    with pytest.raises(ValueError, match=match):
        rs.solve_deterministic(rod, rs.straight(rod), kwargs.pop("ts"), **kwargs)
