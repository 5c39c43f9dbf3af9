"""Where a thermal step's time goes, against the linear-algebra floor timed alongside.

Case: as `benchmark.py` (N = 30 bonds, L_p/L = 1e3, omega/omega_c = 1.2, Rotne-Prager,
clamped base, k_BT = 1, the twirling twist profile on a 0.3 rad arc). Every figure is
the best of `--repeats` timed loops (wall clock, `time.perf_counter`), compilation
excluded, and is reported beside baselines timed in the same run (the load average
is recorded; compare ratios, not absolute times, between runs):

- `floor_lapack_us`: NumPy/LAPACK Cholesky of the 93 x 93 Rotne-Prager matrix plus one
  matrix-vector product (the cost a thermal step cannot go below);
- `numpy_step_us`: one step of the plain NumPy model (`numpy_model.numpy_step`).

Rows:

- `pieces_us`: each piece of `GeometricEulerMaruyama`'s step alone, in a jitted
  `fori_loop` whose state feeds back 1e-30 x the output (so nothing is dropped): the
  mobility build, the noise G dW, the forces, the drift rates (forces + mu_eff F), the
  Ito drift, the transport twist and the deterministic drift.
- `steps`: trajectory-steps per second of `solve_thermal` for both schemes at batch 1
  (one trajectory, no vmap), 8 and 64 (vmapped over keys), and the per-step time
  relative to the floor; the implicit scheme with a Jacobian every step and, as `implicit
  k=K`, with its Jacobian kept for `rodsde.JACOBIAN_EVERY` steps.
- `program_size`: jaxpr equations and optimised HLO instructions of the drift and of one
  explicit step (the compile time grows with them).

    python benchmarks/engine.py [--steps 400] [--repeats 3] [--out benchmarks/engine.json]
"""

import argparse
import json
import os
import time
from pathlib import Path

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import scipy.linalg as sl
from numpy_model import numpy_step, NumpyModel

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


N_BONDS, PERSISTENCE, OMEGA_RATIO, ARC = 30, 1e3, 1.2, 0.3


