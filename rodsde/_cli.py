"""The `rodsde` command line."""

import argparse
import contextlib
import importlib.metadata
import json
import math
import os
import sys
import threading
import time

import numpy as np

from ._cli_view import add_parsers as _add_view_parsers, animate_command, export_command
from ._memory import check_memory, forms_dense_matrices
from ._solvers import JACOBIAN_EVERY, LARGE_N, LINEAR_SOLVERS
from ._sweep import usable_cores


DEFAULT_ALPHA = 0.02  # rad: initial arc angle of the default run, R/L ~ alpha/2 = 1 %


def _positive_int(text, minimum=1):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


def _nonnegative_int(text):
    return _positive_int(text, minimum=0)


def _bonds(text):
    return _positive_int(text, minimum=2)


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _positive(text):
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _fraction(text):
    value = _finite(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1), got {text!r}")
    return value


def _add_noise(p):
    p.add_argument(
        "--noise",
        choices=("auto", "cholesky", "lanczos"),
        default="auto",
        help="how a thermal step draws its Brownian displacements: the Cholesky factor of "
        "the dense mobility, or its square root by the matrix-free Lanczos iteration "
        f"(with --scheme explicit it forms no dense matrix); auto (default): Lanczos from "
        f"{LARGE_N} bonds on, where it is as fast, or where --noise-tolerance or "
        "--noise-max-iterations is given, else Cholesky",
    )
    p.add_argument(
        "--noise-tolerance",
        type=_fraction,
        default=None,
        metavar="EPS",
        help="--noise lanczos: relative change of the increment at which the iteration "
        "stops, in (0, 1) (default 1e-4)",
    )
    p.add_argument(
        "--noise-max-iterations",
        type=lambda text: _positive_int(text, minimum=2),
        default=None,
        metavar="K",
        help="--noise lanczos: most mobility products per increment, >= 2 (default 40)",
    )


def _choose(args) -> argparse.Namespace:
    """`args` of `rodsde run` with `--noise auto` and `--linear-solver auto` decided by
    the size of the rod (`LARGE_N`)."""
    large = args.bonds >= LARGE_N
    if args.noise == "auto":
        options = args.noise_tolerance is not None or args.noise_max_iterations is not None
        lanczos = args.thermal and (options or large)
        args = argparse.Namespace(**{**vars(args), "noise": "lanczos" if lanczos else "cholesky"})
    if args.linear_solver == "auto":
        gmres = large and args.jacobian_every in (None, 1)
        args = argparse.Namespace(**{**vars(args), "linear_solver": "gmres" if gmres else "lu"})
    return args


def _noise(args):
    """The `rodsde.AbstractNoiseMethod` of `--noise` and its options."""
    import rodsde as rs

    if args.noise == "cholesky":
        if args.noise_tolerance is not None or args.noise_max_iterations is not None:
            raise ValueError(
                "--noise-tolerance and --noise-max-iterations apply only to --noise lanczos."
            )
        return rs.CholeskyNoise()
    if not args.thermal:
        raise ValueError("--noise lanczos needs --thermal: a zero-temperature run draws no noise.")
    options = dict(tolerance=args.noise_tolerance, max_iterations=args.noise_max_iterations)
    return rs.LanczosNoise(**{k: v for k, v in options.items() if v is not None})


