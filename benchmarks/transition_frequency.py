"""Benchmark: omega* of Fig. 1(f) from the linearly implicit scheme against small-step
Euler-Maruyama, and the wall time each needs.

Cases: N = 10, C/A = 2, Rotne-Prager, clamped base, k_BT = 1, at L_p/L = 1e3 (stiff: the
implicit scheme's regime) and/or 10 (flexible: its thermal kicks are large); the
protocol of `studies/fig1f_transition_frequency.py --quick` (omega raised by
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

Usage: python benchmarks/transition_frequency.py [--persistence-ratio 1000 10]
       [--seeds 8] [--implicit-refine 4] [--explicit-half-step]
"""

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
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


def warm_up(study, config):
    """One call of the study's integrator with the shapes and static arguments of the
    run, so that the timed run does not include its compilation."""
    solver, refine = study.scheme(config)
    rods, ys, dts = [], [], []
    for job in config.jobs:
        rod, dt = study.make_rod(config.n_bonds, job, config.levels)
        rods.append(rod)
        ys.append(rs.twirling_state(rod))
        dts.append(dt / refine)
    keys = jnp.stack([jax.random.PRNGKey(job.seed) for job in config.jobs])
    out = study.advance(
        study._stack(rods),
        jnp.stack(ys),
        jnp.zeros(len(dts)),
        jnp.asarray(dts),
        keys,
        config.chunk_steps * refine,
        config.save_every * refine,
        solver,
    )
    jax.block_until_ready(out)


def run_scheme(study, case, seeds: int, explicit: bool, refine: int) -> dict:
    """omega* per seed and wall times for one scheme at dt = 0.8/omega_c / refine."""
    quiet = lambda *_: None  # noqa: E731
    config = _config(study, case, seeds, explicit, refine)
    start = time.perf_counter()
    warm_up(study, config)
    warm = time.perf_counter() - start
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
