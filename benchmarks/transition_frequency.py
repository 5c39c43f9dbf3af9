"""Benchmark: omega* of Fig. 1(f) from the linearly implicit scheme against small-step
Euler-Maruyama, and the wall time each needs.

Cases: N = 10, C/A = 2, Rotne-Prager, clamped base, k_BT = 1, at L_p/L = 1e3 (stiff: the
implicit scheme's regime) and/or 10 (flexible: its thermal displacements are large); the
protocol of `studies/fig1f_transition_frequency.py --quick`, run by `rodsde.run_ensemble`
(omega raised by
omega_c/100 every hold of 300 x 0.8/omega_c, from 1.12 resp. 0.88 omega_c; omega* at
the fold of the smoothed extension), `--seeds` seeds per scheme in one vmapped batch.

- implicit: `LinearlyImplicitEulerMaruyama` at dt = 0.8/omega_c (the study's step).
- explicit: `GeometricEulerMaruyama` at dt = 0.8/omega_c / m, with the integer m chosen
  so that dt <= `--safety` x `rodsde.max_stable_step` (0.5 by default).
- optional step checks: the implicit scheme at dt / m (`--implicit-refine m ...`) and
  the explicit one at half its step (`--explicit-half-step`).

Both schemes integrate the same holds, frames and fold test, so they differ only in
the step and the noise realisation: omega* is compared as a distribution over seeds
(mean and standard error, and the difference of the means with its standard error).
Wall times are `time.perf_counter` seconds of the whole ramp of every seed, Python
bookkeeping included, after a warm-up call that compiles the integrator for the same
shapes (its time, compilation plus one chunk, is reported separately). The load
average is recorded.

- optional Jacobian reuse: the implicit scheme at dt with its Jacobian kept for k steps
  (`--jacobian-every k ...`), with the same seeds as the plain implicit run, so that
  omega* is also compared seed by seed (the same noise realisation).

Usage: python benchmarks/transition_frequency.py [--persistence-ratio 1000 10]
       [--seeds 8] [--implicit-refine 4] [--explicit-half-step] [--jacobian-every 8]
"""

import argparse
import dataclasses
import json
import math
import os
import time
from pathlib import Path

import jax
import numpy as np

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent
HOLD, N_BONDS = 300, 10  # hold in units of 0.8/omega_c; N
# L_p/L -> first level omega_0/omega_c: a few levels below the fold seen at that stiffness
STARTS = {1000.0: 1.12, 10.0: 0.88}


@dataclasses.dataclass(frozen=True)
class Case:
    ratio: float
    start: float


DT_OMEGA, STEP, LEVELS = 0.8, 0.01, 40  # the unit step 0.8/omega_c; omega_c/100 per hold
CHUNK, SAVE_EVERY, FOLD_WINDOW, AFTER = 100, 5, 20, 100  # in unit steps


def _members(case: Case, seeds: int, refine: int) -> tuple[list, float]:
    """One ramp per seed, integrated at dt = 0.8/omega_c / refine; and the unit step."""
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, case.ratio, 1.0)
    unit = DT_OMEGA / params.omega_c_theory
    omegas = params.omega_c_theory * (case.start + STEP * np.arange(LEVELS))
    rod = rs.Rod.from_reduced(params, thermal=True, drive=rs.StepDrive(omegas, HOLD * unit))
    y0 = rs.twirling_state(rod)
    steps = LEVELS * HOLD * refine
    members = [
        rs.Member(rod, y0, jax.random.PRNGKey(s), unit / refine, steps) for s in range(seeds)
    ]
    return members, params.omega_c_theory


def _run(members, explicit: bool, refine: int, every: int = 1):
    solver = (
        rs.GeometricEulerMaruyama()
        if explicit
        else rs.LinearlyImplicitEulerMaruyama(jacobian_every=every)
    )
    stop = rs.FoldStop(window=FOLD_WINDOW, after_steps=AFTER * refine)
    return (
        rs.run_ensemble(
            members,
            chunk_steps=CHUNK * refine,
            save_every=SAVE_EVERY * refine,
            solver=solver,
            stop=stop,
        ),
        solver,
        stop,
    )


