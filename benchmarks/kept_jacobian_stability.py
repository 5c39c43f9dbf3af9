"""Linear stability of the implicit thermal step with a Jacobian kept for several steps.

`LinearlyImplicitEulerMaruyama(jacobian_every=k)` steps y_{j+1} = y_j + (I - dt J_0)^-1
D(y_j) with J_0 the Jacobian at the state k - 1 or fewer steps back. About y_j its error
propagates as A = I + dt (I - dt J_0)^-1 J(y_j); with J_0 = J(y_j) (a fresh Jacobian) the
stiff modes are damped by 1/(1 + lambda dt). This measures the spectral radius of A when
J_0 is taken m = 1, 3, 7 steps earlier on a thermal trajectory (k = m + 1), against the
fresh one at the same state: twirling rods below omega_c (0.9 omega_c of eq. 6,
Rotne-Prager, k_BT = 1), 300 steps of the implicit scheme at dt = `frac` x 0.8 / omega_c
(the Fig. 1(f) step at frac = 1), the largest radius over four states of the second half
of the trajectory. A radius above the fresh one means the kept Jacobian amplifies an
error that a fresh one damps.

    python benchmarks/kept_jacobian_stability.py [--out benchmarks/kept_jacobian_stability.json]
"""

import argparse
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


# (bonds, L_p/L, frac): the Fig. 1(f) step and smaller or larger ones
CASES = [(10, 10, f) for f in (0.25, 0.5, 0.75, 1.0)]
CASES += [(20, 30, f) for f in (0.5, 1.0, 2.0)]
CASES += [(30, 10, f) for f in (0.1, 0.2, 0.4)]
CASES += [(30, 100, f) for f in (1.0, 2.0, 4.0)]
CASES += [(10, 1e3, 1.0), (30, 1e3, 1.0)]
KEPT = (1, 3, 7)


def radius(dt, j_kept, j_now) -> float:
    """Spectral radius of the error propagation I + dt (I - dt J_kept)^-1 J_now."""
    eye = np.eye(j_kept.shape[0])
    return float(
        np.max(np.abs(np.linalg.eigvals(eye + dt * np.linalg.solve(eye - dt * j_kept, j_now))))
    )


def case(n, persistence, frac, key) -> list[dict]:
    params = rs.ReducedParameters.from_omega_ratio(n, persistence, 0.9)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y0 = rs.twirling_state(rod, rs.arc(rod, 1e-3))
    dt = frac * 0.8 / params.omega_c_theory
    limit = float(rs.max_stable_step(rod, y0))
    sol = rs.solve_thermal(
        rod, y0, 0.0, 300, dt, key, solver=rs.LinearlyImplicitEulerMaruyama()
    )  # fmt: skip
    ys = np.asarray(sol.ys)
    jac = lambda y: np.asarray(rs.stiff_jacobian(rod, 0.0, jnp.asarray(y)))  # noqa: E731
    rows = []
    for m in KEPT:
        starts = (150, 200, 250, 299 - m)
        kept = [radius(dt, jac(ys[s]), jac(ys[s + m])) for s in starts]
        fresh = [radius(dt, jac(ys[s + m]), jac(ys[s + m])) for s in starts]
        rows.append(dict(
            n_bonds=n, persistence_ratio=persistence, dt=dt, dt_over_explicit_limit=dt / limit,
            displacement_per_step=float(np.sqrt(2 * dt)), kept_for=m + 1,
            radius=max(kept), radius_fresh=max(fresh),
        ))  # fmt: skip
        r = rows[-1]
        print(
            f"N = {n:2d}, L_p/L = {persistence:6g}, dt = {frac:g} x 0.8/omega_c "
            f"({dt / limit:6.1f} x explicit limit, {np.sqrt(2 * dt):.3f} a per step), "
            f"k = {m + 1}: radius {r['radius']:.4f} (fresh {r['radius_fresh']:.4f})",
            flush=True,
        )
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).with_name("kept_jacobian_stability.json")))
    args = p.parse_args(argv)
    load = os.getloadavg()
    rows = [r for n, lp, frac in CASES for r in case(n, lp, frac, jr.PRNGKey(2))]
    with open(args.out, "w") as f:
        json.dump(dict(omega_ratio=0.9, steps=300, rows=rows, load_before=load,
                       load_after=os.getloadavg()), f, indent=1)  # fmt: skip


if __name__ == "__main__":
    main()
