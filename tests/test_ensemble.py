import jax
import numpy as np
import pytest

import rodsde as rs


SOLVER = rs.GeometricEulerMaruyama()  # cheap to compile; dt is 1/10 of its limit here


def _members(steps=(40, 40, 20)):
    rods = [
        rs.Rod(n_bonds=4, bend_modulus=a, twist_modulus=2 * a, temperature=1.0, drive=2.0)
        for a in (2.0, 3.0, 4.0)[: len(steps)]
    ]
    keys = jax.random.split(jax.random.PRNGKey(3), len(rods))
    return [
        rs.Member(rod, rs.arc(rod, 0.5), key, 1e-3, n) for rod, key, n in zip(rods, keys, steps)
    ]


@pytest.mark.slow
def test_members_are_their_own_thermal_solves():
    # Three members in two slots: the third starts in the slot the first one to finish
    # frees. Each member, over two chunks, is the thermal solve of its own rod and key:
    # states, times and the accumulated end azimuth continue across chunks and slots,
    # whatever runs beside them.
    members = _members()
    runs = rs.run_ensemble(members, chunk_steps=20, save_every=5, slots=2, solver=SOLVER)
    for member, run in zip(members, runs):
        sol = rs.solve_thermal(
            member.rod,
            member.y0,
            np.float64(0.0),
            40,
            np.float64(member.dt),
            member.key,
            save_every=5,
            solver=SOLVER,
        )
        frames = member.steps // 5
        assert run.steps == member.steps and not run.failed and run.fold_frame is None
        np.testing.assert_allclose(run.observables.time, sol.ts[:frames], rtol=1e-12)
        np.testing.assert_allclose(
            run.observables.end_azimuth, sol.end_azimuth[:frames], atol=1e-10
        )
        np.testing.assert_allclose(run.state, sol.ys[frames - 1], atol=1e-12)
        obs = rs.observables(member.rod, sol.ts, sol.ys, sol.end_azimuth)
        np.testing.assert_allclose(
            run.observables.base_torque, obs.base_torque[:frames], rtol=1e-10
        )


def test_fold_stop_finds_the_first_smoothed_crossing():
    stop = rs.FoldStop(window=3, after_steps=10)
    extension = np.array([0.9, 0.8, 0.1, -0.5, -0.6, -0.7, 0.2])
    # running means: 0.9, 0.85, 0.6, 0.133, -0.333 -> the fold is seen at frame 4
    assert stop.fold_frame(extension) == 4
    assert stop.fold_frame(np.ones(5)) is None


def test_bad_ensembles_are_refused():
    members = _members((40, 40))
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
