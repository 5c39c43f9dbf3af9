"""Benchmark: solver steps and wall time per tau0 of the steady overwhirled rod, in the
lab frame against the frame that turns with it (`rodsde.follow`).

The default case: N = 30, L_p/L = 1e3, omega = 1.2 omega_c, Rotne-Prager, clamped base,
T = 0. The rod is first followed from a 0.02 rad arc until it has been folded for two
chunks of 0.5 tau0, then run on to t = 10 tau0, where it whirls steadily (chi = 53
rad/tau0). From that state both variants integrate the same `--span` (tau0) in chunks of
1 tau0 at rtol = atol = 1e-6, alternating `--repeats` times, so that their ratio holds up
when the machine load changes. The turning and the lab solves share one compiled program
(the frame's rate is a traced argument), compiled before anything is timed. Reported:
steps and wall seconds per tau0 (best of the repeats), their ratios, the agreement of
the final states' R, chi and M, and the load average.

    python benchmarks/follow_rotation.py [--span 2] [--repeats 3]
"""

import argparse
import json
import os
import time
from pathlib import Path

import jax
import numpy as np

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent


def overwhirled(rod, y0) -> tuple[float, np.ndarray, float]:
    """(t, state, accumulated end azimuth) of the steady overwhirled rod at t = 10."""
    run = rs.collect(rs.follow(rod, y0, duration=10.0, chunk_time=0.5, saves_per_chunk=1))
    return float(run.ts[-1]), run.ys[-1], float(run.observables.end_azimuth[-1])


def timed(rod, t0, y, phi, span, turn_when):
    start = time.perf_counter()
    chunks = list(
        rs.follow(
            rod,
            y,
            duration=span,
            chunk_time=1.0,
            t0=t0,
            end_azimuth=phi,
            turn_when=turn_when,
        )
    )
    wall = time.perf_counter() - start
    last = chunks[-1].observables
    return dict(
        steps=sum(c.num_steps for c in chunks),
        wall_s=wall,
        end_radius=float(last.end_radius[-1]),
        chi=float(np.mean(last.chi)),
        base_torque=float(last.base_torque[-1]),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--span", type=float, default=2.0, help="tau0 timed per variant")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "follow_rotation.json"))
    args = parser.parse_args(argv)
    if not args.span >= 1 or args.repeats < 1:
        parser.error("--span must be >= 1 (tau0) and --repeats >= 1")
    params = rs.ReducedParameters.from_omega_ratio(30, 1e3, 1.2)
    rod = rs.Rod.from_reduced(params)
    load_before = os.getloadavg()
    t0, y, phi = overwhirled(rod, rs.arc(rod, 0.02))
    timed(rod, t0, y, phi, 1.0, None)  # compiles the chunk solve for both variants
    runs = dict(turning=[], lab=[])
    for _ in range(args.repeats):
        runs["turning"].append(timed(rod, t0, y, phi, args.span, rs.RunConfig.turn_when))
        runs["lab"].append(timed(rod, t0, y, phi, args.span, None))
    best = {name: min(rs_, key=lambda r: r["wall_s"]) for name, rs_ in runs.items()}
    per_tau = {
        name: dict(
            steps_per_tau0=r["steps"] / args.span,
            wall_s_per_tau0=r["wall_s"] / args.span,
            wall_s_per_step=r["wall_s"] / r["steps"],
        )
        for name, r in best.items()
    }
    turning, lab = best["turning"], best["lab"]
    result = dict(
        case=dict(n_bonds=30, persistence_ratio=1e3, omega_ratio=1.2, t_start=t0),
        span_tau0=args.span,
        repeats=args.repeats,
        per_tau0=per_tau,
        lab_over_turning_steps=lab["steps"] / turning["steps"],
        lab_over_turning_wall=lab["wall_s"] / turning["wall_s"],
        relative_difference=dict(
            (k, abs(turning[k] - lab[k]) / abs(lab[k]))
            for k in ("end_radius", "chi", "base_torque")
        ),
        runs=runs,
        load_average_1_5_15min=dict(before=list(load_before), after=list(os.getloadavg())),
    )
    rs.save_json(args.out, result)
    print(
        json.dumps(
            {
                k: result[k]
                for k in (
                    "per_tau0",
                    "lab_over_turning_steps",
                    "lab_over_turning_wall",
                    "relative_difference",
                )
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