def _add_shared(p):
    p.add_argument(
        "--bonds",
        type=_bonds,
        default=30,
        metavar="N",
        help="number of bonds N (N+1 beads, L = N a), >= 2 (default 30)",
    )
    p.add_argument(
        "--persistence",
        type=_positive,
        default=1e3,
        metavar="LP_OVER_L",
        help="stiffness L_p/L = A/(a N k_BT), > 0 (default 1000)",
    )
    p.add_argument(
        "--twist-ratio",
        type=_positive,
        default=2.0,
        metavar="C_OVER_A",
        help="twist-bend rigidity ratio C/A, > 0 (default 2)",
    )
    p.add_argument(
        "--free-draining",
        action="store_true",
        help="no hydrodynamic interactions (default: Rotne-Prager)",
    )


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rodsde",
        description="Elastohydrodynamics of a rotating elastic filament (reduced units: "
        "length a, energy k_BT, time tau0 = a^2/(mu0 k_BT)).",
    )
    parser.add_argument(
        "--version", action="version", version=f"rodsde {importlib.metadata.version('rodsde')}"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser(
        "run",
        help="run one simulation",
        description="Run one simulation of a filament clamped at x = 0 along +x and spun "
        "at its base; writes DIR/results.nc, DIR/summary.json and DIR/figure.png. "
        "Defaults: the paper's Fig. 1(a) case, N = 30, L_p/L = 1000, omega/omega_c = 1.2, "
        f"zero temperature, from a small initial arc (a circular arc of bending angle "
        f"{DEFAULT_ALPHA} rad, R/L ~ 1%).",
    )
    _add_shared(run)
    run.add_argument(
        "--omega-ratio",
        type=_finite,
        default=1.2,
        metavar="W",
        help="drive frequency omega/omega_c, omega_c = 8.9 mu_r A/L^2 "
        "(eq. 6; 26.7 (L_p/L)/N in reduced units) (default 1.2)",
    )
    run.add_argument(
        "--thermal",
        action="store_true",
        help="thermal noise on (k_BT = 1); default zero temperature",
    )
    run.add_argument(
        "--seed",
        type=_nonnegative_int,
        default=0,
        metavar="S",
        help="random seed of the thermal noise, >= 0 (default 0)",
    )
    run.add_argument(
        "--t-end",
        type=_positive,
        default=10.0,
        metavar="T",
        help="duration in tau0 (default 10; the default case overwhirls by t ~ 7)",
    )
    run.add_argument(
        "--out", default="rodsde-run", metavar="DIR", help="output directory (default ./rodsde-run)"
    )
    run.add_argument(
        "--shape",
        choices=("straight", "arc", "twirling"),
        default="arc",
        help="initial shape: straight (no initial arc), arc of angle --alpha, or "
        "the stationary twirling state (straight with its twist profile); "
        "arc and straight start untwisted (default arc)",
    )
    run.add_argument(
        "--alpha",
        type=_finite,
        default=DEFAULT_ALPHA,
        metavar="RAD",
        help=f"bending angle of the initial arc, rad, |alpha| <= pi (default {DEFAULT_ALPHA})",
    )
    run.add_argument(
        "--base",
        choices=("clamped", "axial", "free"),
        default="clamped",
        help="base held fixed, free to slide along x, or free (default clamped)",
    )
    run.add_argument(
        "--external-force",
        type=_finite,
        default=0.0,
        metavar="F",
        help="force on the base bead along x, k_BT/a (default 0)",
    )
    run.add_argument(
        "--chunks",
        type=_positive_int,
        default=10,
        help="chunks appended to the results file (default 10)",
    )
    run.add_argument(
        "--saves-per-chunk",
        type=_positive_int,
        default=20,
        help="frames saved per chunk (default 20)",
    )
    run.add_argument(
        "--scheme",
        choices=("explicit", "implicit"),
        default="implicit",
        help="thermal scheme: linearly implicit Euler-Maruyama, stable at any step "
        "(default), or explicit Euler-Maruyama, capped by the stiffest mode",
    )
    run.add_argument(
        "--jacobian-every",
        type=_positive_int,
        default=None,
        metavar="K",
        help="steps the implicit scheme keeps its Jacobian and LU factorisation for, "
        "turned with the rod in between (default 1: every step; "
        f"{JACOBIAN_EVERY} is validated for stiff rods, see docs/solvers.md)",
    )
    run.add_argument(
        "--linear-solver",
        choices=("auto", *LINEAR_SOLVERS),
        default="auto",
        help="how the implicit solvers (zero temperature, and --scheme implicit) solve "
        "their linear systems: a dense LU, or preconditioned GMRES with matrix-free "
        "products (a thermal run then forms no dense matrix with --noise lanczos); auto "
        f"(default): GMRES from {LARGE_N} bonds on, where it is as fast, unless "
        "--jacobian-every keeps the LU, else the LU",
    )
    _add_noise(run)
    run.add_argument(
        "--dt",
        type=_positive,
        default=None,
        metavar="DT",
        help="thermal time step, tau0 (default: implicit 1/max(omega, omega_c); "
        "explicit half the stability limit)",
    )
    run.add_argument(
        "--rtol",
        type=_positive,
        default=1e-6,
        help="zero-temperature relative tolerance (default 1e-6)",
    )
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue DIR/results.nc from its last completed chunk",
    )
    run.add_argument(
        "--bead-diameter",
        type=_positive,
        default=20e-9,
        metavar="M",
        help="a in metres, for the SI copy of the parameters (default 20e-9)",
    )
    run.add_argument(
        "--viscosity",
        type=_positive,
        default=1e-3,
        metavar="PA_S",
        help="eta in Pa s, for the SI copy (default 1e-3, water)",
    )
    run.add_argument(
        "--thermal-energy",
        type=_positive,
        default=4.11e-21,
        metavar="J",
        help="k_BT in J, for the SI copy (default 4.11e-21, 298 K)",
    )
    run.add_argument(
        "--lab-frame",
        action="store_true",
        help="zero temperature: solve every chunk in the lab frame (default: once the "
        "rod is bent, a bead farther than 0.05 L from the axis, each chunk turns with its "
        "crankshaft frequency, where the whirling rod is nearly at rest and the solver's "
        "steps are ~10x longer)",
    )
    run.add_argument(
        "--animate",
        action="store_true",
        help="also write DIR/movie.mp4 (DIR/movie.gif where ffmpeg is absent); see rodsde animate",
    )
    run.add_argument("--quiet", action="store_true", help="no progress lines")

    crit = sub.add_parser(
        "critical",
        help="critical frequency of the twirling state by linear stability",
        description="Find omega_c, where the leading Hopf pair of the twirling state of a "
        "clamped rod crosses zero, and compare it with eq. (6), 8.9 mu_r A/L^2 "
        "(mu_r per length, L = N a). Frequencies in reduced units mu0 k_BT/a^2.",
    )
    _add_shared(crit)
    crit.add_argument(
        "--rtol",
        type=_positive,
        default=1e-10,
        help="root-finder tolerance on omega_c relative to eq. (6) (default 1e-10)",
    )
    crit.add_argument("--json", action="store_true", help="print one JSON object")

    branch = sub.add_parser(
        "branch",
        help="the zero-temperature bifurcation diagram by continuation",
        description="Compute the bifurcation diagram of a driven rod at zero temperature by "
        "continuation in omega: the twirling branch and its Hopf point, and the branch of "
        "whirling states (steady in the frame turning at their crankshaft frequency) "
        "switched onto there and followed through the fold of the overwhirled state. "
        "Writes DIR/diagram.png (chi, M, R/L and V_par against omega/omega_c; stable "
        "solid, unstable dashed; folds and Hopf points marked), DIR/branches.nc (the "
        "branches, labelled, for xarray) and DIR/bifurcations.json. Frequencies in "
        "reduced units mu0 k_BT/a^2; omega_c is eq. (6).",
    )
    _add_shared(branch)
    branch.add_argument(
        "--base",
        choices=("clamped", "axial"),
        default="clamped",
        help="base held fixed, or free to slide along x (then V_par is the propulsion "
        "velocity) (default clamped)",
    )
    branch.add_argument(
        "--omega-min",
        type=_positive,
        default=0.5,
        metavar="W",
        help="lower end of the range of omega/omega_c (eq. 6), > 0 (default 0.5)",
    )
    branch.add_argument(
        "--omega-max",
        type=_positive,
        default=1.3,
        metavar="W",
        help="upper end of the range of omega/omega_c, > --omega-min (default 1.3)",
    )
    branch.add_argument(
        "--max-step",
        type=_positive,
        default=0.05,
        metavar="DS",
        help="largest continuation step, in scaled arclength (default 0.05)",
    )
    branch.add_argument(
        "--out",
        default="rodsde-branch",
        metavar="DIR",
        help="output directory (default ./rodsde-branch)",
    )
    branch.add_argument(
        "--json", action="store_true", help="print the bifurcation points as one JSON object"
    )
    branch.add_argument("--quiet", action="store_true", help="no summary lines")

    sweep = sub.add_parser(
        "sweep",
        help="run a sweep described by a TOML or YAML spec, on Dask, into a resumable store",
        description="Run every point of the sweep in SPEC (a TOML or YAML file: a grid of run "
        "parameters and a protocol; see the docs, 'Running at scale') on a Dask cluster, "
        "writing each point to a zarr store as it finishes. Running it again continues "
        "an interrupted sweep and skips the finished points; a store another sweep is "
        "writing is refused.",
    )
    sweep.add_argument("spec", metavar="SPEC", help="the sweep's spec file (.toml, .yaml or .yml)")
    sweep.add_argument(
        "--store",
        default=None,
        metavar="PATH",
        help="the zarr store (default: SPEC with the suffix .zarr)",
    )
    sweep.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="N",
        help="worker processes of the local cluster, one thread each (default: one per core "
        "this process may use)",
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the existing Dask cluster of this scheduler (e.g. tcp://host:8786) "
        "instead of a local one",
    )
    sweep.add_argument(
        "--connect-timeout",
        type=_positive,
        default=10.0,
        metavar="S",
        help="seconds to wait for --scheduler (default 10)",
    )
    sweep.add_argument(
        "--retry-failed", action="store_true", help="compute the points that failed again"
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress lines")
    _add_view_parsers(sub, _positive, _positive_int, _finite)
    return parser


def _critical(args) -> int:
    import rodsde as rs

    params = rs.ReducedParameters.from_omega_ratio(
        args.bonds, args.persistence, 1.0, twist_ratio=args.twist_ratio
    )
    rod = rs.Rod.from_reduced(params, hydrodynamics=not args.free_draining)
    wall = time.perf_counter()
    cp = rs.critical_frequency(rod, rtol=args.rtol)
    wall = time.perf_counter() - wall
    out = dict(
        omega_c=cp.omega_c,
        omega_c_theory=params.omega_c_theory,
        ratio=cp.ratio,
        chi_c=cp.chi_c,
        chi_c_over_omega_c=cp.chi_c / cp.omega_c,
        tolerance=cp.tolerance,
        growth_rate_at_omega_c=cp.residual,
        parameters=dict(
            n_bonds=args.bonds,
            persistence_ratio=args.persistence,
            twist_ratio=args.twist_ratio,
            hydrodynamics="free-draining" if args.free_draining else "Rotne-Prager",
            rotational_mobility=params.rotational_mobility,
            stretch_ratio=params.stretch_ratio,
        ),
        units="reduced: frequencies in mu0 k_BT / a^2",
        wall_time_s=wall,
    )
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"N = {args.bonds}, L_p/L = {args.persistence:g}, C/A = {args.twist_ratio:g}, "
            f"{out['parameters']['hydrodynamics']}\n"
            f"omega_c = {cp.omega_c:.6g} (eq. 6: {cp.omega_c_theory:.6g}, "
            f"ratio {out['ratio']:.4f})\n"
            f"whirl frequency at onset chi_c = {cp.chi_c:.6g} (chi_c/omega_c = "
            f"{out['chi_c_over_omega_c']:.3e})"
        )
    return 0


