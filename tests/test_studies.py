"""The studies' quick modes, asserting the physics each one shows."""

import numpy as np
import pytest

from .helpers import load_study


@pytest.mark.slow  # one to three minutes on two cores
def test_fig1_time_evolution_quick(tmp_path):
    s = load_study("fig1_time_evolution").run(quick=True, out=str(tmp_path))
    # exponential growth, then the fold: the end swings back towards the base, the
    # crankshaft frequency jumps up and the base torque drops below its twirling value
    assert s["growth_rate"] > 0
    # the nonlinear run's exponential phase is the linear instability: same Gamma, chi
    assert abs(s["growth_rate"] / s["growth_rate_linear"] - 1) < 0.02
    assert abs(s["chi_during_growth"] / s["chi_linear"] - 1) < 0.02
    assert s["max_end_radius_over_length"] > 0.3
    assert s["extension_final"] < 0.5 and s["state"] == "overwhirling"
    assert s["chi_final"] > 3 * s["chi_during_growth"]
    assert s["torque_final"] < 0.99 * s["torque_twirling"]
    assert (tmp_path / "fig1_time_evolution.png").exists()


@pytest.mark.slow  # about a minute on two cores
def test_omega_c_convergence_quick(tmp_path):
    s = load_study("omega_c_convergence").run(quick=True, out=str(tmp_path))
    rows = s["rows"]
    for hydro in (True, False):
        ratios = [r["ratio"] for r in rows if r["hydrodynamics"] == hydro]
        assert ratios and all(np.isfinite(ratios))
    # with hydrodynamics the bead model approaches eq. (6) as N grows
    hydro = [r["ratio"] for r in rows if r["hydrodynamics"]]
    assert abs(hydro[-1] - 1) < abs(hydro[0] - 1)
    # the overwhirled state at 1.2 omega_c: a stable relative equilibrium at N = 10
    # (from the diagram) and at N = 14 (resampled from N = 10), whose chi / omega_c falls
    # with N; its fold lies below the Hopf point (a bistable window)
    w10, w14 = s["overwhirled"]
    assert w10["stable"] and w14["stable"] and max(w10["residual"], w14["residual"]) < 1e-8
    assert w14["chi_over_omega_c"] < w10["chi_over_omega_c"]
    assert w10["fold_refined"] and 0.5 < w10["omega_fold_over_omega_c"] < hydro[-1]
    assert (tmp_path / "omega_c_convergence.png").exists()


def test_fig2a_growth_rate_quick(tmp_path):
    (rod,) = load_study("fig2a_growth_rate").run(quick=True, out=str(tmp_path))["rods"]
    for run in rod["runs"]:
        # the exponential phase of the nonlinear run is the linear instability
        assert run["fit_points"] >= 10
        assert abs(run["gamma"] / run["gamma_linear"] - 1) < 0.03
        assert abs(run["chi"] / run["chi_linear"] - 1) < 0.03
    # Gamma/chi grows linearly with eps near onset (the paper's Gamma/chi ~ eps)
    eps = np.asarray(rod["curve_eps"])
    ratio = np.asarray(rod["curve_gamma_over_chi"])
    small = eps < 0.05
    slope, intercept = np.polyfit(eps[small], ratio[small], 1)
    assert slope > 0 and abs(intercept) < 0.02 * slope * 0.05


def test_fig1g_stability_diagram_quick(tmp_path):
    s = load_study("fig1g_stability_diagram").run(quick=True, out=str(tmp_path))
    labels = s["labels"]  # [omega][alpha]: omega = (0.985, 1.015) omega_c, alpha = (0.1, 2.9)
    assert all(r["decided"] for r in s["runs"])
    # a nearly straight rod returns to twirling 1.5 % below the linear-stability
    # omega_c and overwhirls 1.5 % above it: the separatrix ends within 1.5 % of omega_c
    assert labels[0][0] == "twirling" and labels[1][0] == "overwhirling"
    assert abs(s["separatrix_end_over_linear"] - 1) < 0.015
    # below omega_c a strongly bent rod still overwhirls: the transition is subcritical
    assert labels[0][1] == "overwhirling"
    assert (tmp_path / "fig1g_stability_diagram.png").exists()


@pytest.mark.slow  # one to three minutes on two cores
def test_hysteresis_zero_temperature_quick(tmp_path):
    s = load_study("hysteresis_zero_temperature").run(quick=True, out=str(tmp_path))
    up = {lv["omega_ratio"]: lv for lv in s["up"]}
    down = {lv["omega_ratio"]: lv for lv in s["down"]}
    low, high = min(up), max(up)
    assert low < s["omega_c_linear"] / s["omega_c_theory"] < high
    # below omega_c: twirling on the way up, overwhirled on the way down (coexistence)
    assert up[low]["state"] == "twirling" and down[low]["state"] == "overwhirling"
    # the twirling torque is the rotational drag N omega / mu_r; overwhirling lowers it
    assert abs(up[low]["torque"] / (s["n_bonds"] * up[low]["omega"] / 3.0) - 1) < 1e-3
    assert down[low]["torque"] < 0.95 * up[low]["torque"]
    assert down[low]["chi"] > 10 * s["chi_c"]
    # above omega_c no small-amplitude whirl saturates the growth: d(log R)/dt stays at
    # the linear rate (within 5 %; a supercritical branch would take it to zero) while
    # R/L grows from 2 % to 30 %, and the rod folds
    g = s["growth"]
    assert g["rate_min_while_small"] > 0.95 * g["gamma_linear"]
    assert g["max_end_radius_over_length"] > 0.3
    assert g["final_extension"] < 0.5
