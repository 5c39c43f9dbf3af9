"""Fig. 2(b-d) quick mode: thrust of the overwhirling filament on a sliding base."""

import numpy as np
import pytest

from .helpers import load_study


# The quick study takes about 35 s here; the carried sweep it runs is tested by default
# in test_protocol_steady.py.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    module = load_study("fig2_propulsion")
    out = tmp_path_factory.mktemp("fig2_propulsion")
    r = module.run(quick=True, out=str(out))
    r["out"] = out
    return r


def test_files_written(result):
    assert (result["out"] / "fig2_propulsion.json").exists()
    assert (result["out"] / "fig2_propulsion.png").exists()


def test_twirling_does_not_swim(result):
    # Before the initial arc has grown (R/L < 0.05) the rod twirls: the straight state has no
    # thrust by symmetry, and the small whirl gives V ~ R^2. Bound: 1e-3 of the
    # overwhirling speed.
    v_twirl = result["twirling_velocity"]
    v_over = result["overwhirling_velocity"]
    assert abs(v_twirl) < 1e-3 * abs(v_over)


def test_overwhirling_swims(result):
    v, err = result["overwhirling_velocity"], result["overwhirling_velocity_stderr"]
    assert np.isfinite(err)
    assert abs(v) > 1000 * max(err, 1e-12)
    # propulsion along +x, base first; the thrust jumps at the fold
    assert v > 0
    x1 = np.asarray(result["inset"]["x1"])
    t = np.asarray(result["inset"]["t"])
    before = t < result["inset"]["fold_time"] - 0.2 * (t[-1] - result["inset"]["fold_time"])
    assert abs(x1[before][-1] - x1[0]) < 0.05 * abs(x1[-1] - x1[0])


def test_branch_is_bistable_below_omega_c(result):
    folded = [p for p in result["branch"] if p["folded"]]
    # the overwhirling state survives below omega_c (metastable) and swims there
    assert result["branch_lowest_folded"] < 1.0
    assert all(p["velocity"] > 0 for p in folded)
    # and it ends: further down the rod unfolds back to twirling
    assert result["branch_unfolded_at"]


def test_thrust_independent_of_rotation_sense(result):
    for r in result["reversals"]:
        assert r["folded_minus"]
        # the mirror image: same V_par, opposite M, chi and handedness
        assert abs(r["velocity_minus"] / r["velocity_plus"] - 1) < 1e-3
        assert abs(r["torque_minus"] / r["torque_plus"] + 1) < 1e-3
        assert r["chi_minus"] * r["chi_plus"] < 0
        assert r["helicity_minus"] * r["helicity_plus"] < 0


def test_velocity_linear_in_force(result):
    forces = [p for p in result["forces"] if p["folded"]]
    assert len(forces) >= 4
    f = np.array([p["force"] for p in forces])
    v = np.array([p["velocity"] for p in forces])
    fit = result["velocity_fit"]
    assert fit["slope"] < 0  # F_ext works against the propulsion
    # residuals of the straight line below 1 % of the range of V_par
    assert fit["rms_residual"] < 0.01 * (v.max() - v.min())
    assert np.max(np.abs(v - fit["intercept"] - fit["slope"] * f)) < 0.02 * (v.max() - v.min())
    assert fit["stall_force"] > f[f > 0].max() * 0.5


def test_efficiency_parabolic_with_maximum_before_stall(result):
    forces = [p for p in result["forces"] if p["folded"]]
    f = np.array([p["force"] for p in forces])
    eta = np.array([p["efficiency"] for p in forces])
    fit = result["efficiency_fit"]
    omega = forces[0]["omega"]
    model = (fit["a"] * f**2 + fit["b"] * f) / omega**2
    assert fit["a"] < 0 < fit["b"]
    assert np.max(np.abs(eta - model)) < 0.05 * (eta.max() - eta.min())
    assert 0 < fit["force_at_max"] < result["velocity_fit"]["stall_force"]
    # a poor converter: well below 1 %
    assert 0 < fit["eta_max"] < 1e-2
