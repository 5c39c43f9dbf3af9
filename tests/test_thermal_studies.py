"""Quick modes of the thermal studies, Fig. 1(e) and 1(f), asserting the physics each shows.

Both runs have fixed seeds, so they are deterministic on a given platform; the
tolerances below are set by the physics (how large the effect is against the spread
between seeds), not by run-to-run noise.
"""

import dataclasses

import numpy as np
import pytest

import rodsde as rs

from .helpers import load_study


@pytest.mark.slow  # one to three minutes on two cores
def test_fig1e_thermal_hysteresis_quick(tmp_path):
    # N = 10, L_p/L = 1e3, two seeds; omega up 0.9 ... 1.5, then down to 0.7 omega_c.
    r = load_study("fig1e_thermal_hysteresis").run(quick=True, out=str(tmp_path))
    assert not r["failed_seeds"]
    levels = {(x["branch"], x["omega_ratio"]): x["seeds"] for x in r["levels"]}
    states = {k: {s["state"] for s in v} for k, v in levels.items()}
    # the up-sweep starts twirling and ends overwhirled, and the down-sweep ends twirling
    # again: the loop closes, so overwhirling below the up-sweep's transition is
    # metastability, not a rod that cannot unfold
    assert states[("up", 0.9)] == {"twirling"}
    assert states[("up", 1.5)] == {"overwhirling"}
    assert states[("down", 0.7)] == {"twirling"}
    # hysteresis: at some omega every seed's down-sweep is overwhirled where every
    # seed's up-sweep was still twirling
    both = r["loop"]["hysteresis_levels"]
    assert both
    for w in both:
        up, down = levels[("up", w)], levels[("down", w)]
        # the branches differ in the observables themselves, not only in the label:
        # chi jumps up (the whirl of the folded rod is ~10x faster) and the base torque
        # drops (by about 20 % at N = 10); factor 3 and 5 % leave room for thermal scatter
        assert min(s["chi"] for s in down) > 3 * max(s["chi"] for s in up)
        assert max(s["base_torque"] for s in down) < 0.95 * min(s["base_torque"] for s in up)
    assert r["dt_over_max_stable_step"] > 10  # far beyond the explicit scheme's limit
    assert (tmp_path / "fig1e_thermal_hysteresis.png").exists()


@pytest.mark.slow  # one to three minutes on two cores
def test_fig1f_transition_frequency_quick(tmp_path):
    # N = 10: four seeds at L_p/L = 10 and two at 1e3, omega raised by omega_c/100 per
    # hold of 300 steps (about four bending relaxation times).
    r = load_study("fig1f_transition_frequency").run(quick=True, out=str(tmp_path))
    stats = {s["persistence_ratio"]: s for s in r["statistics"]}
    flexible, stiff = stats[10.0], stats[1000.0]
    for s in (flexible, stiff):
        # every ramp started below its transition and every rod folded
        assert s["censored"] == 0 and s["folded_at_start"] == 0
    assert not any(j["failed"] for j in r["jobs"])
    # omega* of the flexible rod lies below the T = 0 threshold of the same bead model
    # (1.09 x eq. 6 at N = 10) by more than two standard errors of the seed mean
    mean, sem = flexible["omega_star_ratio_mean"], flexible["omega_star_ratio_sem"]
    assert mean + 2 * sem < r["model_omega_c_ratio"]
    # the lowering is thermal: with the same hold, the stiff rod (thermal bend angles
    # ten times smaller) goes over only above the T = 0 threshold, delayed by the finite
    # hold, and above every flexible seed
    assert stiff["omega_star_ratio_mean"] > r["model_omega_c_ratio"]
    assert min(stiff["omega_star_ratio_values"]) > max(flexible["omega_star_ratio_values"])
    # after the fold the rods stay mostly overwhirled: L_p/L = 10 is above the washed-out
    # range (the study's `washed_out`: the folded rods unfold again more than half of the
    # time). A single flexible seed may unfold for a while (0.11 of the frames on
    # average here, depending on the rounding of the compiled step), so the bound is
    # the study's own.
    assert flexible["unfolded_after_mean"] < 0.5
    assert all(
        np.isfinite(v["dt_over_limit"]) and v["dt_over_limit"] > 10
        for v in r["step_limits"].values()
    )
    assert (tmp_path / "fig1f_transition_frequency.png").exists()


def test_fig1f_refuses_an_unstable_explicit_step():
    # the explicit comparison runs at dt / refine; too small a refine is refused before
    # anything is integrated, naming the limit
    study = load_study("fig1f_transition_frequency")
    quick = study.preset("quick")
    with pytest.raises(ValueError, match="above the explicit stability limit"):
        study.step_limits(dataclasses.replace(quick, explicit=True, refine=2))
    with pytest.raises(ValueError, match="refine must be an integer >= 1"):
        study.refine_for(dataclasses.replace(quick, refine=0), 10.0)
    ok = study.step_limits(dataclasses.replace(quick, explicit=True, refine=80))
    assert all(v["dt_over_limit"] < 1 for v in ok.values())


def test_fig1f_displacement_cap_refines_only_the_flexible_rods():
    # N = 10: dt = 0.8/omega_c is 0.030 tau0 at L_p/L = 10 (a thermal displacement
    # sqrt(2 dt) = 0.24 a) and 3.0e-4 at 1e3 (0.024 a); a 0.1 a cap refines the first by
    # 6 and not the second
    study = load_study("fig1f_transition_frequency")
    capped = dataclasses.replace(study.preset("quick"), max_displacement=0.1)
    assert study.refine_for(capped, 10.0) == 6
    assert study.refine_for(capped, 1000.0) == 1
    limits = study.step_limits(capped)
    assert all(v["displacement"] <= 0.1 for v in limits.values())
    assert limits["10"]["refine"] == 6


@pytest.mark.slow  # one compilation at N = 10, ~20 s
def test_fig1f_runs_its_holds_together_each_into_its_store(tmp_path):
    # Two stiff ramps of two levels, with holds of 100 and 200 steps: one sweep per hold,
    # run together, the jobs returned in the config's order.
    study = load_study("fig1f_transition_frequency")
    jobs = study._jobs(10, 2, [(1000.0, 1.12)], 1, 100)
    jobs += study._jobs(10, 2, [(1000.0, 1.12)], 1, 200, first_seed=5)
    config = study.Config(jobs, 10, chunk_steps=100, save_every=5, slots=1, levels=2,
                          after_steps=100, compute_omega_c=False)  # fmt: skip
    done = study.run_jobs(config, str(tmp_path), quick=True)
    assert [d["hold_steps"] for d in done] == [100, 200]
    assert [d["seed"] for d in done] == [0, 5]
    for hold in (100, 200):
        store = tmp_path / f"fig1f_transition_frequency_hold{hold}.zarr"
        assert (rs.open_sweep(store).status == 1).all()
