"""How the cost of a thermal step grows with the number of bonds N, for both noise methods.

Case: a clamped Rotne-Prager chain of N bonds, L_p/L = 1e3, omega/omega_c = 1.2,
k_BT = 1, on a 0.3 rad arc. For each N in `--sizes` (default 10 30 100 300 1000; the
drift also at `--drift-sizes`, default 3000 too):

- `step_ms`: one explicit thermal step (`GeometricEulerMaruyama.step`: forces, mu_eff F,
  Ito drift, noise, geometric twist update) with `CholeskyNoise()` and with
  `LanczosNoise(--tolerance)`, inside one jitted loop whose state feeds back
  1e-30 x the output (so nothing is dropped or hoisted);
- `drift_ms`: the drift with its Ito term (`RodDrift.vf`), the same for both methods;
- `memory_mib`: the compiled step's temporary buffers (XLA's `memory_analysis`), the
  part of the memory that grows with N;
- `krylov_iterations`: mean and largest number of products mu_eff v the Lanczos
  increment needs at the tolerance, over `--draws` normal vectors at this configuration;
- baselines timed in the same run, at the same N: `lapack_ms`, a NumPy/LAPACK Cholesky of
  the dense 3(N+1) x 3(N+1) mobility plus one product with its factor, and
  `dense_matvec_ms`, one product of that matrix with a vector (one BLAS thread, unless
  `OPENBLAS_NUM_THREADS` says otherwise); every time is also given over `lapack_ms`
  (`*_over_lapack`).

Every time is the best of `--repeats` loops sized to about `--budget` s each, wall clock,
compilation excluded. The exponents are least-squares slopes of log(time) on log(N) over
the sizes from 100 to 1000. The load average is recorded at the start and the end; on a
shared machine compare ratios, not absolute times, between runs.

    python benchmarks/scaling.py [--out benchmarks/scaling.json]   # ~10 min on 2 cores
"""

import os


# One BLAS thread for the LAPACK baseline: with a thread pool per process, two
# processes on two cores make a 303 x 303 Cholesky 100x slower than it is.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
from pathlib import Path

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import scipy.linalg as sl
from engine import best

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


PERSISTENCE, OMEGA_RATIO, ARC = 1e3, 1.2, 0.3
CASE = dict(
    persistence_ratio=PERSISTENCE, omega_ratio=OMEGA_RATIO, arc=ARC, base="clamped",
    mobility="RotnePrager",
)  # fmt: skip


def per_call(f, y0, budget, repeats):
    """Wall seconds per evaluation of `f(y)` in one jitted loop of about `budget` s."""

    @jax.jit
    def run(y, n):
        def body(_, y):
            leaves = jax.tree_util.tree_leaves(f(y))
            return y + 1e-30 * sum(jnp.sum(x) for x in leaves)

        return jax.lax.fori_loop(0, n, body, y)

    run(y0, 1).block_until_ready()  # compile
    once = best(lambda: run(y0, 1).block_until_ready(), 1)
    n = max(1, int(budget / once))
    return best(lambda: run(y0, n).block_until_ready(), repeats) / n


def temp_mib(f, y0):
    stats = jax.jit(f).lower(y0).compile().memory_analysis()
    return None if stats is None else stats.temp_size_in_bytes / 2**20


