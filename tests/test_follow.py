import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def _whirling_rod():
    # Below omega_c a small arc decays while the end circles at the linear-stability chi.
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 0.9)
    return params, rs.Rod.from_reduced(params, hydrodynamics=False)


@pytest.mark.slow  # about a minute on two cores
def test_end_azimuth_does_not_alias_with_coarse_saves():
    # One solve saved every t_end / 4, where the end turns by more than pi between saves,
    # against a followed run (chunks of t_end / 4, each turning with the rod, saved
    # every t_end / 16): the accumulated azimuths agree at the common times to the
    # solver tolerance, and the mean whirl rate is the linear-stability chi. (Both
    # solves have five save times, so they share one compiled program.)
    params, rod = _whirling_rod()
    gamma, chi = rs.growth_rate(rod, params.omega)
    y0 = rs.twirling_state(rod, rs.arc(rod, 0.3))
    t_end = 6 / abs(gamma)
    spacing = t_end / 4
    assert chi * spacing > np.pi  # a frame-to-frame estimate would alias
    coarse = rs.solve_deterministic(rod, y0, jnp.linspace(0, t_end, 5), rtol=1e-8, atol=1e-8)
    fine = rs.collect(
        rs.follow(
            rod, y0, duration=t_end, chunk_time=spacing, saves_per_chunk=4, rtol=1e-8, atol=1e-8
        )
    )
    assert fine.ts.shape == (17,)
    # late on R is ~0.01 a, so position errors of 1e-7 a are 1e-5 rad; a lost turn is 2 pi
    np.testing.assert_allclose(coarse.end_azimuth, fine.observables.end_azimuth[::4], atol=1e-4)
    # the arc has decayed to the leading mode over the last interval; 1e-3 is its
    # residual transient
    measured = (coarse.end_azimuth[-1] - coarse.end_azimuth[-2]) / spacing
    assert float(measured) == pytest.approx(chi, rel=1e-3)
    r = np.asarray(coarse.ys[:, 3 * rod.n_bonds : 3 * rod.n_beads])
    naive = np.diff(np.unwrap(np.arctan2(r[:, 2], r[:, 1])))[-1] / spacing
    assert abs(naive - chi) > 0.5 * chi


def test_thermal_end_azimuth_is_independent_of_the_save_interval(getkey):
    # The same noise (keyed on the step index) saved every step or every 50 steps:
    # the accumulated azimuth at the common frames is the same, although the floppy
    # end, close to the axis, turns by more than pi between coarse saves.
    rod = rs.Rod(n_bonds=4, bend_modulus=2.0, twist_modulus=2.0, temperature=1.0, drive=3.0)
    y0 = rs.straight(rod)
    key, dt = jax.random.PRNGKey(1), jnp.asarray(2e-3)
    fine = rs.solve_thermal(rod, y0, jnp.asarray(0.0), 2000, dt, key, save_every=1)
    coarse = rs.solve_thermal(rod, y0, jnp.asarray(0.0), 2000, dt, key, save_every=50)
    np.testing.assert_allclose(coarse.ys, fine.ys[49::50], atol=1e-12)
    np.testing.assert_allclose(coarse.end_azimuth, fine.end_azimuth[49::50], atol=1e-9)
    assert np.max(np.abs(np.diff(np.asarray(coarse.end_azimuth)))) > np.pi


