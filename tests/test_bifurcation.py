import dataclasses
import json
import pathlib

import numpy as np
import pytest

import rodsde as rs

from .helpers import synthetic_diagram


DATA = pathlib.Path(__file__).resolve().parent.parent / "docs" / "studies" / "data"


def _rod(n, omega_ratio=1.0, **kwargs):
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, omega_ratio)
    return rs.Rod.from_reduced(params, **kwargs), params


def test_hopf_direction_is_subcritical_for_a_positive_lyapunov_coefficient():
    d = synthetic_diagram().hopf
    assert d.subcritical and d.as_dict()["subcritical"] is True
    super_ = dataclasses.replace(d, c2=4.0, lyapunov=-0.8)
    assert not super_.subcritical and super_.as_dict()["subcritical"] is False
    row = d.as_dict()
    json.dumps(row)
    assert row["amplitudes"] == [0.005, 0.01] and row["rotation_sign"] == -1


def test_diagram_lists_its_branches_and_points_in_order():
    d = synthetic_diagram()
    assert d.branches == (d.twirling, d.whirling)
    assert [(p.kind, p.branch) for p in d.bifurcations] == [
        ("hopf", "twirling"),
        ("fold", "whirling"),
    ]


def test_bad_input_is_refused_with_one_line():
    rod, _ = _rod(10)
    hopf, fold = synthetic_diagram().bifurcations
    cases = [
        (lambda: rs.bifurcation_diagram(rod, bounds=(1.0, np.nan)), "bounds"),
        (lambda: rs.bifurcation_diagram(rod, bounds=(2.0, 1.0)), "bounds"),
        (lambda: rs.bifurcation_diagram(rod, parameter=rs.TwistRatio()), "bounds"),
        (lambda: rs.hopf_branch(rod, fold, bounds=(1.0, 2.0)), "hopf must be .* kind 'hopf'"),
    ]
    for amplitude in (0.0, 0.1, np.nan):
        cases.append(
            (lambda a=amplitude: rs.hopf_branch(rod, hopf, bounds=(1.0, 2.0), amplitude=a),
             r"amplitude \(R/L\) must be in \(0, 0.1\)")
        )  # fmt: skip
    for call, name in cases:
        with pytest.raises(ValueError, match=name) as err:
            call()
        assert "\n" not in str(err.value)


@pytest.mark.slow  # a diagram, and the root find of critical_frequency
def test_branch_leaves_the_hopf_point_as_its_direction_says():
    # N = 6: the Hopf point is linear stability's critical point; near it the whirling
    # branch has omega - omega_h = c2 (R/L)^2 (1 + O((R/L)^2)) and whirls at s chi_c, and
    # the growth rate's slope there is alpha, so l1 = -alpha c2.
    rod, params = _rod(6)
    d = rs.bifurcation_diagram(rod)
    cp = rs.critical_frequency(rod)
    (hopf,) = d.twirling.hopf_points()
    assert hopf.parameter == pytest.approx(cp.omega_c, rel=1e-8)
    assert d.hopf.parameter == hopf.parameter
    assert d.hopf.chi == pytest.approx(cp.chi_c, rel=1e-8)
    # c2 comes from the first two points (R/L = 0.005, 0.01); the next ones, out to
    # R/L = 0.2 from the Hopf point, follow the law to O((R/L)^2) (at N = 6 the excess
    # is 0.8 (R/L)^2), and chi = s chi_c (1 + O((R/L)^2)) (excess 0.4 (R/L)^2)
    w = d.whirling
    r = w.end_radius / rod.n_bonds
    np.testing.assert_allclose(r[:2], d.hopf.amplitudes, rtol=1e-8)
    near = slice(2, int(np.argmax(r >= 0.2)))  # up to R/L = 0.2 (it comes back later, folded)
    assert near.stop - near.start >= 3
    law = (w.values[near] - hopf.parameter) / (d.hopf.c2 * r[near] ** 2)
    assert np.all(np.abs(law - 1) < 1.5 * r[near] ** 2), (law, r[near])
    onset = w.chi[near] / (d.hopf.rotation_sign * d.hopf.chi)
    assert np.all(np.abs(onset - 1) < r[near] ** 2), (onset, r[near])
    assert d.hopf.lyapunov == pytest.approx(-d.hopf.growth_derivative * d.hopf.c2, rel=1e-12)
    omega = hopf.parameter
    slope = (rs.growth_rate(rod, 1.001 * omega)[0] - rs.growth_rate(rod, 0.999 * omega)[0]) / (
        0.002 * omega
    )
    assert d.hopf.growth_derivative == pytest.approx(slope, rel=1e-3)
    assert d.hopf.subcritical and d.reference == pytest.approx(params.omega_c_theory)