def exponent(sizes, times):
    """Slope of log(time) on log(N) over 100 <= N <= 1000."""
    pairs = [(n, t) for n, t in zip(sizes, times) if 100 <= n <= 1000 and t is not None]
    if len(pairs) < 2:
        return None
    n, t = np.log(np.array(pairs)).T
    return float(np.polyfit(n, t, 1)[0])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100, 300, 1000])
    p.add_argument("--drift-sizes", type=int, nargs="+", default=[3000])
    p.add_argument("--tolerance", type=float, default=rs.LanczosNoise().tolerance)
    p.add_argument("--max-iterations", type=int, default=rs.LanczosNoise().max_iterations)
    p.add_argument("--draws", type=int, default=16)
    p.add_argument("--budget", type=float, default=1.0, help="seconds per timed loop")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).with_name("scaling.json")))
    args = p.parse_args(argv)
    load_start = os.getloadavg()
    lanczos = rs.LanczosNoise(args.tolerance, args.max_iterations)
    t0 = jnp.asarray(0.0)
    rows = []
    for n_bonds in sorted(set(args.sizes) | set(args.drift_sizes)):
        params = rs.ReducedParameters.from_omega_ratio(n_bonds, PERSISTENCE, OMEGA_RATIO)
        rod = rs.Rod.from_reduced(params, thermal=True)
        y0 = rs.arc(rod, ARC)
        r0, _ = rod.unpack(y0)
        row = dict(n_bonds=n_bonds)
        drift = rs.RodDrift(rod)
        row["drift_ms"] = 1e3 * per_call(
            lambda y, drift=drift: drift.vf(t0, y, None), y0, args.budget, args.repeats
        )
        row["drift_memory_mib"] = temp_mib(lambda y, drift=drift: drift.vf(t0, y, None), y0)
        if n_bonds in args.sizes:
            mu = np.asarray(rs.rotne_prager(r0))
            v = np.ones(mu.shape[0])
            lapack_reps = max(1, int(0.3 / max(1e-9, best(lambda: sl.cholesky(mu), 1))))
            row["lapack_ms"] = (
                1e3
                * best(
                    lambda: [
                        sl.cholesky(mu, lower=True, check_finite=False) @ v
                        for _ in range(lapack_reps)
                    ],
                    args.repeats,
                )
                / lapack_reps
            )
            row["dense_matvec_ms"] = (
                1e3 * best(lambda: [mu @ v for _ in range(200)], args.repeats) / 200
            )
            dt = 1e-6
            for name, noise in (("cholesky", rs.CholeskyNoise()), ("lanczos", lanczos)):
                noisy = eqx.tree_at(lambda r: r.noise, rod, noise)
                path = rs.StepBrownianPath((noisy.noise_size,), jr.PRNGKey(0), dt)
                terms = dfx.MultiTerm(rs.RodDrift(noisy), rs.RodNoise(noisy, path))

                def step(y, terms=terms):
                    solver = rs.GeometricEulerMaruyama()
                    return solver.step(terms, t0, t0 + dt, y, None, None, False)[0]

                row[f"step_ms_{name}"] = 1e3 * per_call(step, y0, args.budget, args.repeats)
                row[f"step_memory_mib_{name}"] = temp_mib(step, y0)
            zs = jr.normal(jr.PRNGKey(1), (args.draws, 3 * rod.n_beads))
            count = jax.jit(
                jax.vmap(lambda z: lanczos.sqrt_product(rod.base_condition, rod.mobility, r0, z)[1])
            )
            its = np.asarray(count(zs))
            row["krylov_iterations"] = dict(mean=float(its.mean()), max=int(its.max()))
            for key in ("drift_ms", "step_ms_cholesky", "step_ms_lanczos", "dense_matvec_ms"):
                row[f"{key}_over_lapack"] = row[key] / row["lapack_ms"]
        rows.append(row)
        print(
            f"N = {n_bonds:5d}: "
            + ", ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                for k, v in row.items()
                if k != "n_bonds" and "over" not in k
            ),
            flush=True,
        )

    def column(key):
        return [r.get(key) for r in rows]

    sizes = column("n_bonds")
    exponents = {
        key: exponent(sizes, column(key))
        for key in ("drift_ms", "step_ms_cholesky", "step_ms_lanczos", "lapack_ms")
    }
    lanczos_1000 = next((r["step_ms_lanczos"] for r in rows if r["n_bonds"] == 1000), None)
    result = dict(
        case=dict(CASE, lanczos=lanczos.settings()),
        clock="wall time (perf_counter), best of repeats, compilation excluded",
        rows=rows,
        exponents_100_to_1000=exponents,
        targets=dict(
            lanczos_step_exponent_at_most=2.2,
            lanczos_step_exponent=exponents["step_ms_lanczos"],
            lanczos_step_ms_at_1000_at_most=250.0,
            lanczos_step_ms_at_1000=lanczos_1000,
        ),
        blas_threads=os.environ["OPENBLAS_NUM_THREADS"],
        load_average_start=load_start,
        load_average_end=os.getloadavg(),
        cpu_count=os.cpu_count(),
    )
    print("exponents (100 <= N <= 1000):", exponents, flush=True)
    print(f"load average {load_start[0]:.2f} -> {os.getloadavg()[0]:.2f}")
    rs.save_json(args.out, result)


if __name__ == "__main__":
    main()
