import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


N = 10


def _rod(n=N, omega_ratio=1.0, **kwargs):
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, omega_ratio)
    return rs.Rod.from_reduced(params, **kwargs), params


@pytest.fixture(scope="module")
def diagram():
    rod, params = _rod()
    oc = params.omega_c_theory
    return rod, rs.bifurcation_diagram(rod, bounds=(0.7 * oc, 1.25 * oc))


def _point(branch, i):
    """The rod and state of point `i` of a whirling `branch` in omega."""
    rod, _ = _rod()
    rod = rs.DriveFrequency().set(rod, branch.values[i])
    return rod, branch.ys[i], branch.chi[i]


def _stable_point_near(branch, omega):
    stable = np.flatnonzero(branch.stable)
    return stable[np.argmin(np.abs(branch.values[stable] - omega))]


def _rotating_drift(rod, y, chi):
    r, _ = rod.unpack(y)
    frame = jnp.stack([jnp.zeros_like(r[:, 0]), -r[:, 2], r[:, 1]], -1)
    v = rod.drift(0.0, y)
    return v.at[: 3 * rod.n_beads].add(-chi * frame.reshape(-1))


# rodsde.critical_frequency of the N = 10 rod (L_p/L = 1e3, C/A = 2, Rotne-Prager), to
# keep its root find (a compilation of its own) out of the quick tests; the slow test
# below recomputes it.
OMEGA_C_10 = 2916.9750736990413
CHI_C_10 = 46.48541744672704


def test_hopf_point_is_the_critical_frequency(diagram):
    _, d = diagram
    (hopf,) = d.twirling.hopf_points()
    assert hopf.refined
    assert hopf.parameter == pytest.approx(OMEGA_C_10, rel=1e-4)
    # a complex pair crosses, with imaginary part the whirl frequency at onset
    assert abs(hopf.eigenvalue.real) < 1e-8 * CHI_C_10
    assert hopf.eigenvalue.imag == pytest.approx(CHI_C_10, rel=1e-4)
    assert d.hopf.chi == pytest.approx(CHI_C_10, rel=1e-4)
    # twirling is stable below the Hopf point and unstable above it
    below = d.twirling.values < hopf.parameter
    assert np.all(d.twirling.stable[below]) and not np.any(d.twirling.stable[~below])


@pytest.mark.slow
def test_hopf_point_agrees_with_linear_stability(diagram):
    rod, d = diagram
    cp = rs.critical_frequency(rod)
    assert cp.omega_c == pytest.approx(OMEGA_C_10, rel=1e-9)
    (hopf,) = d.twirling.hopf_points()
    assert hopf.parameter == pytest.approx(cp.omega_c, rel=1e-8)
    assert hopf.eigenvalue.imag == pytest.approx(cp.chi_c, rel=1e-8)
    # the growth rate's slope there is the one the direction of the branch uses
    omega = hopf.parameter
    slope = (rs.growth_rate(rod, 1.001 * omega)[0] - rs.growth_rate(rod, 0.999 * omega)[0]) / (
        0.002 * omega
    )
    assert d.hopf.growth_derivative == pytest.approx(slope, rel=1e-3)


def test_twirling_branch_torque_is_the_analytic_torque(diagram):
    rod, d = diagram
    tw = d.twirling
    expected = [float(rs.twirling_torque(rod, w)) for w in tw.values]
    np.testing.assert_allclose(tw.base_torque, expected, rtol=1e-9)
    np.testing.assert_allclose(tw.end_radius, 0.0, atol=1e-12)
    np.testing.assert_allclose(tw.chi, 0.0)