def best(fn, repeats):
    """Smallest wall time (s) of `repeats` calls of `fn` (which blocks until done)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def lapack_floor_us(mu, repeats=3):
    """The floor (us): a LAPACK Cholesky of the mobility `mu` plus one product, best of
    `repeats` loops of 2000."""
    v = np.ones(mu.shape[0])
    loop = lambda: [sl.cholesky(mu, lower=True, check_finite=False) @ v for _ in range(2000)]  # noqa: E731
    return 1e6 * best(loop, repeats) / 2000


def loop_time(f, y0, n, repeats):
    """Wall seconds per evaluation of `f(y)` inside one jitted loop of `n`."""

    @jax.jit
    def run(y):
        def body(_, y):
            leaves = jax.tree_util.tree_leaves(f(y))
            return y + 1e-30 * sum(jnp.sum(x) for x in leaves)

        return jax.lax.fori_loop(0, n, body, y)

    run(y0).block_until_ready()
    return best(lambda: run(y0).block_until_ready(), repeats) / n


def program_size(f, y0):
    eqns = len(jax.make_jaxpr(f)(y0).jaxpr.eqns)
    hlo = jax.jit(f).lower(y0).compile().as_text()
    return dict(jaxpr_equations=eqns, hlo_instructions=hlo.count(" = "))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=400, help="thermal steps per timed solve")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).with_name("engine.json")))
    args = p.parse_args(argv)

    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, PERSISTENCE, OMEGA_RATIO)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y0 = rs.twirling_state(rod, rs.arc(rod, ARC))
    n3 = 3 * rod.n_beads
    t0 = jnp.asarray(0.0)
    dt = 0.5 * float(rs.max_stable_step(rod, y0))
    drift = rs.RodDrift(rod)
    path = rs.StepBrownianPath((rod.noise_size,), jr.PRNGKey(0), dt)
    terms = dfx.MultiTerm(drift, rs.RodNoise(rod, path))
    reps = args.repeats

    def positions(y):
        return y[:n3].reshape(-1, 3)

    # Baselines.
    mu = np.asarray(rs.rotne_prager(positions(y0)))
    lapack = lapack_floor_us(mu, reps) * 1e-6
    model = NumpyModel.from_rod(rod)
    y_np = np.asarray(y0)
    dws = np.sqrt(dt) * np.random.default_rng(0).standard_normal((200, rod.noise_size))
    numpy_s = best(lambda: [numpy_step(model, 0.0, dt, y_np, dw) for dw in dws], reps) / 200

    pieces = {
        "mobility build (rotne_prager)": lambda y: rs.rotne_prager(positions(y)),
        "noise G dW (noise_to_state)": lambda y: rs.noise_to_state(rod, y, y[: rod.noise_size]),
        "forces and torques": lambda y: rod.forces(*rod.configuration(t0, y)),
        "rates (forces + mu_eff F)": lambda y: drift.rates(t0, y, None),
        "Ito drift": lambda y: rs.ito_drift(rod, y),
        "transport twist": lambda y: rs.kinematic_twist(
            rod.frame, positions(y), 1.0001 * positions(y)
        ),
        "drift (rod.drift)": lambda y: rod.drift(t0, y),
        "explicit step": lambda y: rs.GeometricEulerMaruyama().step(
            terms, t0, t0 + dt, y, None, None, False
        )[0],
    }
    pieces_us = {}
    for name, f in pieces.items():
        pieces_us[name] = 1e6 * loop_time(f, y0, 2000, reps)
        print(f"{name:32s} {pieces_us[name]:8.1f} us", flush=True)

    steps = {}
    for scheme, solver, step in (
        ("explicit", rs.GeometricEulerMaruyama(), dt),
        (
            "implicit",
            rs.LinearlyImplicitEulerMaruyama(),
            rs.choose_thermal_step(rod, y0, "implicit").dt,
        ),
        (
            f"implicit k={rs.JACOBIAN_EVERY}",
            rs.thermal_solver("implicit", rs.JACOBIAN_EVERY),
            rs.choose_thermal_step(rod, y0, "implicit").dt,
        ),
    ):
        n = args.steps if scheme == "explicit" else max(args.steps // 4, 1)
        for batch in (1, 8, 64):
            keys = jr.split(jr.PRNGKey(1), batch)

            @eqx.filter_jit
            def solve(keys, solver=solver, n=n, step=step):
                def one(key):
                    return rs.solve_thermal(
                        rod, y0, t0, n, jnp.asarray(step), key, save_every=n, solver=solver
                    ).ys

                # One trajectory runs as itself: vmap of a batch of one costs more.
                return one(keys[0]) if batch == 1 else jax.vmap(one)(keys)

            solve(keys).block_until_ready()
            seconds = best(lambda: solve(keys).block_until_ready(), reps)
            rate = batch * n / seconds
            steps[f"{scheme} batch {batch}"] = dict(
                trajectory_steps_per_s=rate,
                us_per_trajectory_step=1e6 / rate,
                over_floor=(1 / rate) / lapack,
            )
            print(
                f"{scheme:8s} batch {batch:3d}: {rate:9.0f} trajectory-steps/s "
                f"({1e6 / rate:7.1f} us, {(1 / rate) / lapack:5.1f} x floor)",
                flush=True,
            )

    sizes = {
        "drift": program_size(lambda y: rod.drift(t0, y), y0),
        "explicit step": program_size(pieces["explicit step"], y0),
    }
    result = dict(
        case=dict(n_bonds=N_BONDS, persistence_ratio=PERSISTENCE, omega_ratio=OMEGA_RATIO, dt=dt),
        clock="wall time (perf_counter), best of repeats, compilation excluded",
        floor_lapack_us=1e6 * lapack,
        numpy_step_us=1e6 * numpy_s,
        pieces_us=pieces_us,
        pieces_over_floor={k: v / (1e6 * lapack) for k, v in pieces_us.items()},
        steps=steps,
        program_size=sizes,
        load_average=os.getloadavg(),
        cpu_count=os.cpu_count(),
        versions=dict(jax=jax.__version__, rodsde=rs.__version__),
    )
    print(
        f"floor {1e6 * lapack:.1f} us, NumPy step {1e6 * numpy_s:.1f} us, "
        f"load {os.getloadavg()[0]:.2f}"
    )
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
