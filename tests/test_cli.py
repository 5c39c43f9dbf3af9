import argparse
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import rodsde as rs
from rodsde._cli import build_parser


def _subparsers(parser):
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("command", sorted(_subparsers(build_parser())))
def test_every_default_round_trips(command):
    parser = build_parser()
    positional = {"sweep": "spec.toml", "animate": "results.nc", "export": "results.nc"}
    command = [command, positional[command]] if command in positional else [command]
    defaults = vars(parser.parse_args(command))
    checked = 0
    for action in _subparsers(parser)[command[0]]._actions:
        if not action.option_strings or action.nargs == 0 or action.default is None:
            continue  # help, flags, and options whose default means "choose for me"
        option = max(action.option_strings, key=len)
        parsed = vars(parser.parse_args([*command, option, str(action.default)]))
        assert parsed == defaults, option
        checked += 1
    assert checked >= {"sweep": 1, "export": 2}.get(command[0], 3)


def test_seed_zero_is_accepted_and_negative_refused(capsys):
    parser = build_parser()
    assert parser.parse_args(["run", "--seed", "0"]).seed == 0
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["run", "--seed", "-1"])
    assert exit_.value.code == 2
    assert "--seed: must be >= 0, got -1" in capsys.readouterr().err


@pytest.mark.parametrize("entry", [["-m", "rodsde"], ["-m", "rodsde._cli"]])
def test_version(entry):
    proc = subprocess.run([sys.executable, *entry, "--version"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"rodsde {rs.__version__}"


def test_python_dash_m_rodsde_runs_the_command_line():
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde", "critical", "--help"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: rodsde critical")
    proc = subprocess.run([sys.executable, "-m", "rodsde"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("rodsde: error:")


@pytest.mark.parametrize("command", ["run", "critical"])
def test_cli_refuses_a_rod_too_large_for_memory(command, tmp_path):
    out = ["--out", str(tmp_path / "out")] if command == "run" else []
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde", command, "--bonds", "100000", *out],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"rodsde {command}: error: n_bonds = 100000 needs about ")
    assert "TiB" in lines[0] and re.search(r"available, enough for n_bonds <= \d+ ", lines[0])
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "flags, dense",
    [
        ([], True),
        (["--thermal"], True),
        (["--thermal", "--noise", "lanczos"], True),
        (["--thermal", "--scheme", "explicit", "--noise", "lanczos"], False),
        # auto: the dense methods below LARGE_N = 300 bonds, the matrix-free ones from it
        (["--bonds", "299", "--thermal", "--scheme", "explicit"], True),
        (["--bonds", "300", "--thermal", "--scheme", "explicit"], False),
        (["--bonds", "300"], False),
        (["--bonds", "300", "--thermal"], False),
        (["--bonds", "300", "--thermal", "--noise", "cholesky"], True),
        (["--bonds", "300", "--thermal", "--jacobian-every", "4"], True),
    ],
)
def test_cli_counts_dense_matrices_only_for_runs_that_form_them(flags, dense, monkeypatch):
    import rodsde._cli as cli

    seen = []

    def refuse(n_bonds, available=None, *, dense=True):
        seen.append((n_bonds, dense))
        raise ValueError("refused here")

    monkeypatch.setattr(cli, "check_memory", refuse)
    assert cli.main(["run", "--bonds", "12", *flags]) == 1
    assert seen == [(int(flags[1]) if flags[:1] == ["--bonds"] else 12, dense)]


@pytest.mark.parametrize(
    "flags, noise, linear_solver",
    [
        (["--bonds", "30", "--thermal"], "cholesky", "lu"),
        (["--bonds", "300", "--thermal"], "lanczos", "gmres"),
        (["--bonds", "300"], "cholesky", "gmres"),  # no noise at zero temperature
        (["--bonds", "30", "--thermal", "--noise-tolerance", "1e-3"], "lanczos", "lu"),
        (["--bonds", "1000", "--thermal", "--jacobian-every", "4"], "lanczos", "lu"),
        (["--bonds", "1000", "--noise", "cholesky", "--linear-solver", "lu"], "cholesky", "lu"),
    ],
)
def test_auto_chooses_the_matrix_free_methods_for_long_rods(flags, noise, linear_solver):
    from rodsde._cli import _choose

    args = _choose(build_parser().parse_args(["run", *flags]))
    assert (args.noise, args.linear_solver) == (noise, linear_solver)


def test_cache_loader_noise_is_dropped_and_other_lines_pass(capfd):
    from rodsde._cli import _without_loader_noise

    with _without_loader_noise():
        os.write(2, b"E1215 cpu_aot_loader.cc:195] Loading XLA:CPU AOT result. ... SIGILL.\n")
        os.write(2, b"a real error\n")
    assert capfd.readouterr().err == "a real error\n"


def test_noise_options_parse_and_bad_values_are_refused_in_one_line(capsys):
    parser = build_parser()
    args = parser.parse_args(["run"])
    assert (args.noise, args.noise_tolerance, args.noise_max_iterations) == ("auto", None, None)
    args = parser.parse_args(
        ["run", "--noise", "lanczos", "--noise-tolerance", "1e-3", "--noise-max-iterations", "20"]
    )
    assert (args.noise, args.noise_tolerance, args.noise_max_iterations) == ("lanczos", 1e-3, 20)
    for option, value, message in (
        ("--noise", "qr", "argument --noise: invalid choice: 'qr'"),
        ("--noise-tolerance", "1", "--noise-tolerance: must be in (0, 1), got '1'"),
        ("--noise-tolerance", "nan", "--noise-tolerance: must be finite"),
        ("--noise-max-iterations", "1", "--noise-max-iterations: must be >= 2, got 1"),
    ):
        with pytest.raises(SystemExit) as exit_:
            parser.parse_args(["run", "--noise", "lanczos", option, value])
        assert exit_.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--thermal", "--noise", "cholesky", "--noise-tolerance", "1e-3"], "apply only to"),
        (["--thermal", "--noise", "cholesky", "--noise-max-iterations", "20"], "apply only to"),
        (["--noise-tolerance", "1e-3"], "apply only to --noise lanczos"),
        (["--noise", "lanczos"], "--noise lanczos needs --thermal"),
    ],
)
def test_noise_options_that_mean_nothing_are_refused_before_any_run(
    flags, message, tmp_path, capsys
):
    from rodsde._cli import main

    out = tmp_path / "out"
    assert main(["run", "--bonds", "4", "--out", str(out), "--quiet", *flags]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rodsde run: error: ") and message in err[0], err
    assert not out.exists()


@pytest.mark.slow  # compiles a thermal step
def test_cli_thermal_run_with_lanczos_noise_records_it(tmp_path):
    from rodsde._cli import main

    out = tmp_path / "run"
    flags = ["--bonds", "6", "--thermal", "--scheme", "explicit", "--t-end", "0.002"]
    flags += ["--chunks", "1", "--saves-per-chunk", "1", "--out", str(out), "--quiet"]
    noise = ["--noise", "lanczos", "--noise-tolerance", "1e-3", "--noise-max-iterations", "12"]
    assert main(["run", *flags, *noise]) == 0
    ds = rs.open_results(out / "results.nc")
    assert ds.attrs["noise_method"] == "lanczos"
    assert ds.attrs["noise_tolerance"] == 1e-3 and ds.attrs["noise_max_iterations"] == 12
    assert np.all(np.isfinite(ds["positions"].values))
    # a run is not resumed with another noise method
    assert main(["run", *flags, "--resume"]) == 1