def test_whirling_branch_is_subcritical_and_turns_at_a_fold(diagram):
    _, d = diagram
    w, hopf = d.whirling, d.hopf
    # it leaves the Hopf point towards lower omega: subcritical, l1 > 0
    assert hopf.c2 < 0 and hopf.lyapunov > 0 and hopf.subcritical
    assert hopf.growth_derivative > 0
    assert w.values[1] < w.values[0] < hopf.parameter
    (fold,) = w.folds()
    assert fold.refined
    assert fold.parameter < 0.8 * hopf.parameter
    # one real unstable eigenvalue from the Hopf point to the fold, none after it
    before = np.arange(len(w)) <= fold.index
    assert not np.any(w.stable[before]) and np.all(w.stable[~before])
    real = np.abs(w.eigenvalues[before, 0].imag) == 0
    assert np.all(real)
    assert np.all(w.eigenvalues[before, 1].real < 0)
    # the branch ends overwhirled above the Hopf point: the end is folded back
    assert w.stop == "bounds" and w.values[-1] > hopf.parameter
    assert w.extension[-1] < 0 and w.extension[0] > 0.99
    # the whirl turns the same way along the whole branch, faster as it folds
    assert np.all(w.chi * hopf.rotation_sign > 0)
    assert np.all(np.diff(w.chi[~before]) > 0)


def test_fold_eigenvalue_is_real_and_zero(diagram):
    _, d = diagram
    (fold,) = d.whirling.folds()
    assert fold.eigenvalue.imag == 0
    assert abs(fold.eigenvalue) < 1e-6 * abs(fold.chi)
    # on each side the eigenvalue has opposite signs
    w = d.whirling
    assert w.eigenvalues[fold.index, 0].real > 0 > w.eigenvalues[fold.index + 1, 0].real
    lo, hi = sorted(fold.bracket)
    assert fold.parameter <= lo + 1e-9 * lo


def test_relative_equilibrium_from_a_perturbed_state(diagram, getkey):
    _, d = diagram
    w = d.whirling
    i = _stable_point_near(w, 1.2 * 2670.0)
    rod, y, chi = _point(w, i)
    noisy = y + 1e-4 * np.asarray(jax.random.normal(getkey(), y.shape))
    noisy[:6] = y[:6]  # the clamped beads
    re = rs.relative_equilibrium(rod, noisy, chi * 1.01)
    assert re.chi == pytest.approx(chi, rel=1e-8)
    assert re.residual < 1e-8 * float(rod.drive(0.0))
    assert re.stable
    # the drift seen from the frame turning at chi vanishes: nothing moves there
    drift = jax.jit(_rotating_drift)(rod, jnp.asarray(re.y), re.chi)
    assert float(jnp.max(jnp.abs(drift))) < 1e-7 * float(rod.drive(0.0))
    np.testing.assert_allclose(re.base_torque, w.base_torque[i], rtol=1e-8)
    # the spectrum without the symmetry zero, as the branch has it
    np.testing.assert_allclose(re.eigenvalues[:4], w.eigenvalues[i, :4], rtol=1e-6)
    assert np.min(np.abs(re.eigenvalues)) > 1.0
    ev = rs.co_rotating_spectrum(rod, re.y, re.chi)
    np.testing.assert_allclose(ev[:4], re.eigenvalues[:4], rtol=1e-8)


def test_continuation_is_reversible(diagram):
    # Down the overwhirled branch for a few steps, then back up from the last point:
    # the way back passes through the same states (Newton at each parameter value of the
    # way down, started from the nearest point of the way back, lands on the same state).
    _, d = diagram
    w = d.whirling
    i = _stable_point_near(w, 1.2 * 2670.0)
    rod, y, chi = _point(w, i)
    bounds = (0.7 * 2670.0, 1.25 * 2670.0)
    down = rs.continuation(rod, y, chi0=chi, bounds=bounds, direction=-1, max_points=6)
    assert np.all(np.diff(down.values) < 0)
    rod_end = rs.DriveFrequency().set(rod, down.values[-1])
    up = rs.continuation(
        rod_end, down.ys[-1], chi0=down.chi[-1], bounds=bounds, direction=1, max_points=8
    )
    assert up.values[-1] > down.values[0] and np.all(np.diff(up.values) > 0)
    for k in range(len(down)):
        j = np.argmin(np.abs(up.values - down.values[k]))
        at = rs.DriveFrequency().set(rod, down.values[k])
        re = rs.relative_equilibrium(at, up.ys[j], up.chi[j])
        assert re.chi == pytest.approx(down.chi[k], rel=1e-9)
        np.testing.assert_allclose(re.y, down.ys[k], atol=1e-8 * N)