def run_scheme(case, seeds: int, explicit: bool, refine: int, every: int = 1) -> dict:
    """omega* per seed and wall times for one scheme at dt = 0.8/omega_c / refine (the
    implicit one with its Jacobian kept for `every` steps)."""
    members, omega_c = _members(case, seeds, refine)
    # One chunk first, with the run's shapes and static arguments, so that the timed run
    # does not include the compilation.
    start = time.perf_counter()
    warm = [rs.Member(m.rod, m.y0, m.key, m.dt, CHUNK * refine) for m in members]
    _run(warm, explicit, refine, every)
    warm = time.perf_counter() - start
    start = time.perf_counter()
    runs, solver, stop = _run(members, explicit, refine, every)
    wall = time.perf_counter() - start
    stars = []
    for r in runs:
        fold = stop.fold_frame(r.observables.extension)
        stars.append(np.nan if fold is None else r.observables.omega[fold] / omega_c)
    stars = np.array(stars, dtype=float)
    steps = sum(r.steps for r in runs)
    return dict(
        solver=type(solver).__name__,
        jacobian_every=None if explicit else every,
        dt=members[0].dt,
        steps_per_unit=refine,
        omega_star_ratio=stars.tolist(),
        censored=int(np.sum(~np.isfinite(stars))),
        mean=float(np.nanmean(stars)),
        sem=float(np.nanstd(stars, ddof=1) / math.sqrt(np.sum(np.isfinite(stars)))),
        trajectory_steps=int(steps),
        warmup_wall_s=warm,
        wall_s=wall,
        trajectory_steps_per_s=steps / wall,
    )


def compare(case: Case, seeds: int, safety: float, implicit_refine, explicit_half, every=()):
    """Implicit at dt, explicit at dt/m (<= safety x limit), the step checks, and the
    implicit scheme with its Jacobian kept for k steps for each k in `every`."""
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, case.ratio, 1.0)
    rod = rs.Rod.from_reduced(params, thermal=True)
    limit = rs.max_stable_step(rod, rs.twirling_state(rod))
    unit = DT_OMEGA / params.omega_c_theory
    refine = math.ceil(unit / (safety * limit))
    runs = dict(implicit=run_scheme(case, seeds, False, 1))
    runs["explicit"] = run_scheme(case, seeds, True, refine)
    for m in implicit_refine:
        runs[f"implicit_dt/{m}"] = run_scheme(case, seeds, False, m)
    if explicit_half:
        runs["explicit_dt/2"] = run_scheme(case, seeds, True, 2 * refine)
    for k in every:
        run = run_scheme(case, seeds, False, 1, k)
        # The same seeds as the plain implicit run, hence the same noise: compare per seed.
        diff = np.array(run["omega_star_ratio"]) - np.array(runs["implicit"]["omega_star_ratio"])
        diff = diff[np.isfinite(diff)]
        run["paired_minus_implicit"] = float(diff.mean())
        run["paired_minus_implicit_sem"] = float(diff.std(ddof=1) / math.sqrt(len(diff)))
        run["wall_over_implicit"] = run["wall_s"] / runs["implicit"]["wall_s"]
        runs[f"implicit_jacobian_every_{k}"] = run
    ref = runs["explicit"]
    for name, r in runs.items():
        r["mean_minus_explicit"] = r["mean"] - ref["mean"]
        r["mean_minus_explicit_sem"] = math.hypot(r["sem"], ref["sem"])
        r["wall_over_explicit"] = r["wall_s"] / ref["wall_s"]
        print(f"L_p/L = {case.ratio:g}, {name}: {json.dumps(r)}", flush=True)
    return dict(
        persistence_ratio=case.ratio,
        start_ratio=case.start,
        hold_units=HOLD,
        hold_time=HOLD * unit,
        seeds=seeds,
        max_stable_step=limit,
        implicit_dt_over_limit=unit / limit,
        explicit_dt_over_limit=unit / refine / limit,
        # thermal displacement of a free bead per implicit step, in bond lengths
        implicit_displacement=math.sqrt(2 * unit),
        runs=runs,
        speedup=ref["wall_s"] / runs["implicit"]["wall_s"],
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--safety", type=float, default=0.5)
    parser.add_argument(
        "--persistence-ratio",
        type=float,
        nargs="+",
        default=[1000.0],
        choices=sorted(STARTS),
        help="L_p/L of the cases",
    )
    parser.add_argument(
        "--implicit-refine",
        type=int,
        nargs="*",
        default=[],
        help="also run the implicit scheme at dt / m for each m given",
    )
    parser.add_argument(
        "--explicit-half-step", action="store_true", help="also run EM at half its step"
    )
    parser.add_argument(
        "--jacobian-every",
        type=int,
        nargs="*",
        default=[],
        help="also run the implicit scheme with its Jacobian kept for k steps, for each k",
    )
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "transition_frequency.json"))
    args = parser.parse_args(argv)
    if args.seeds < 2:
        parser.error(f"--seeds must be >= 2 (a standard error is reported), got {args.seeds}")
    if not 0 < args.safety <= 1:
        parser.error(f"--safety must be in (0, 1], got {args.safety}")
    if any(m < 1 for m in args.implicit_refine):
        parser.error("--implicit-refine values must be integers >= 1")
    if any(k < 1 for k in args.jacobian_every):
        parser.error("--jacobian-every values must be integers >= 1")
    cases = [
        compare(
            Case(r, STARTS[r]),
            args.seeds,
            args.safety,
            args.implicit_refine,
            args.explicit_half_step,
            args.jacobian_every,
        )
        for r in args.persistence_ratio
    ]
    result = dict(n_bonds=N_BONDS, cases=cases, load_average_1_5_15min=list(os.getloadavg()))
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