@pytest.mark.slow
def test_diagram_at_n30_agrees_with_the_time_stepped_ladder():
    rod, params = _rod(30)
    d = rs.bifurcation_diagram(rod)
    ref = json.loads((DATA / "hysteresis_zero_temperature.json").read_text())
    oc = ref["omega_c_theory"]
    (hopf,) = d.twirling.hopf_points()
    assert hopf.parameter == pytest.approx(ref["omega_c_linear"], rel=1e-4)
    assert d.hopf.subcritical
    (fold,) = d.whirling.folds()
    # the ladder: overwhirled at 0.76 omega_c, unfolded at 0.72
    assert 0.72 * oc < fold.parameter < 0.76 * oc
    w = d.whirling
    upper = np.arange(len(w)) > fold.index
    order = np.argsort(w.values[upper])
    for level in ref["down"]:
        if level["state"] != "overwhirling" or level["omega_ratio"] not in (1.16, 1.0, 0.8):
            continue
        for name, key in (
            ("chi", "chi"),
            ("base_torque", "torque"),
            ("end_radius", "end_radius_over_length"),
        ):
            values = getattr(w, name)[upper][order]
            if name == "end_radius":
                values = values / 30
            got = np.interp(level["omega"], w.values[upper][order], values)
            assert got == pytest.approx(level[key], rel=0.01)
    # the default `rodsde run` (1.2 omega_c, docs/running.md): chi 53.11, M 9930, R/L 0.09438
    for name, value, factor in (
        ("chi", 53.11, 1),
        ("base_torque", 9930, 1),
        ("end_radius", 0.09438, 30),
    ):
        got = np.interp(1.2 * oc, w.values[upper][order], getattr(w, name)[upper][order])
        assert got / factor == pytest.approx(value, rel=0.01)


@pytest.mark.slow
def test_sliding_base_fold_agrees_with_the_propulsion_study():
    # With the base free to slide along x the frame also moves at V_par; the fold of the
    # overwhirled branch lies in the propulsion study's bracket (folded at 0.70 omega_c,
    # unfolded at 0.69); at omega_c the branch has the time-stepped V_par, chi and M.
    ref = json.loads((DATA / "fig2_propulsion.json").read_text())
    rod, params = _rod(30, base="axial")
    d = rs.bifurcation_diagram(rod)
    oc = params.omega_c_theory
    lo, hi = max(ref["branch_unfolded_at"]), ref["branch_lowest_folded"]
    folds = [f for f in d.whirling.folds() if f.extension < 0]
    assert len(folds) == 1 and lo * oc < folds[0].parameter < hi * oc
    assert folds[0].velocity > 0
    (point,) = [p for p in ref["branch"] if p["omega_ratio"] == 1.0]
    w = d.whirling
    upper = np.arange(len(w)) > folds[0].index
    order = np.argsort(w.values[upper])
    for name, key in (("velocity", "velocity"), ("chi", "chi"), ("base_torque", "torque")):
        got = np.interp(point["omega"], w.values[upper][order], getattr(w, name)[upper][order])
        assert got == pytest.approx(point[key], rel=0.01)
    # the straight rod does not swim
    np.testing.assert_allclose(d.twirling.velocity, 0.0, atol=1e-12)
