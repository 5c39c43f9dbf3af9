"""The linearly implicit thermal step at large N: dense LU against preconditioned GMRES.

Case: as `scaling.py` (a clamped Rotne-Prager chain of N bonds, L_p/L = 1e3,
omega/omega_c = 1.2, k_BT = 1, on a 0.3 rad arc), with `LanczosNoise` for every step so
that only the linear solve differs, at the step of the Fig. 1(f) study, dt = 0.8 /
omega_c (hundreds of times the explicit limit). For each N in `--sizes`:

- `explicit_ms`: `GeometricEulerMaruyama.step`, the baseline timed in the same run;
- `lu_ms` (N in `--lu-sizes`): `LinearlyImplicitEulerMaruyama()`, which forms the
  stiff Jacobian mu_eff dF/dy densely and factorises I - dt J;
- `gmres_ms`: `LinearlyImplicitEulerMaruyama(linear_solver="gmres")`, matrix-free
  products and the block-tridiagonal free-draining preconditioner;
- `*_memory_mib`: the compiled step's temporary buffers (XLA's `memory_analysis`);
- `gmres_cycles`: GMRES restart cycles (of 10 iterations; lineax counts the first,
  set-up cycle too) for that step's system, and `gmres_vs_lu`: the largest difference of
  the two steps' states (a).

and the zero-temperature `ChordKvaerno5` step (the same rod without noise, one step of
dt = 1e-4 tau0 from the arc, its Jacobian taken at the start: 0.09 / omega_c at N = 30,
0.009 / omega_c at N = 300, where steps of 1e-3 tau0 from the arc do not converge) with each linear
solver: `chord_lu_ms` (N in `--lu-sizes`), `chord_gmres_ms` and `chord_gmres_vs_lu`.

Times as in `scaling.py`: best of `--repeats` jitted loops of about `--budget` s,
compilation excluded; the load average at the start and the end.

    python benchmarks/implicit_large_n.py [--out benchmarks/implicit_large_n.json]
"""

import os


os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
from pathlib import Path

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from scaling import ARC, CASE, exponent, OMEGA_RATIO, per_call, PERSISTENCE, temp_mib

import rodsde as rs
from rodsde._solve import _FrameDrift
from rodsde._stiff_operator import solve_shifted


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    p.add_argument("--lu-sizes", type=int, nargs="+", default=[30, 100, 300])
    p.add_argument("--budget", type=float, default=1.0, help="seconds per timed loop")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).with_name("implicit_large_n.json")))
    args_ = p.parse_args(argv)
    load_start = os.getloadavg()
    t0 = jnp.asarray(0.0)
    solvers = dict(
        explicit=rs.GeometricEulerMaruyama(),
        lu=rs.LinearlyImplicitEulerMaruyama(),
        gmres=rs.LinearlyImplicitEulerMaruyama(linear_solver="gmres"),
    )
    rows = []
    for n_bonds in args_.sizes:
        params = rs.ReducedParameters.from_omega_ratio(n_bonds, PERSISTENCE, OMEGA_RATIO)
        rod = rs.Rod.from_reduced(params, thermal=True, noise=rs.LanczosNoise())
        y0 = rs.arc(rod, ARC)
        dt = 0.8 / params.omega_c_theory
        path = rs.StepBrownianPath((rod.noise_size,), jr.PRNGKey(0), dt)
        terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
        row = dict(n_bonds=n_bonds, dt=dt)
        states = {}
        for name, solver in solvers.items():
            if name == "lu" and n_bonds not in args_.lu_sizes:
                continue

            def step(y, solver=solver):
                return solver.step(terms, t0, t0 + dt, y, None, None, False)[0]

            row[f"{name}_ms"] = 1e3 * per_call(step, y0, args_.budget, args_.repeats)
            row[f"{name}_memory_mib"] = temp_mib(step, y0)
            states[name] = np.asarray(jax.jit(step)(y0))
        cold = rs.Rod.from_reduced(params, noise=rs.LanczosNoise())
        args = (cold, jnp.asarray(0.0))
        chord_dt = 1e-4  # tau0; the arc's stages at N = 300 do not converge at 1e-3
        for name in ("lu", "gmres"):
            if name == "lu" and n_bonds not in args_.lu_sizes:
                continue
            chord = rs.ChordKvaerno5(linear_solver=name)
            state = chord.init(_FrameDrift(), t0, t0 + chord_dt, y0, args)

            def chord_step(y, chord=chord, state=state):
                return chord.step(_FrameDrift(), t0, t0 + chord_dt, y, args, state, False)[0]

            row[f"chord_{name}_ms"] = 1e3 * per_call(chord_step, y0, args_.budget, args_.repeats)
            y1, _, _, _, result = eqx.filter_jit(chord.step)(
                _FrameDrift(), t0, t0 + chord_dt, y0, args, state, False
            )
            row[f"chord_{name}_converged"] = bool(result == dfx.RESULTS.successful)
            states[f"chord_{name}"] = np.asarray(y1)
        if "chord_lu" in states and row["chord_lu_converged"] and row["chord_gmres_converged"]:
            difference = states["chord_gmres"] - states["chord_lu"]
            row["chord_gmres_vs_lu"] = float(np.max(np.abs(difference)))
        explicit = rs.GeometricEulerMaruyama().step(terms, t0, t0 + dt, y0, None, None, False)
        increment = explicit[0] - y0
        op = rs.RodDrift(rod).stiff_operator(t0, y0, None)
        _, result, cycles = eqx.filter_jit(solve_shifted)(op, dt, increment)
        row["gmres_cycles"] = int(cycles)
        row["gmres_converged"] = bool(result == dfx.RESULTS.successful)
        if "lu" in states:
            row["gmres_vs_lu"] = float(np.max(np.abs(states["gmres"] - states["lu"])))
        for name in ("lu", "gmres"):
            if f"{name}_ms" in row:
                row[f"{name}_over_explicit"] = row[f"{name}_ms"] / row["explicit_ms"]
        rows.append(row)
        print(
            f"N = {n_bonds:5d}: "
            + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in
                        row.items() if k != "n_bonds")  # fmt: skip
            , flush=True,
        )  # fmt: skip
    sizes = [r["n_bonds"] for r in rows]
    result = dict(
        case=dict(CASE, noise="LanczosNoise()", dt="0.8 / omega_c", chord_dt="1e-4 tau0"),
        clock="wall time (perf_counter), best of repeats, compilation excluded",
        rows=rows,
        exponents_100_to_1000={
            key: exponent(sizes, [r.get(key) for r in rows])
            for key in ("explicit_ms", "lu_ms", "gmres_ms", "chord_lu_ms", "chord_gmres_ms")
        },
        blas_threads=os.environ["OPENBLAS_NUM_THREADS"],
        load_average_start=load_start,
        load_average_end=os.getloadavg(),
        cpu_count=os.cpu_count(),
    )
    print("exponents (100 <= N <= 1000):", result["exponents_100_to_1000"], flush=True)
    print(f"load average {load_start[0]:.2f} -> {os.getloadavg()[0]:.2f}")
    rs.save_json(args_.out, result)


if __name__ == "__main__":
    main()
