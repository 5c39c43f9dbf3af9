import dataclasses
import json
import subprocess
import sys

import diffrax as dfx
import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import rodsde as rs
from rodsde._cli import main

from .helpers import count_compiles, interrupt_after, Interrupted


def _thermal_rod():
    return rs.Rod(n_bonds=4, bend_modulus=3.0, twist_modulus=3.0, temperature=1.0, drive=2.0)


def test_results_file_is_self_describing(tmp_path):
    rod = _thermal_rod()
    config = rs.RunConfig(t_end=0.02, chunks=2, saves_per_chunk=5, dt=1e-3, seed=3)
    path = tmp_path / "run.nc"
    rs.simulate(rod, rs.arc(rod, 0.3), config, path, attrs=dict(reduced=dict(n_bonds=4)))
    # readable without rodsde
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["positions"].shape == (10, 5, 3)
        assert ds["time"].attrs["units"] == "tau0"
        assert ds.attrs["seed"] == 3 and ds.attrs["dt"] == pytest.approx(1e-3)
        assert ds.attrs["solver"] == "GeometricEulerMaruyama"
        assert ds.attrs["reduced_n_bonds"] == 4
        assert ds.attrs["noise_method"] == "cholesky"
        assert "dt_stability_limit" in ds.attrs
        np.testing.assert_allclose(ds["time"].values, 1e-3 * np.arange(2, 21, 2), rtol=1e-12)


def test_interrupted_thermal_run_resumes_identically(tmp_path):
    rod = _thermal_rod()
    y0 = rs.arc(rod, 0.3)
    config = rs.RunConfig(t_end=0.04, chunks=4, saves_per_chunk=2, dt=1e-3, seed=7)
    whole = rs.simulate(rod, y0, config, tmp_path / "whole.nc")

    with pytest.raises(Interrupted):
        rs.simulate(rod, y0, config, tmp_path / "part.nc", progress=interrupt_after(1))
    partial = rs.open_results(tmp_path / "part.nc")
    assert len(partial["time"]) == 4  # what was computed is kept
    resumed = rs.simulate(rod, y0, config, tmp_path / "part.nc", resume=True)
    np.testing.assert_array_equal(resumed["positions"].values, whole["positions"].values)
    np.testing.assert_array_equal(resumed["psi"].values, whole["psi"].values)


@pytest.mark.slow  # about a minute on two cores
def test_interrupted_deterministic_run_resumes_identically(tmp_path):
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 1.5)
    rod = rs.Rod.from_reduced(params, hydrodynamics=False)
    y0 = rs.arc(rod, 0.1)
    config = rs.RunConfig(t_end=0.02, chunks=3, saves_per_chunk=2)
    whole = rs.simulate(rod, y0, config, tmp_path / "whole.nc")

    with pytest.raises(Interrupted):
        rs.simulate(rod, y0, config, tmp_path / "part.nc", progress=interrupt_after(0))
    resumed = rs.simulate(rod, y0, config, tmp_path / "part.nc", resume=True)
    np.testing.assert_array_equal(resumed["positions"].values, whole["positions"].values)


def test_resume_refuses_other_parameters(tmp_path):
    rod = _thermal_rod()
    config = rs.RunConfig(t_end=0.01, chunks=1, saves_per_chunk=1, dt=1e-3)
    rs.simulate(rod, rs.straight(rod), config, tmp_path / "a.nc", attrs=dict(tag=1))
    with pytest.raises(ValueError, match="other parameters"):
        rs.simulate(
            rod, rs.straight(rod), config, tmp_path / "a.nc", attrs=dict(tag=2), resume=True
        )
    # the noise method is one of the parameters (recorded with its settings)
    lanczos = eqx.tree_at(lambda r: r.noise, rod, rs.LanczosNoise(1e-5, 30))
    with pytest.raises(ValueError, match="other parameters"):
        rs.simulate(
            lanczos, rs.straight(rod), config, tmp_path / "a.nc", attrs=dict(tag=1), resume=True
        )


@pytest.mark.slow
def test_memory_check_knows_which_runs_form_dense_matrices(tmp_path, monkeypatch):
    # With room for the pair arrays of N = 4 but not its dense matrices: the explicit
    # thermal scheme runs with Lanczos noise, not with Cholesky noise or the implicit
    # scheme.
    from rodsde import _memory

    monkeypatch.setattr(_memory, "_available", lambda: 18000)
    rod = _thermal_rod()
    lanczos = eqx.tree_at(lambda r: r.noise, rod, rs.LanczosNoise(1e-4, 20))
    config = rs.RunConfig(t_end=0.002, chunks=1, saves_per_chunk=1, dt=1e-3)
    for r, scheme in ((rod, "explicit"), (lanczos, "implicit")):
        with pytest.raises(ValueError, match=r"^n_bonds = 4 needs about .* dense mobility"):
            rs.simulate(
                r, rs.straight(r), dataclasses.replace(config, scheme=scheme), tmp_path / "a.nc"
            )
    ds = rs.simulate(lanczos, rs.straight(rod), config, tmp_path / "b.nc")
    assert ds.attrs["noise_method"] == "lanczos" and len(ds["time"]) == 1
    gmres = dataclasses.replace(config, scheme="implicit", linear_solver="gmres")
    ds = rs.simulate(lanczos, rs.straight(rod), gmres, tmp_path / "c.nc")
    assert ds.attrs["linear_solver"] == "gmres" and np.all(np.isfinite(ds["positions"]))


