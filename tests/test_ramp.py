"""The fold on a stepwise ramp and its statistics, on synthetic series."""

import dataclasses

import jax
import numpy as np
import pytest

import rodsde as rs


OMEGA_C, HOLD, N = 2.0, 1.0, 10


def ramp(fold_at=None, unfold_at=None):
    # four holds of ten frames, omega up by omega_c / 100 per hold; the extension drops
    # from 1 to -0.5 at `fold_at` (and comes back at `unfold_at`)
    t = np.arange(1, 41) * 0.1
    level = np.floor(t / HOLD + 1e-9)
    ext = np.ones_like(t)
    if fold_at is not None:
        ext[t >= fold_at] = -0.5
    if unfold_at is not None:
        ext[t >= unfold_at] = 1.0
    fields = {f.name: np.zeros_like(t) for f in dataclasses.fields(rs.Observables)}
    fields.update(time=t, omega=OMEGA_C * (0.9 + 0.01 * level), extension=ext)
    fields.update(end_radius=0.5 * N * (1 - ext), chi=level + 1.0, base_torque=10 * level)
    fields["twist_density"] = np.zeros((len(t), N - 1))
    return rs.Observables(**fields)


def test_levels_average_the_second_half_of_each_hold():
    levels = rs.ramp_levels(ramp(), HOLD, OMEGA_C, N)
    # frames 0.1 ... 0.9 of the first hold (1.0 belongs to the second); the second halves
    assert len(levels) == 4
    assert [lv["omega_ratio"] for lv in levels] == pytest.approx([0.9, 0.91, 0.92, 0.93])
    assert [lv["chi"] for lv in levels] == pytest.approx([1.0, 2.0, 3.0, 4.0])
    assert [lv["base_torque"] for lv in levels] == pytest.approx([0.0, 10.0, 20.0, 30.0])
    assert all(lv["extension"] == 1.0 and lv["end_radius_over_length"] == 0 for lv in levels)


def test_transition_at_the_fold():
    stop = rs.FoldStop(window=1)
    tr = rs.ramp_transition(ramp(fold_at=2.35), HOLD, OMEGA_C, stop)
    assert tr["omega_star_ratio"] == pytest.approx(0.92)
    assert tr["fold_time"] == pytest.approx(2.4)
    assert not tr["folded_at_start"] and tr["unfolded_after"] == 0.0
    back = rs.ramp_transition(ramp(fold_at=0.55, unfold_at=2.05), HOLD, OMEGA_C, stop)
    assert back["folded_at_start"]
    assert back["unfolded_after"] == pytest.approx(20 / 35)
    never = rs.ramp_transition(ramp(), HOLD, OMEGA_C, stop)
    assert never == dict(
        omega_star_ratio=None, folded_at_start=False, fold_time=None, unfolded_after=None
    )


def test_transition_statistics_over_seeds():
    stop = rs.FoldStop(window=1)
    seeds = [rs.ramp_transition(ramp(fold_at=f), HOLD, OMEGA_C, stop) for f in (1.5, 2.5, None)]
    s = rs.transition_statistics(seeds)
    assert s["seeds"] == 3 and s["censored"] == 1 and s["folded_at_start"] == 0
    w = np.array([0.91, 0.92])
    assert s["omega_star_ratio_values"] == pytest.approx(w)
    assert s["omega_star_ratio_mean"] == pytest.approx(w.mean())
    assert s["omega_star_ratio_std"] == pytest.approx(w.std(ddof=1))
    assert s["omega_star_ratio_sem"] == pytest.approx(w.std(ddof=1) / np.sqrt(2))
    assert s["unfolded_after_mean"] == 0.0
    one = rs.transition_statistics(seeds[:1])
    assert one["omega_star_ratio_std"] is None and one["omega_star_ratio_sem"] is None
    none = rs.transition_statistics(seeds[2:])
    assert none["omega_star_ratio_mean"] is None and none["unfolded_after_mean"] is None


def test_ramp_drives_its_levels():
    # levels start + k step (in omega_c of eq. 6), each held hold_steps steps of
    # dt = dt_omega / omega_c
    ramp = rs.Ramp.linear(10, 100.0, 0.9, 0.05, 4, 30, seed=3, dt_omega=0.5)
    omega_c = rs.critical_frequency_theory(10, 100.0)
    assert ramp.omega_ratios == pytest.approx((0.9, 0.95, 1.0, 1.05), rel=1e-15)
    assert ramp.dt == pytest.approx(0.5 / omega_c, rel=1e-15)
    assert ramp.hold == pytest.approx(30 * ramp.dt, rel=1e-15)
    rod = ramp.rod()
    assert float(rod.temperature) == 1.0
    for k, ratio in enumerate(ramp.omega_ratios):
        assert float(rod.drive((k + 0.5) * ramp.hold)) == pytest.approx(ratio * omega_c, 1e-15)
    member = ramp.member(substeps=3)
    assert member.steps == 4 * 30 * 3 and member.dt == pytest.approx(ramp.dt / 3, rel=1e-15)
    np.testing.assert_array_equal(member.key, jax.random.PRNGKey(3))


