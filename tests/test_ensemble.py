import jax
import numpy as np
import pytest

import rodsde as rs


def _members(count, steps=40):
    rods = [
        rs.Rod(n_bonds=4, bend_modulus=a, twist_modulus=2 * a, temperature=1.0, drive=2.0)
        for a in (2.0, 3.0, 4.0)[:count]
    ]
    keys = jax.random.split(jax.random.PRNGKey(3), count)
    return [rs.Member(rod, rs.arc(rod, 0.5), key, 1e-3, steps) for rod, key in zip(rods, keys)]


def test_members_do_not_depend_on_slots_or_neighbours():
    members = _members(3)
    together = rs.run_ensemble(members, chunk_steps=20, save_every=5)
    one_slot = rs.run_ensemble(members, chunk_steps=20, save_every=5, slots=1)
    for a, b in zip(together, one_slot):
        np.testing.assert_allclose(a.observables.end_radius, b.observables.end_radius, rtol=1e-12)
        np.testing.assert_allclose(a.observables.end_azimuth, b.observables.end_azimuth, atol=1e-12)
        np.testing.assert_allclose(a.state, b.state, atol=1e-12)
        assert a.steps == 40 and not a.failed and a.fold_frame is None


def test_a_member_is_the_thermal_solve_of_its_rod():
    # two chunks of the ensemble = one solve of the same steps: states, times and the
    # accumulated end azimuth continue across the chunk boundary
    (member,) = _members(1)
    (run,) = rs.run_ensemble([member], chunk_steps=20, save_every=5)
    sol = rs.solve_thermal(
        member.rod,
        member.y0,
        np.float64(0.0),
        40,
        np.float64(member.dt),
        member.key,
        save_every=5,
        solver=rs.LinearlyImplicitEulerMaruyama(),
    )
    np.testing.assert_allclose(run.observables.time, sol.ts, rtol=1e-12)
    np.testing.assert_allclose(run.observables.end_azimuth, sol.end_azimuth, atol=1e-10)
    np.testing.assert_allclose(run.state, sol.ys[-1], atol=1e-12)
    obs = rs.observables(member.rod, sol.ts, sol.ys, sol.end_azimuth)
    np.testing.assert_allclose(run.observables.base_torque, obs.base_torque, rtol=1e-10)
    np.testing.assert_allclose(run.observables.chi, obs.chi, rtol=1e-8, atol=1e-8)


def test_fold_stop_finds_the_first_smoothed_crossing():
    stop = rs.FoldStop(window=3, after_steps=10)
    extension = np.array([0.9, 0.8, 0.1, -0.5, -0.6, -0.7, 0.2])
    # running means: 0.9, 0.85, 0.6, 0.133, -0.333 -> the fold is seen at frame 4
    assert stop.fold_frame(extension) == 4
    assert stop.fold_frame(np.ones(5)) is None


def test_bad_ensembles_are_refused():
    members = _members(2)
    with pytest.raises(ValueError, match="save_every must be an integer >= 1 dividing"):
        rs.run_ensemble(members, chunk_steps=20, save_every=3)
    with pytest.raises(ValueError, match="must be a positive multiple of chunk_steps"):
        rs.run_ensemble(members, chunk_steps=30, save_every=5)
    cold = rs.Rod(n_bonds=4, bend_modulus=2.0, twist_modulus=2.0)
    with pytest.raises(ValueError, match="must be thermal"):
        rs.run_ensemble(
            [rs.Member(cold, rs.straight(cold), jax.random.PRNGKey(0), 1e-3, 20)],
            chunk_steps=20,
            save_every=5,
        )
    with pytest.raises(ValueError, match="window must be an integer >= 1"):
        rs.FoldStop(window=0)