@pytest.mark.slow
def test_failed_chunk_keeps_frames(tmp_path):
    # The second chunk's solve fails after its first frames (faked on the real solve, so
    # that nothing new is compiled): every frame before the failure stays in the file.
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 1.5)
    rod = rs.Rod.from_reduced(params, hydrodynamics=False)
    path = tmp_path / "f.nc"
    config = rs.RunConfig(t_end=0.02, chunks=2, saves_per_chunk=2, rtol=1e-8, atol=1e-8)
    import rodsde._follow as run_module

    original = run_module.solve_deterministic
    calls = []

    def limited(*args, **kwargs):
        calls.append(1)
        sol = original(*args, **kwargs)
        if len(calls) == 1:
            return sol
        failed = sol.ys.at[-1].set(jnp.nan)
        return eqx.tree_at(lambda s: (s.ys, s.result), sol, (failed, dfx.RESULTS.max_steps_reached))

    run_module.solve_deterministic = limited
    try:
        with pytest.raises(RuntimeError, match="frames up to there are saved"):
            rs.simulate(rod, rs.arc(rod, 0.1), config, path)
    finally:
        run_module.solve_deterministic = original
    ds = rs.open_results(path)
    np.testing.assert_allclose(ds["time"].values, [0.0, 0.005, 0.01, 0.015], atol=1e-12)


def test_cli_bad_input_one_line_error(tmp_path, capsys):
    for args, name in [
        (["--bonds", "1"], "--bonds"),
        (["--persistence", "-3"], "--persistence"),
        (["--omega-ratio", "inf"], "--omega-ratio"),
        (["--twist-ratio", "0"], "--twist-ratio"),
        (["--no-such-flag"], "--no-such-flag"),
    ]:
        try:
            code = main(["run", *args, "--out", str(tmp_path)])
        except SystemExit as exit:  # argparse's own refusals
            code = exit.code
        assert code != 0
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and name in lines[0], lines
    # and from a real process, where nothing but that line reaches stderr
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde._cli", "run", "--bonds", "1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode != 0 and len(lines) == 1 and "--bonds" in lines[0], proc.stderr


def test_cli_unreadable_results_file(tmp_path, capsys):
    (tmp_path / "results.nc").write_text("not a netCDF file")
    code = main(
        [
            "run",
            "--bonds",
            "4",
            "--thermal",
            "--t-end",
            "0.01",
            "--out",
            str(tmp_path),
            "--resume",
            "--quiet",
        ]
    )
    assert code != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


def test_cli_help_documents_every_flag():
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde._cli", "run", "--help"], capture_output=True, text=True
    )
    assert proc.returncode == 0
    for flag in (
        "--bonds",
        "--persistence",
        "--twist-ratio",
        "--omega-ratio",
        "--free-draining",
        "--thermal",
        "--seed",
        "--t-end",
        "--out",
        "--base",
        "--external-force",
        "--resume",
        "--dt",
    ):
        assert flag in proc.stdout


def test_cli_run_writes_results_summary_and_figure(tmp_path):
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "--bonds",
            "4",
            "--persistence",
            "3",
            "--thermal",
            "--t-end",
            "0.01",
            "--chunks",
            "1",
            "--saves-per-chunk",
            "2",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["state"] in ("twirling", "overwhirling")
    assert summary["parameters"]["reduced"]["n_bonds"] == 4
    assert summary["parameters"]["physical"]["viscosity"] == 1e-3
    assert (out / "figure.png").stat().st_size > 10_000
    ds = rs.open_results(out / "results.nc")
    assert np.all(np.isfinite(ds["positions"].values))
    assert ds.attrs["rodsde_version"] == rs.__version__