def test_branch_stops_at_its_first_fold(diagram):
    # Down the overwhirled branch from 1.2 omega_c with stop_on=("fold",): it ends just
    # past the fold of the whole diagram's whirling branch, found again to 1e-7.
    _, d = diagram
    (fold,) = d.whirling.folds()
    rod, y, chi = _point(d.whirling, _stable_point_near(d.whirling, 1.2 * 2670.0))
    bounds = (0.5 * 2670.0, 1.25 * 2670.0)
    down = rs.continuation(rod, y, chi0=chi, bounds=bounds, direction=-1, stop_on=("fold",))
    assert down.stop == "fold"
    (again,) = down.folds()
    assert again.refined and again.parameter == pytest.approx(fold.parameter, rel=1e-7)
    assert again.chi == pytest.approx(fold.chi, rel=1e-5)
    # every point but the last is on the stable side of the fold
    assert np.all(down.stable[:-1]) and not down.stable[-1]


def test_bad_input_is_refused_with_one_line():
    rod, params = _rod()
    y = np.asarray(rs.twirling_state(rod))
    cases = [
        (lambda: rs.continuation(rod, y, bounds=(2.0, 1.0)), "bounds"),
        (lambda: rs.continuation(rod, y, bounds=(0.0, np.inf)), "bounds"),
        (lambda: rs.continuation(rod, y, bounds=(1.0, 2.0)), "within bounds"),
        (lambda: rs.continuation(rod, y, bounds=(0.0, 1e4), direction=2), "direction"),
        (lambda: rs.continuation(rod, y, bounds=(0.0, 1e4), step=-1.0), "step"),
        (lambda: rs.continuation(rod, y, bounds=(0.0, 1e4), max_points=1), "max_points"),
        (lambda: rs.continuation(rod, y[:-1], bounds=(0.0, 1e4)), "y0"),
        (lambda: rs.continuation(_rod(base="free")[0], y, bounds=(0.0, 1e4)), "base"),
        (
            lambda: rs.continuation(_rod(frame=rs.LabFrame())[0], y, bounds=(0.0, 1e4)),
            "frame",
        ),
        (
            lambda: rs.continuation(
                _rod(intrinsic_strain=(0.1, 0.0, 0.0))[0], y, bounds=(0.0, 1e4)
            ),
            "intrinsic_strain",
        ),
        (lambda: rs.continuation(rod, y, bounds=(0.0, 1e4), stop_on=("cusp",)), "stop_on"),
        (
            lambda: rs.continuation(rod, y, bounds=(0.0, 1e4), stop_on=("fold",), detect=False),
            "stop_on",
        ),
    ]
    for call, name in cases:
        with pytest.raises(ValueError, match=name) as err:
            call()
        assert "\n" not in str(err.value)


@pytest.mark.slow
def test_relative_equilibrium_stays_put_when_time_stepped(diagram):
    _, d = diagram
    w = d.whirling
    i = _stable_point_near(w, 1.2 * 2670.0)
    rod, y, chi = _point(w, i)
    # several times the slowest decay time of the state
    t_end = 5.0 / abs(w.eigenvalues[i, 0].real)
    sol = rs.solve_deterministic(
        rod, jnp.asarray(y), jnp.linspace(0.0, t_end, 3), rtol=1e-9, atol=1e-9, frame_rotation=chi
    )
    az = np.asarray(sol.end_azimuth)
    assert (az[-1] - az[0]) / t_end == pytest.approx(chi, rel=1e-6)
    # turned back by chi t, the state at the end is the state at the start
    r, _ = rod.unpack(jnp.asarray(sol.ys[-1]))
    c, s = np.cos(-chi * t_end), np.sin(-chi * t_end)
    r = np.asarray(r)
    back = np.stack([r[:, 0], c * r[:, 1] - s * r[:, 2], s * r[:, 1] + c * r[:, 2]], -1)
    np.testing.assert_allclose(back.ravel(), y[: 3 * rod.n_beads], atol=1e-6)