@pytest.mark.slow  # one to three minutes on two cores
def test_run_ramps_is_each_ramp_on_its_own():
    # A ramp's run does not depend on the other ramps, on their substeps or on the
    # slots: the same as the ensemble of that ramp alone. With substeps m its holds,
    # chunks and saved frames are the same in time (explicit steps, small enough to be
    # stable: dt_omega = 1e-3).
    ramps = [rs.Ramp.linear(4, 1e3, 0.9, 0.1, 2, 20, seed=s, dt_omega=1e-3) for s in (0, 1, 2)]
    solver = rs.GeometricEulerMaruyama()
    runs = rs.run_ramps(
        ramps, chunk_steps=10, save_every=2, substeps=[1, 2, 1], solver=solver, slots=1,
        stop=rs.FoldStop(window=2),
    )  # fmt: skip
    assert [r.ramp for r in runs] == ramps and [r.substeps for r in runs] == [1, 2, 1]
    (alone,) = rs.run_ensemble([ramps[2].member()], chunk_steps=10, save_every=2, solver=solver)
    for name in ("time", "extension", "chi", "base_torque"):
        np.testing.assert_array_equal(
            getattr(runs[2].run.observables, name), getattr(alone.observables, name)
        )
    fine = runs[1].run.observables
    np.testing.assert_allclose(fine.time, runs[0].run.observables.time, rtol=1e-12)
    assert len(fine) == 2 * 20 // 2 and runs[1].run.steps == 2 * 2 * 20
    summary = runs[0].summary()
    assert summary["omega_star_ratio"] is None and not summary["failed"]
    assert [lv["omega_ratio"] for lv in summary["levels"]] == pytest.approx([0.9, 1.0])
    unstopped = rs.RampRun(ramps[0], runs[0].run, 1, None)
    assert "omega_star_ratio" not in unstopped.summary()
    with pytest.raises(ValueError, match="FoldStop"):
        unstopped.transition()
    with pytest.raises(ValueError, match="substeps"):
        rs.run_ramps(ramps, chunk_steps=10, save_every=5, substeps=[1, 0, 1])


def test_ramp_statistics_group_the_seeds_of_each_ramp():
    stop = rs.FoldStop(window=1)
    summaries = []
    for ratio, hold, folds in ((100.0, 30, (1.5, 2.5)), (10.0, 30, (0.5, 1.5, None))):
        for f in folds:
            tr = rs.ramp_transition(ramp(fold_at=f), HOLD, OMEGA_C, stop)
            summaries.append(dict(persistence_ratio=ratio, hold_steps=hold, hold_time=HOLD, **tr))
    rows = rs.ramp_statistics(summaries)
    assert [(r["persistence_ratio"], r["hold_steps"]) for r in rows] == [(10.0, 30), (100.0, 30)]
    assert rows[0] == dict(
        persistence_ratio=10.0,
        hold_steps=30,
        hold_time=HOLD,
        **rs.transition_statistics(summaries[2:]),
    )
    assert rows[1]["seeds"] == 2 and rows[0]["censored"] == 1


def _loop_run(chi):
    # ten frames per level of a ramp 0.9, 1.1 (up), 0.9, 0.8 (down): twirling in the first
    # level, folded from 1.1 through the down-sweep's 0.9, straight again at 0.8
    ramp = rs.Ramp(N, 100.0, (0.9, 1.1, 0.9, 0.8), 30)
    t = ramp.hold * np.arange(1, 41) / 10
    ext = np.where((t > 1.0 * ramp.hold) & (t <= 3.0 * ramp.hold), -0.5, 1.0)
    fields = {f.name: np.zeros_like(t) for f in dataclasses.fields(rs.Observables)}
    fields.update(time=t, extension=ext, end_radius=0.5 * N * (1 - ext), chi=chi * (1 - ext))
    fields.update(base_torque=np.full_like(t, 30.0), twist_density=np.zeros((len(t), N - 1)))
    run = rs.MemberRun(rs.Observables(**fields), None, 0, None, False)
    return ramp, run


def test_hysteresis_loop_of_two_seeds():
    ramp, a = _loop_run(chi=1.0)
    _, b = _loop_run(chi=3.0)
    rows = rs.hysteresis_levels([a, b], ramp, 2)
    assert [(r["branch"], r["omega_ratio"]) for r in rows] == [
        ("up", 0.9), ("up", 1.1), ("down", 0.9), ("down", 0.8)
    ]  # fmt: skip
    states = [[s["state"] for s in r["seeds"]] for r in rows]
    assert states == [
        ["twirling"] * 2,
        ["overwhirling"] * 2,
        ["overwhirling"] * 2,
        ["twirling"] * 2,
    ]
    assert rows[1]["seeds"][0]["chi"] == pytest.approx(1.5) and rows[0]["seeds"][1]["chi"] == 0
    omega = 1.1 * rs.critical_frequency_theory(N, 100.0)
    assert rows[1]["torque_twirling"] == pytest.approx(N * omega / 3.0, rel=1e-14)
    loop = rs.hysteresis_loop([a, b], ramp, 2, rows, window=1)
    # coexistence at 0.9: twirling on the way up, overwhirled on the way down
    assert loop["hysteresis_levels"] == [0.9]
    assert loop["seeds"][0] == dict(
        fold_level=1.1, fold_branch="up", unfold_level=0.8, width=pytest.approx(0.3)
    )
    up = rs.hysteresis_branches(rows)["up"]
    assert up["chi"] == pytest.approx([0.0, 3.0]) and up["chi_sem"] == pytest.approx([0.0, 1.5])
    assert up["torque_ratio"][1] == pytest.approx(30.0 / rows[1]["torque_twirling"])