@pytest.mark.slow  # about a minute on two cores
def test_implicit_thermal_run_chooses_and_records_its_step(tmp_path):
    # N = 10, L_p/L = 1e3 at omega = 0.5 omega_c: the implicit scheme's step is set by
    # the slow dynamics, 1 / omega_c, about 45x the explicit stability limit (the ratio
    # grows as N^2; at N = 30 see test_solvers).
    params = rs.ReducedParameters.from_omega_ratio(10, 1e3, 0.5)
    rod = rs.Rod.from_reduced(params, thermal=True)
    config = rs.RunConfig(t_end=0.02, chunks=1, saves_per_chunk=2, scheme="implicit")
    rs.simulate(rod, rs.twirling_state(rod), config, tmp_path / "run.nc")
    with xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf") as ds:
        assert ds.attrs["solver"] == "LinearlyImplicitEulerMaruyama"
        assert ds.attrs["dt"] <= 1 / params.omega_c_theory
        assert ds.attrs["dt"] == pytest.approx(1 / params.omega_c_theory, rel=0.05)
        assert ds.attrs["dt_over_limit"] > 30
        assert "omega_c" in ds.attrs["dt_rule"]
        assert np.all(np.isfinite(ds["positions"].values))


@pytest.mark.parametrize("ratio, rule", [(10.0, "thermal displacement"), (1e3, "omega_c")])
def test_implicit_step_keeps_the_thermal_displacement_small(ratio, rule):
    # N = 10: at L_p/L = 10, 1/omega_c = 0.037 tau0 would move a bead by
    # sqrt(2 dt) = 0.27 a per step; the step is cut to a displacement of 0.1 a. At
    # L_p/L = 1e3 1/omega_c = 3.7e-4 tau0 (a displacement of 0.027 a) is kept.
    params = rs.ReducedParameters.from_omega_ratio(10, ratio, 0.5)
    rod = rs.Rod.from_reduced(params, thermal=True)
    step = rs.choose_thermal_step(rod, rs.twirling_state(rod), "implicit")
    assert rule in step.rule
    assert rs.thermal_displacement(step.dt) <= 0.1 * (1 + 1e-12)
    assert step.dt == pytest.approx(min(1 / params.omega_c_theory, 0.005))
    assert step.dt_over_limit > 5


def test_thermal_displacement_and_substeps():
    # sqrt(2 k_BT dt): 0.2 a for dt = 0.02 tau0 at k_BT = 1, 0.1 a at k_BT = 1/4
    assert rs.thermal_displacement(0.02) == pytest.approx(0.2, rel=1e-15)
    assert rs.thermal_displacement(0.02, temperature=0.25) == pytest.approx(0.1, rel=1e-15)
    # m substeps: the fewest with sqrt(2 dt / m) <= the cap; exactly 4 at the boundary
    assert rs.displacement_substeps(0.02, 0.1) == 4
    assert rs.displacement_substeps(0.02, 0.0999) == 5
    assert rs.displacement_substeps(0.02, 1.0) == 1
    for dt, cap in ((0.0299, 0.1), (0.3, 0.07), (1e-4, 0.01)):
        m = rs.displacement_substeps(dt, cap)
        assert rs.thermal_displacement(dt / m) <= cap * (1 + 1e-12)
        assert m == 1 or rs.thermal_displacement(dt / (m - 1)) > cap
    with pytest.raises(ValueError, match="max_displacement"):
        rs.displacement_substeps(0.02, 0.0)


def test_twist_step_limit_estimates_the_explicit_limit():
    # 2 / (4 mu_r C): the twist mode's fastest rate sets the explicit limit of a stiff rod
    # with hydrodynamics (N = 10, L_p/L = 1e3: the estimate is 2.7 % below the limit)
    params = rs.ReducedParameters.from_omega_ratio(10, 1e3, 1.0)
    rod = rs.Rod.from_reduced(params, thermal=True)
    estimate = rs.twist_step_limit(rod)
    assert estimate == pytest.approx(1 / (2 * 3.0 * params.twist_modulus), rel=1e-15)
    report = rs.step_report(rod, 0.8 / params.omega_c_theory)
    assert report["how"] == "max_stable_step"
    assert 0.95 < estimate / report["max_stable_step"] <= 1.0
    assert report["dt_over_limit"] == pytest.approx(report["dt"] / report["max_stable_step"])
    assert report["displacement"] == pytest.approx(np.sqrt(2 * report["dt"]))
    quick = rs.step_report(rod, 1e-3, estimate=True)
    assert quick["how"] == "estimate" and quick["max_stable_step"] == estimate
    rs.step_report(rod, 0.99 * estimate, estimate=True, explicit=True)
    with pytest.raises(ValueError, match="above the explicit stability limit"):
        rs.step_report(rod, 1.01 * estimate, estimate=True, explicit=True)


