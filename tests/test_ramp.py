"""The fold on a stepwise ramp and its statistics, on synthetic series."""

import dataclasses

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