@pytest.mark.slow
def test_fold_separates_staying_overwhirled_from_unfolding(diagram):
    # Started on the branch just above the fold, the time-stepped rod stays overwhirled;
    # just below it, no overwhirled state exists and the rod unfolds.
    _, d = diagram
    (fold,) = d.whirling.folds()
    w = d.whirling
    i = fold.index + 1
    rod, y, chi = _point(w, i)
    for factor, folded in ((1.01, True), (0.97, False)):
        r = rs.DriveFrequency().set(rod, factor * fold.parameter)
        run = rs.collect(
            rs.follow(r, jnp.asarray(y), duration=40 / abs(chi), chunk_time=4 / abs(chi))
        )
        assert (run.observables.extension[-1] < 0) == folded


@pytest.mark.slow
def test_persistence_continuation_finds_the_critical_stiffness():
    # At fixed omega, twirling loses stability where L_p/L falls to the value at which
    # omega is the critical frequency: the Hopf point in L_p/L is omega_c's inverse.
    rod, params = _rod(omega_ratio=1.0)
    soft = rs.PersistenceRatio().set(rod, 600.0)
    tw = rs.continuation(
        soft,
        rs.twirling_state(soft),
        parameter=rs.PersistenceRatio(),
        bounds=(600.0, 1500.0),
        direction=1,
        step=0.05,
        max_step=0.2,
    )
    (hopf,) = tw.hopf_points()
    stiff = rs.PersistenceRatio().set(rod, hopf.parameter)
    assert rs.critical_frequency(stiff).omega_c == pytest.approx(params.omega, rel=1e-6)
    # stiffer rods twirl stably
    assert np.all(tw.stable[tw.values > hopf.parameter])


def test_branch_command_writes_the_diagram(tmp_path, capsys):
    import xarray as xr

    from rodsde._cli import main

    out = tmp_path / "branch"
    args = ["branch", "--bonds", "10", "--omega-min", "0.7", "--omega-max", "1.25"]
    args += ["--out", str(out)]
    assert main([*args, "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "bifurcations.json").read_text())
    assert printed["hopf"] == saved["hopf"]
    assert saved["hopf"]["parameter"] == pytest.approx(OMEGA_C_10, rel=1e-4)
    assert saved["hopf"]["ratio"] == pytest.approx(OMEGA_C_10 / 2670.0, rel=1e-4)
    assert saved["hopf"]["subcritical"]
    (fold,) = saved["folds"]
    assert saved["bistable_window"] == [fold["parameter"], saved["hopf"]["parameter"]]
    assert saved["parameters"]["n_bonds"] == 10
    assert (out / "diagram.png").stat().st_size > 10_000
    with xr.open_dataset(out / "branches.nc", engine="h5netcdf") as ds:
        assert ds["whirling_chi"].dims == ("whirling_point",)
        assert ds["twirling_base_torque"].attrs["units"] == "k_BT"
        assert set(ds["bifurcation_kind"].values) == {"hopf", "fold"}
        assert ds["whirling_state"].shape[1] == 43
        assert ds.attrs["parameter"] == "omega"


def test_branch_command_refuses_a_bad_range(tmp_path, capsys):
    from rodsde._cli import main

    assert main(["branch", "--bonds", "10", "--omega-min", "1.2", "--omega-max", "0.8"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("rodsde branch: error: --omega-max") and "\n" not in err
    with pytest.raises(SystemExit):
        main(["branch", "--omega-min", "0"])
    assert "must be > 0" in capsys.readouterr().err


def test_bifurcation_diagram_study_quick(tmp_path):
    from .helpers import load_study

    s = load_study("bifurcation_diagram").run(quick=True, out=str(tmp_path))
    assert s["hopf"]["subcritical"] and len(s["folds"]) == 1
    assert s["folds"][0]["ratio"] < s["hopf"]["ratio"]
    assert (tmp_path / "bifurcation_diagram.png").exists()