def test_unknown_scheme_is_refused():
    with pytest.raises(ValueError, match="scheme must be one of"):
        rs.RunConfig(t_end=1.0, scheme="rk4")
    with pytest.raises(ValueError, match="jacobian_every must be an integer >= 1, got 0"):
        rs.RunConfig(t_end=1.0, jacobian_every=0)
    assert rs.thermal_solver("implicit", 3) == rs.LinearlyImplicitEulerMaruyama(jacobian_every=3)
    assert rs.thermal_solver("explicit", 3) == rs.GeometricEulerMaruyama()


@pytest.mark.slow  # about a minute on two cores
def test_later_chunks_reuse_the_first_chunks_compilation(tmp_path):
    # The solve and the observables are compiled once, in the first chunk: later chunks
    # (whose first saved frame repeats the previous chunk's last) have the same shapes.
    rod = rs.Rod(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    config = rs.RunConfig(t_end=0.3, chunks=3, saves_per_chunk=4)
    after_first_chunk = []

    with count_compiles() as compiles:

        def progress(report):
            if report.chunk == 0:
                after_first_chunk.append(len(compiles))

        ds = rs.simulate(rod, rs.arc(rod, 0.3), config, tmp_path / "c.nc", progress=progress)
    assert after_first_chunk[0] > 0  # the count sees chunk 1 compile ...
    assert len(compiles) == after_first_chunk[0]  # ... and nothing after it
    # every saved time once, observables included
    np.testing.assert_allclose(ds["time"].values, np.linspace(0.0, 0.3, 13), atol=1e-12)
    assert np.all(np.diff(ds["time"].values) > 0)
    assert ds["chi"].shape == ds["time"].shape


def test_jacobian_interval_is_one_unless_asked_and_refused_where_the_turn_is_not_exact():
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 1.2)
    rod = rs.Rod.from_reduced(params)
    assert rs.jacobian_interval(rod) == 1 and rs.jacobian_interval(rod, 4) == 4
    assert rs.RunConfig(t_end=1.0).jacobian_every is None
    lab = rs.Rod(n_bonds=6, bend_modulus=40.0, twist_modulus=70.0, frame=rs.LabFrame())
    assert rs.jacobian_interval(lab, 1) == 1
    with pytest.raises(ValueError, match="jacobian_every must be 1 for this rod, got 4: it is"):
        rs.jacobian_interval(lab, 4)


def test_a_kept_jacobian_is_refused_where_a_thermal_step_moves_the_beads_far():
    # benchmarks/kept_jacobian_stability.py: stable up to 0.14 a per step in every sample
    params = rs.ReducedParameters.from_omega_ratio(10, 10.0, 1.0)
    rod = rs.Rod.from_reduced(params, thermal=True)
    dt = 0.8 / params.omega_c_theory  # 0.245 a per step
    with pytest.raises(ValueError, match=r"got 4: a free bead moves by 0\.245 a per step"):
        rs.jacobian_interval(rod, 4, dt)
    assert rs.jacobian_interval(rod, 4, 0.1**2 / 2) == 4  # 0.1 a per step
    assert rs.jacobian_interval(rod, 1, dt) == 1
    cold = rs.Rod.from_reduced(params)
    assert rs.jacobian_interval(cold, 4, dt) == 4  # no thermal displacement at T = 0


def test_linear_solver_is_checked():
    with pytest.raises(ValueError, match="linear_solver"):
        rs.RunConfig(t_end=1.0, linear_solver="cg")
    with pytest.raises(ValueError, match="jacobian_every"):
        rs.RunConfig(t_end=1.0, linear_solver="gmres", jacobian_every=4)


@pytest.mark.slow  # three compilations, ~35 s; the memory rule itself is in test_memory
def test_zero_temperature_run_by_gmres_forms_no_dense_matrix(tmp_path, monkeypatch):
    # With room for N = 4's pair arrays but not its dense matrices: refused with the LU,
    # run with GMRES, to the same frames within the run's tolerance.
    from rodsde import _memory

    rod = rs.Rod(n_bonds=4, bend_modulus=40.0, twist_modulus=70.0, drive=2.0)
    config = rs.RunConfig(t_end=0.05, chunks=1, saves_per_chunk=2)
    lu = rs.simulate(rod, rs.arc(rod, 0.3), config, tmp_path / "lu.nc")
    monkeypatch.setattr(_memory, "_available", lambda: 18000)
    with pytest.raises(ValueError, match=r"^n_bonds = 4 needs about .* dense mobility"):
        rs.simulate(rod, rs.arc(rod, 0.3), config, tmp_path / "refused.nc")
    gmres = dataclasses.replace(config, linear_solver="gmres")
    ds = rs.simulate(rod, rs.arc(rod, 0.3), gmres, tmp_path / "gmres.nc")
    assert ds.attrs["linear_solver"] == "gmres" and lu.attrs["linear_solver"] == "lu"
    np.testing.assert_allclose(ds["positions"], lu["positions"], rtol=0, atol=1e-6)