def _branch(args) -> int:
    import rodsde as rs

    lo, hi = args.omega_min, args.omega_max
    if not lo < hi:
        raise ValueError(f"--omega-max ({hi:g}) must be > --omega-min ({lo:g}).")
    params = rs.ReducedParameters.from_omega_ratio(
        args.bonds, args.persistence, 1.0, twist_ratio=args.twist_ratio
    )
    rod = rs.Rod.from_reduced(params, hydrodynamics=not args.free_draining, base=args.base)
    oc = params.omega_c_theory
    wall = time.perf_counter()
    diagram = rs.bifurcation_diagram(rod, bounds=(lo * oc, hi * oc), max_step=args.max_step)
    parameters = dict(
        n_bonds=args.bonds,
        persistence_ratio=args.persistence,
        twist_ratio=args.twist_ratio,
        hydrodynamics="free-draining" if args.free_draining else "Rotne-Prager",
        base=args.base,
        rotational_mobility=params.rotational_mobility,
        stretch_ratio=params.stretch_ratio,
        omega_ratio_range=[lo, hi],
    )
    os.makedirs(args.out, exist_ok=True)
    summary = rs.diagram_summary(diagram)
    summary.update(
        parameters=parameters,
        omega_c_theory=oc,
        units="reduced: frequencies mu0 k_BT/a^2, torques k_BT, velocities a/tau0; "
        "ratio = parameter / omega_c (eq. 6)",
        rodsde_version=rs.__version__,
    )
    ds = rs.diagram_dataset(diagram, attrs=dict(parameters=parameters, omega_c_theory=oc))
    ds.to_netcdf(os.path.join(args.out, "branches.nc"), engine="h5netcdf")
    title = (
        f"N = {args.bonds}, L_p/L = {args.persistence:g}, C/A = {args.twist_ratio:g}, "
        f"{parameters['hydrodynamics']}, {args.base} base"
    )
    rs.plot_diagram(diagram, os.path.join(args.out, "diagram.png"), title=title)
    summary["wall_time_s"] = time.perf_counter() - wall
    rs.save_json(os.path.join(args.out, "bifurcations.json"), summary, indent=2)
    if args.json:
        print(json.dumps(summary))
    elif not args.quiet:
        hopf = summary["hopf"]
        kind = "subcritical" if hopf["subcritical"] else "supercritical"
        print(
            f"N = {args.bonds}, L_p/L = {args.persistence:g}, C/A = {args.twist_ratio:g}, "
            f"{parameters['hydrodynamics']}, {args.base} base (omega_c = {oc:.6g}, eq. 6)\n"
            f"Hopf point: omega = {hopf['parameter']:.6g} (omega/omega_c = {hopf['ratio']:.4f}),"
            f" chi_c = {hopf['chi']:.4g}; {kind} (l1 = {hopf['lyapunov']:.3g}/tau0)"
        )
        for f in summary["folds"]:
            print(
                f"fold: omega = {f['parameter']:.6g} (omega/omega_c = {f['ratio']:.4f}), "
                f"chi = {f['chi']:.4g}, M = {f['base_torque']:.5g}, "
                f"R/L = {f['end_radius'] / args.bonds:.3f}"
            )
        print(f"wrote {args.out}/diagram.png, branches.nc and bifurcations.json in "
              f"{summary['wall_time_s']:.0f} s")  # fmt: skip
    return 0


