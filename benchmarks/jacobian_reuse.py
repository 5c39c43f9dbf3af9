"""Benchmark: the linearly implicit step with its Jacobian kept for k steps
(`LinearlyImplicitEulerMaruyama(jacobian_every=k)`): cost per step, and what it does
to the zero-temperature dynamics at large steps.

Case: the default run (N = 30, L_p/L = 1e3, omega = 1.2 omega_c, Rotne-Prager, clamped,
from an arc of 0.02 rad), noise off, integrated for 10 tau0 at fixed steps
dt = 1e-3, 5e-4, 2.5e-4 tau0 (357, 179, 89 times the explicit limit) with k = 1 (a
Jacobian and an LU factorisation every step), and larger k. Per run: the growth rate
Gamma of R/L between 0.02 and 0.2, the time R/L first exceeds 0.5 (the fold), and the
mean crankshaft frequency chi and base torque M over 8-10 tau0 (the overwhirled
state). The accepted reference is the converged Kvaerno5 run of docs/solvers.md
(Gamma 0.7376, chi 53.11, M 9930, fold at 6.0).

Cost: trajectory-steps/s of the thermal step (k_BT = 1, the automatic implicit step)
at batch 1 and 64 for each k, in one run, as a ratio to k = 1 and to the explicit
step (`GeometricEulerMaruyama`) timed alongside; the load average is recorded.

Usage: python benchmarks/jacobian_reuse.py [--every 1 4 16] [--steps 200]
"""

import argparse
import os
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from engine import best

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent
N_BONDS, PERSISTENCE, OMEGA_RATIO, T_END = 30, 1e3, 1.2, 10.0
STEPS = (1e-3, 5e-4, 2.5e-4)


def dynamics(rod, y0, dt, every, saves=400):
    """Integrate to T_END in one solve; the observables of the run and its wall time
    (compilation included)."""
    solver = rs.LinearlyImplicitEulerMaruyama(jacobian_every=every)
    n = int(round(T_END / dt))
    start = time.perf_counter()
    sol = rs.solve_thermal(
        rod,
        y0,
        jnp.asarray(0.0),
        n,
        jnp.asarray(dt),
        jr.PRNGKey(0),
        save_every=n // saves,
        solver=solver,
    )
    ts, ys, az = (np.asarray(x) for x in (sol.ts, sol.ys, sol.end_azimuth))
    wall = time.perf_counter() - start
    obs = rs.observables(rod, jnp.asarray(ts), jnp.asarray(ys), jnp.asarray(az))
    radius = np.asarray(obs.end_radius) / N_BONDS
    late = ts > T_END - 2.0
    fold = rs.first_crossing(radius, 0.5, below=False)
    return dict(
        gamma=rs.exponential_rate(ts, radius, 0.02, 0.2)[0],
        fold_time=None if fold is None else float(ts[fold]),
        chi=float(np.mean(np.asarray(obs.chi)[late])),
        base_torque=float(np.mean(np.asarray(obs.base_torque)[late])),
        finite=bool(np.isfinite(ys).all()),
        wall_s=wall,
    )


def throughput(rod, y0, solver, dt, n, batch, repeats):
    keys = jr.split(jr.PRNGKey(1), batch)

    @eqx.filter_jit
    def solve(keys):
        def one(key):
            sol = rs.solve_thermal(
                rod, y0, 0.0, n, jnp.asarray(dt), key, save_every=n, solver=solver
            )
            return sol.ys

        return one(keys[0]) if batch == 1 else jax.vmap(one)(keys)

    solve(keys).block_until_ready()
    return batch * n / best(lambda: solve(keys).block_until_ready(), repeats)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--every", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--steps", type=int, default=200, help="steps per timed solve")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--dt", type=float, nargs="+", default=list(STEPS), help="fixed steps")
    parser.add_argument("--skip-cost", action="store_true")
    parser.add_argument("--skip-dynamics", action="store_true")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "jacobian_reuse.json"))
    args = parser.parse_args(argv)
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, PERSISTENCE, OMEGA_RATIO)
    load = [os.getloadavg()]

    thermal = rs.Rod.from_reduced(params, thermal=True)
    y_bent = rs.arc(thermal, 0.3)
    dt = rs.choose_thermal_step(thermal, y_bent, "implicit").dt
    dt_explicit = 0.5 * rs.max_stable_step(thermal, y_bent)
    cost = {}
    for batch in () if args.skip_cost else (1, 64):
        rate = throughput(
            thermal,
            y_bent,
            rs.GeometricEulerMaruyama(),
            dt_explicit,
            args.steps,
            batch,
            args.repeats,
        )
        cost[f"explicit batch {batch}"] = dict(trajectory_steps_per_s=rate)
        print(f"explicit batch {batch:3d}: {1e6 / rate:7.1f} us per trajectory-step", flush=True)
        for every in args.every:
            solver = rs.LinearlyImplicitEulerMaruyama(jacobian_every=every)
            r = throughput(thermal, y_bent, solver, dt, args.steps, batch, args.repeats)
            cost[f"implicit k={every} batch {batch}"] = dict(trajectory_steps_per_s=r)
            print(f"implicit k={every:2d} batch {batch:3d}: {1e6 / r:7.1f} us", flush=True)
    for batch in () if args.skip_cost else (1, 64):
        explicit = cost[f"explicit batch {batch}"]["trajectory_steps_per_s"]
        plain = cost[f"implicit k={args.every[0]} batch {batch}"]["trajectory_steps_per_s"]
        for every in args.every:
            entry = cost[f"implicit k={every} batch {batch}"]
            entry["cost_over_explicit"] = explicit / entry["trajectory_steps_per_s"]
            entry[f"cost_over_k={args.every[0]}"] = plain / entry["trajectory_steps_per_s"]
    load.append(os.getloadavg())

    runs = []
    if not args.skip_dynamics:
        rod = rs.Rod.from_reduced(params)
        y0 = rs.arc(rod, 0.02)
        for step in args.dt:
            for every in args.every:
                result = dict(dt=step, jacobian_every=every, **dynamics(rod, y0, step, every))
                runs.append(result)
                print(
                    "dt {dt:.2e} k {jacobian_every:2d}: Gamma {gamma:.4f} chi {chi:.2f} "
                    "M {base_torque:.0f} fold {fold_time} ({wall_s:.0f} s)".format(**result),
                    flush=True,
                )
        load.append(os.getloadavg())

    result = dict(
        case=dict(
            n_bonds=N_BONDS,
            persistence_ratio=PERSISTENCE,
            omega_ratio=OMEGA_RATIO,
            thermal_dt=dt,
            explicit_dt=dt_explicit,
        ),
        clock="wall time (perf_counter), best of repeats, compilation excluded",
        cost=cost,
        dynamics=runs,
        reference_kvaerno5=dict(gamma=0.7376, chi=53.11, base_torque=9930, fold_time=6.0),
        load_average=load,
        cpu_count=os.cpu_count(),
    )
    rs.save_json(args.out, result, indent=2)


if __name__ == "__main__":
    main()
