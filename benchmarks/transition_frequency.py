"""Benchmark: omega* of Fig. 1(f) from the linearly implicit scheme against small-step
Euler-Maruyama, and the wall time each needs.

Case: N = 10, L_p/L = 10, C/A = 2, Rotne-Prager, clamped base, k_BT = 1; the protocol of
`studies/fig1f_transition_frequency.py --quick` at that stiffness (ramp from 0.88
omega_c, raised by omega_c/100 every hold of 300 x 0.8/omega_c = 9.0 tau0, omega* at the
fold of the smoothed extension), `--seeds` seeds per scheme in one vmapped batch.

- implicit: `LinearlyImplicitEulerMaruyama` at dt = 0.8/omega_c (the study's step).
- explicit: `GeometricEulerMaruyama` at dt = 0.8/omega_c / m, with the integer m chosen
  so that dt <= `--safety` x `rodsde.max_stable_step` (0.5 by default).

Both schemes integrate the same holds, frames and fold test, so they differ only in
the step and the noise realisation: omega* is compared as a distribution over seeds
(mean, standard error, and the difference of the means over its standard error).
Wall times are `time.perf_counter` seconds of the whole ramp of every seed, after a
warm-up call that compiles the integrator (its time is reported separately), on
whatever the machine offers; the load average is recorded.

Usage: python benchmarks/transition_frequency.py [--seeds 8] [--out benchmarks/...]
"""

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import time
from pathlib import Path

import numpy as np

import rodsde as rs


ROOT = Path(__file__).resolve().parent.parent
HOLD, N_BONDS = 300, 10  # hold in units of 0.8/omega_c; N
# L_p/L -> first level omega_0/omega_c: a few levels below the fold seen at that stiffness
STARTS = {1000.0: 1.12, 10.0: 0.88}


@dataclasses.dataclass(frozen=True)
class Case:
    ratio: float
    start: float


def _study():
    path = ROOT / "studies" / "fig1f_transition_frequency.py"
    spec = importlib.util.spec_from_file_location("fig1f_transition_frequency", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _config(study, case, seeds: int, explicit: bool, refine: int, levels: int = 40):
    return study.Config(
        n_bonds=N_BONDS,
        jobs=tuple(study.Job(case.ratio, s, HOLD, case.start) for s in range(seeds)),
        chunk_steps=100,
        save_every=5,
        slots=seeds,
        levels=levels,
        after_steps=100,
        compute_omega_c=False,
        series_ratio=case.ratio,
        explicit=explicit,
        refine=refine,
    )


def run_scheme(study, case, seeds: int, explicit: bool, refine: int) -> dict:
    """omega* per seed and wall times for one scheme at dt = 0.8/omega_c / refine."""
    quiet = lambda *_: None  # noqa: E731
    start = time.perf_counter()
    # one level per seed: compiles the vmapped integrator for exactly these shapes
    study.run_jobs(_config(study, case, seeds, explicit, refine, 1), progress=quiet)
    warm = time.perf_counter() - start
    config = _config(study, case, seeds, explicit, refine)
    start = time.perf_counter()
    jobs = study.run_jobs(config, progress=quiet)
    wall = time.perf_counter() - start
    stars = np.array([j["omega_star_ratio"] for j in jobs], dtype=float)
    units = sum(len(j["series"]["t"]) - 1 for j in jobs) * config.save_every
    solver, per_unit = study.scheme(config)
    return dict(
        solver=type(solver).__name__,
        dt=jobs[0]["dt"] / per_unit,
        steps_per_unit=per_unit,
        omega_star_ratio=stars.tolist(),
        censored=int(np.sum(~np.isfinite(stars))),
        mean=float(np.nanmean(stars)),
        sem=float(np.nanstd(stars, ddof=1) / math.sqrt(np.sum(np.isfinite(stars)))),
        trajectory_steps=int(units * per_unit),
        warmup_wall_s=warm,
        wall_s=wall,
        trajectory_steps_per_s=units * per_unit / wall,
    )


def compare(study, case: Case, seeds: int, safety: float, implicit_refine, explicit_half):
    """Implicit at dt, explicit at dt/m (<= safety x limit), and the step checks."""
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, case.ratio, 1.0)
    rod = rs.Rod.from_reduced(params, thermal=True)
    limit = rs.max_stable_step(rod, rs.twirling_state(rod))
    unit = study.DT_OMEGA / params.omega_c
    refine = math.ceil(unit / (safety * limit))
    runs = dict(implicit=run_scheme(study, case, seeds, False, 1))
    runs["explicit"] = run_scheme(study, case, seeds, True, refine)
    for m in implicit_refine:
        runs[f"implicit_dt/{m}"] = run_scheme(study, case, seeds, False, m)
    if explicit_half:
        runs["explicit_dt/2"] = run_scheme(study, case, seeds, True, 2 * refine)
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
        implicit_kick=math.sqrt(2 * unit),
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
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "transition_frequency.json"))
    args = parser.parse_args(argv)
    if args.seeds < 2:
        parser.error(f"--seeds must be >= 2 (a standard error is reported), got {args.seeds}")
    if not 0 < args.safety <= 1:
        parser.error(f"--safety must be in (0, 1], got {args.safety}")
    if any(m < 1 for m in args.implicit_refine):
        parser.error("--implicit-refine values must be integers >= 1")
    study = _study()
    cases = [
        compare(
            study,
            Case(r, STARTS[r]),
            args.seeds,
            args.safety,
            args.implicit_refine,
            args.explicit_half_step,
        )
        for r in args.persistence_ratio
    ]
    result = dict(n_bonds=N_BONDS, cases=cases, load_average_1_5_15min=list(os.getloadavg()))
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
