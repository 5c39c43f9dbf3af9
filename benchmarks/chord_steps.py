"""Benchmark: the cost of a zero-temperature step with `rodsde.ChordKvaerno5`, with and
without the Jacobian kept across steps, beside Diffrax's Kvaerno5 with Newton stages
(the previous default), all timed alternately in one process.

Two cases at N = 30, L_p/L = 1e3, omega = 1.2 omega_c:

- `bent`: 1 tau0 of the overwhirled rod in the frame turning with it (rtol = atol =
  1e-5), from the state the default run reaches after 4 tau0 (`rodsde.follow`);
- `growth`: the first 2 tau0 of the default run in the lab (rtol = atol = 1e-6), from
  an arc of 0.02 rad.

Per case and solver: steps, best wall time of `--repeats` (compilation excluded), ms per
step, and the final state's distance from the Newton run's; the load average before and
after.

    python benchmarks/chord_steps.py [--repeats 7]
"""

import argparse
import os
import time
from pathlib import Path

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

import rodsde as rs
from rodsde._solve import _implicit_drift


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent
SOLVERS = {
    "newton": lambda tol: dfx.Kvaerno5(root_finder=optx.Newton(rtol=1e-2, atol=1e-2, kappa=1e-2)),
    "chord": lambda tol: rs.ChordKvaerno5(rtol=tol, atol=tol),
    "chord, no kept J": lambda tol: rs.ChordKvaerno5(rtol=tol, atol=tol, keep_jacobian=False),
}


def _solve(rod, y0, span, tol, frame, solver):
    controller = dfx.PIDController(rtol=tol, atol=tol, pcoeff=0.3, icoeff=0.4)
    return dfx.diffeqsolve(
        dfx.ODETerm(_implicit_drift), solver, 0.0, span, 1e-3, y0, args=(rod, frame),
        stepsize_controller=controller, max_steps=20_000, throw=False,
    )  # fmt: skip


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "chord_steps.json"))
    args = parser.parse_args(argv)
    rod = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(30, 1e3, 1.2))
    start = rs.twirling_state(rod, rs.arc(rod, 1.5))
    last = list(rs.follow(rod, start, duration=4.0, chunk_time=1.0, rtol=1e-5, atol=1e-5))[-1]
    cases = {
        "bent": (jnp.asarray(last.ys[-1]), 1.0, 1e-5, float(last.frame_rotation)),
        "growth": (rs.arc(rod, 0.02), 2.0, 1e-6, 0.0),
    }
    result = dict(load_before=os.getloadavg(), cases={})
    for case, (y0, span, tol, frame) in cases.items():
        runs = {
            name: jax.jit(lambda y, s=make(tol): _solve(rod, y, span, tol, frame, s))
            for name, make in SOLVERS.items()
        }
        sols = {name: jax.block_until_ready(run(y0)) for name, run in runs.items()}
        best = dict.fromkeys(runs, np.inf)
        for _ in range(args.repeats):
            for name, run in runs.items():
                tick = time.perf_counter()
                jax.block_until_ready(run(y0).ys)
                best[name] = min(best[name], time.perf_counter() - tick)
        end = np.asarray(sols["newton"].ys[-1])
        result["cases"][case] = {
            name: dict(
                steps=int(sols[name].stats["num_steps"]),
                best_s=best[name],
                ms_per_step=1e3 * best[name] / int(sols[name].stats["num_steps"]),
                max_distance_from_newton=float(np.abs(np.asarray(sols[name].ys[-1]) - end).max()),
            )
            for name in runs
        }
        for name, r in result["cases"][case].items():
            print(f"{case:6s} {name:17s} {r['steps']:4d} steps {r['ms_per_step']:6.2f} ms/step")
    result["load_after"] = os.getloadavg()
    rs.save_json(args.out, result, indent=2)


if __name__ == "__main__":
    main()
