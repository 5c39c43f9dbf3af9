"""Would a banded preconditioner cut the Lanczos noise's products?

`LanczosNoise` applies mu_eff^(1/2) to a normal vector z by the Lanczos iteration on
mu_eff itself. With a preconditioner P ~ mu_eff and its Cholesky factor L, the
increment L (L^-1 mu_eff L^-T)^(1/2) z has the same covariance (B B^T = mu_eff), and
the iteration runs on L^-1 mu_eff L^-T, whose condition number is smaller. P here is
the band of mu_eff within `w` beads of the diagonal (the near field, identity on the
held coordinates). For each N (L_p/L = 1e3, the 0.3 rad arc of the docs' iteration
table, clamped base, Rotne-Prager) this counts the products to the default tolerance
1e-4 (mean over 8 draws), and the condition numbers, with dense linear algebra (what
it measures is the iteration count; a banded factorisation would make P's cost O(N w^2)
and each preconditioned product two O(N w) triangular solves more).

    python benchmarks/lanczos_preconditioner.py [--sizes 30 100 300 1000]
"""

import argparse
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import jax.random as jr
import jax.scipy.linalg as jsl
import numpy as np

import rodsde as rs
from rodsde._noise import lanczos_sqrt


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64

WIDTHS = (2, 4, 8, 16)


def case(n, draws=8, tolerance=1e-4) -> dict:
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.2)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y = rs.twirling_state(rod, rs.arc(rod, 0.3))
    mu = np.asarray(rod.effective_mobility(y[: 3 * rod.n_beads].reshape(-1, 3)))
    free = np.flatnonzero(np.diag(mu) > 0)  # the held coordinates' rows are zero
    m = jnp.asarray(mu[np.ix_(free, free)])
    bead = free // 3
    zs = jr.normal(jr.PRNGKey(0), (draws, free.size))

    def products(matvec):
        return float(np.mean([int(lanczos_sqrt(matvec, z, tolerance, 60)[1]) for z in zs]))

    ev = np.linalg.eigvalsh(np.asarray(m))
    row = dict(n_bonds=n, condition=float(ev[-1] / ev[0]), products=products(lambda v: m @ v))
    for w in WIDTHS:
        band = np.where(np.abs(bead[:, None] - bead[None, :]) <= w, np.asarray(m), 0.0)
        try:
            factor = jnp.asarray(np.linalg.cholesky(band))
        except np.linalg.LinAlgError:
            row[f"width_{w}"] = dict(positive_definite=False)
            continue

        def matvec(v, factor=factor):
            u = jsl.solve_triangular(factor, v, lower=True, trans="T")
            return jsl.solve_triangular(factor, m @ u, lower=True)

        inverse = jsl.solve_triangular(factor, jnp.eye(free.size), lower=True)
        evp = np.linalg.eigvalsh(np.asarray(inverse @ m @ inverse.T))
        row[f"width_{w}"] = dict(
            positive_definite=True, condition=float(evp[-1] / evp[0]), products=products(matvec)
        )
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    p.add_argument("--out", default=str(Path(__file__).with_name("lanczos_preconditioner.json")))
    args = p.parse_args(argv)
    rows = []
    for n in args.sizes:
        rows.append(case(n))
        print(json.dumps(rows[-1]), flush=True)
    with open(args.out, "w") as f:
        json.dump(dict(tolerance=1e-4, draws=8, rows=rows, load_after=os.getloadavg()), f, indent=1)


if __name__ == "__main__":
    main()