def test_follow_stops_when_straightened_and_continues_the_azimuth():
    # Below omega_c the arc decays over 1/|Gamma| ~ 3 tau0 (Gamma = -0.316 / tau0 and
    # chi = 0.810 rad / tau0 from linear stability; the slow test above checks chi
    # against it) while the end keeps circling at the whirl rate.
    _, rod = _whirling_rod()
    y0 = rs.twirling_state(rod, rs.arc(rod, 0.3))
    chunk = 1 / 0.316
    stop = rs.StopRule(straightened=0.01)
    chunks = list(
        rs.follow(
            rod,
            y0,
            duration=40 * chunk,
            chunk_time=chunk,
            saves_per_chunk=4,
            stop=stop,
            rtol=1e-6,
            atol=1e-6,
        )
    )
    assert chunks[-1].stop == "straightened" and len(chunks) < 40
    assert all(c.stop is None for c in chunks[:-1])
    run = rs.collect(iter(chunks))
    assert np.all(np.diff(run.ts) > 0)
    # one azimuth across chunk boundaries: chi stays at the whirl rate throughout
    # (a lost or added turn at a boundary would move it by 2 pi / chunk = 2 rad / tau0)
    late = run.observables.chi[len(run.ts) // 2 :]
    np.testing.assert_allclose(late, 0.810, rtol=0.02)
    assert (
        rs.classify(
            float(run.observables.extension[-1]),
            float(run.observables.end_radius[-1]) / rod.n_bonds,
        )
        == rs.TWIRLING
    )


def test_bad_follow_arguments_are_refused():
    _, rod = _whirling_rod()
    y0 = rs.straight(rod)
    with pytest.raises(ValueError, match="chunk_time must be finite and > 0"):
        next(rs.follow(rod, y0, duration=1.0, chunk_time=0.0))
    with pytest.raises(ValueError, match="folded_chunks must be an integer >= 1"):
        rs.StopRule(folded_chunks=0)
    thermal = rs.Rod(n_bonds=4, bend_modulus=2.0, twist_modulus=2.0, temperature=1.0)
    with pytest.raises(ValueError, match="needs the step dt"):
        next(rs.follow(thermal, rs.straight(thermal), duration=1.0, chunk_time=0.1))


@pytest.mark.slow  # about a minute on two cores
def test_sliding_base_is_recentred_and_returned_in_the_lab():
    # A force along x drags an axially sliding base; each chunk is solved with the base
    # shifted back to x = 0 and the saved states are shifted forward again, so they
    # are the lab trajectory of one uninterrupted solve.
    rod = rs.Rod(
        n_bonds=4,
        bend_modulus=10.0,
        twist_modulus=20.0,
        drive=1.0,
        base="axial",
        external_force=30.0,
        mobility=rs.FreeDraining(),
    )
    y0 = rs.arc(rod, 0.3)
    chunks = list(rs.follow(rod, y0, duration=0.4, chunk_time=0.1, rtol=1e-9, atol=1e-9))
    assert chunks[-1].base_offset > 0.5  # the base has moved by more than half a bead
    whole = rs.solve_deterministic(rod, y0, jnp.linspace(0.0, 0.4, 5), rtol=1e-9, atol=1e-9)
    ends = np.stack([c.ys[-1] for c in chunks])
    np.testing.assert_allclose(ends, whole.ys[1:], atol=1e-6)


def test_a_hook_with_its_end_near_the_axis_turns_with_the_rod():
    # Well above omega_c the overwhirled hook holds its end within 0.02 L of the axis
    # while its middle is far from it: the frame turns once any bead is bent away from
    # the axis (here 0.3 L), not only the end (here 0.01 L); a straight rod stays in the
    # lab.
    rod = rs.Rod(n_bonds=8, bend_modulus=40.0, twist_modulus=80.0, drive=5.0)
    phi = np.linspace(0.0, 1.9 * np.pi, rod.n_beads)
    radius = 1.0 / (2 * np.sin(phi[1] / 2))  # unit bonds
    r = np.stack([radius * np.sin(phi), radius * (1 - np.cos(phi)), 0.05 * np.sin(phi)], 1)
    y = rod.pack(jnp.asarray(r), jnp.zeros(rod.n_bonds))
    assert np.hypot(*r[-1, 1:]) / rod.n_bonds < 0.02 and np.hypot(*r[:, 1:].T).max() > 2.0
    chi = float(rs.crankshaft_frequency(rod, 0.0, y))
    assert np.isfinite(chi) and chi != 0.0
    assert rs.frame_rate(rod, 0.0, y, 0.05) == pytest.approx(chi, rel=1e-12)
    assert rs.frame_rate(rod, 0.0, rs.straight(rod), 0.05) == 0.0
    assert rs.frame_rate(rod, 0.0, y, None) == 0.0