def _enable_compilation_cache():
    # Repeated commands reuse compiled code (e.g. the stability Jacobian).
    from ._compilation_cache import compilation_cache_dir, enable

    try:
        enable(compilation_cache_dir(), min_compile_time_secs=1.0)
    except (OSError, AttributeError):
        pass


def _run(args) -> int:
    import equinox as eqx

    import rodsde as rs

    point = rs.RunParameters(
        bonds=args.bonds,
        persistence=args.persistence,
        twist_ratio=args.twist_ratio,
        omega_ratio=args.omega_ratio,
        alpha=args.alpha,
        shape=args.shape,
        external_force=args.external_force,
        mobility="free_draining" if args.free_draining else "rotne_prager",
        base=args.base,
        temperature=1.0 if args.thermal else 0.0,
        seed=args.seed,
    )
    noise = _noise(args)
    params = point.reduced()
    physical = params.to_physical(args.bead_diameter, args.viscosity, args.thermal_energy)
    rod = point.rod()
    rod = eqx.tree_at(lambda r: r.noise, rod, noise)  # recorded in the results file
    y0 = point.initial_state(rod)
    config = rs.RunConfig(
        t_end=args.t_end,
        chunks=args.chunks,
        saves_per_chunk=args.saves_per_chunk,
        scheme=args.scheme,
        jacobian_every=args.jacobian_every,
        linear_solver=args.linear_solver,
        dt=args.dt,
        seed=args.seed,
        rtol=args.rtol,
        atol=args.rtol,
        turn_when=None if args.lab_frame else rs.RunConfig.turn_when,
    )
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "results.nc")
    attrs = dict(
        reduced=params.as_dict(),
        physical=physical.as_dict(),
        initial_shape=args.shape,
        alpha=args.alpha if args.shape == "arc" else 0.0,
        external_force=args.external_force,
        rodsde_version=rs.__version__,
    )
    omega_c = params.omega_c_theory

    def progress(rep):
        if not args.quiet:
            print(
                f"chunk {rep.chunk + 1}/{rep.chunks}  t = {rep.t:.4g} tau0 "
                f"(t omega_c = {rep.t * omega_c:.4g})  R/L = {rep.end_radius / args.bonds:.3e}"
                f"  chi = {rep.chi:.4g}  M = {rep.base_torque:.4g}  "
                f"[{rep.steps} steps, {rep.wall:.1f} s"
                + (f", frame turning at {rep.frame_rotation:.4g}]" if rep.frame_rotation else "]"),
                flush=True,
            )

    if not args.quiet:
        print(
            f"rodsde run: N = {args.bonds}, L_p/L = {args.persistence:g}, "
            f"omega/omega_c = {args.omega_ratio:g} (omega = {params.omega:.4g}), "
            f"{'thermal' if args.thermal else 'zero temperature'}, t_end = {args.t_end:g} tau0",
            flush=True,
        )
    wall = time.perf_counter()
    ds = rs.simulate(rod, y0, config, path, attrs=attrs, resume=args.resume, progress=progress)
    wall = time.perf_counter() - wall
    tail = max(1, len(ds["time"]) // 10)
    final = {
        name: float(ds[name].values[-1])
        for name in (
            "end_radius",
            "base_torque",
            "base_velocity",
            "extension",
            "energy_stretch",
            "energy_bend",
            "energy_twist",
        )
    }
    final["chi"] = float(np.mean(ds["chi"].values[-tail:]))
    final["end_radius_over_length"] = final["end_radius"] / args.bonds
    label = rs.classify(final["extension"], final["end_radius_over_length"])
    summary = dict(
        state=label,
        t_end=float(ds["time"].values[-1]),
        final=final,
        omega=params.omega,
        omega_c_theory=omega_c,
        omega_ratio=args.omega_ratio,
        wall_time_s=wall,
        results=path,
        parameters=attrs,
    )
    rs.save_json(os.path.join(args.out, "summary.json"), summary, indent=2)
    rs.plot_run(ds, os.path.join(args.out, "figure.png"), omega_c=omega_c)
    if not args.quiet:
        print(f"state: {label}; wrote {path}, summary.json and figure.png in {wall:.0f} s")
    if args.animate:
        movie = rs.animate(ds, os.path.join(args.out, "movie.mp4"), omega_c=omega_c)
        if not args.quiet:
            print(movie.describe())
    return 0


@contextlib.contextmanager
def _without_loader_noise():
    """Drop XLA:CPU's cache-loader complaint from stderr while the command runs.

    The loader reports every program read back from the compilation cache as built for
    another machine ("... could lead to execution errors such as SIGILL"), because it
    counts two LLVM tuning preferences (+prefer-no-gather, +prefer-no-scatter) as CPU
    features the host lacks (openxla/xla#44565). The cache is keyed on this machine's
    instruction set (`rodsde.compilation_cache_dir`), so the message is noise; every
    other line passes."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        read_end, write_end = os.pipe()
        os.dup2(write_end, 2)
        os.close(write_end)
    except OSError:  # no usable stderr descriptor: leave it alone
        yield
        return

    def relay():
        with os.fdopen(read_end, "rb") as lines:
            for line in lines:
                if b"cpu_aot_loader" not in line:
                    os.write(saved, line)

    thread = threading.Thread(target=relay, daemon=True)
    thread.start()
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)  # closes the pipe's last write end: the relay ends
        thread.join(timeout=5)
        os.close(saved)


def _labels(labels: dict) -> str:
    return ", ".join(
        f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in labels.items()
    )


def _sweep(args) -> int:
    import rodsde as rs

    spec = rs.load_spec(args.spec)
    store = args.store or os.path.splitext(args.spec)[0] + ".zarr"

    def progress(p):
        if not args.quiet:
            print(
                f"[{p.done + p.failed}/{p.total}] {_labels(p.labels)}: "
                f"{'FAILED ' if p.failed_point else ''}{p.outcome} ({p.wall_s:.1f} s); "
                f"elapsed {p.elapsed:.0f} s, ETA {p.eta:.0f} s",
                flush=True,
            )

    if not args.quiet:
        where = args.scheduler or f"a local cluster of {args.workers or usable_cores()} workers"
        print(f"rodsde sweep: {spec.grid.size} points ({' x '.join(map(str, spec.grid.shape))} "
              f"{', '.join(spec.grid.dims)}), {spec.protocol.kind} protocol, store {store}, "
              f"on {where}", flush=True)  # fmt: skip
    wall = time.perf_counter()
    ds = rs.run_sweep(
        spec,
        store,
        workers=args.workers,
        scheduler=args.scheduler,
        retry_failed=args.retry_failed,
        progress=progress,
        connect_timeout=args.connect_timeout,
        compilation_cache=True,  # each worker's rodsde.compilation_cache_dir()
    )
    done, failed = int((ds["status"] == 1).sum()), int((ds["status"] == 2).sum())
    skipped = int((ds["status"] == 3).sum())  # carried on from a failed or unfolded point
    if not args.quiet:
        also = f", {skipped} skipped" if skipped else ""
        print(f"{done} done, {failed} failed{also} of {spec.grid.size} points in {store} "
              f"({time.perf_counter() - wall:.0f} s)")  # fmt: skip
    if failed:
        print(f"rodsde sweep: {failed} points failed; their messages are in the variable "
              f"'error' of {store} (--retry-failed runs them again).", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)  # this program computes in float64
    try:
        if args.command == "run":
            args = _choose(args)
        if hasattr(args, "bonds"):
            dense = True  # checked before any JAX work, as `simulate` checks it
            if args.command == "run":
                dense = forms_dense_matrices(
                    args.thermal, args.scheme, _noise(args), args.linear_solver
                )
            check_memory(args.bonds, dense=dense)
        _enable_compilation_cache()
        with _without_loader_noise():
            if args.command == "sweep":
                return _sweep(args)
            if args.command == "run":
                return _run(args)
            if args.command == "critical":
                return _critical(args)
            if args.command == "branch":
                return _branch(args)
            if args.command == "animate":
                return animate_command(args)
            if args.command == "export":
                return export_command(args)
    except (ValueError, RuntimeError, OSError) as err:
        print(f"rodsde {args.command}: error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
