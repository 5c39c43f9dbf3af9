"""Would a near-field preconditioner cut the Lanczos noise's products?

`LanczosNoise` applies mu_eff^(1/2) to a normal vector z by the Lanczos iteration on
mu_eff itself. With a preconditioner P ~ mu_eff and its Cholesky factor L, the
increment L (L^-1 mu_eff L^-T)^(1/2) z has the same covariance (B B^T = mu_eff), and
the iteration runs on L^-1 mu_eff L^-T, whose condition number is smaller. Two P:

- `band`: mu_eff within `w` beads of the diagonal (the near field along the chain);
  it need not be positive definite, and P is then no preconditioner;
- `blocks`: mu_eff on the diagonal blocks of `w` beads alone (block Jacobi), positive
  definite by construction (each block is the mobility of those beads).

For each N (L_p/L = 1e3, clamped base, Rotne-Prager) and two states, the 0.3 rad arc
of the docs' iteration table and a hairpin (`tests/helpers.folded_configuration`: the
chain bent back on itself, beads far apart along it close in space), this counts the
products to the default tolerance 1e-4 (mean over 8 draws), with dense linear algebra
(iteration counts only: a block factorisation would make P's cost O(N w^2) and each
preconditioned product two O(N w) triangular solves more).

    python benchmarks/lanczos_preconditioner.py [--sizes 30 100 300 1000]
"""

import argparse
import json
import os
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import jax.random as jr
import jax.scipy.linalg as jsl
import numpy as np

import rodsde as rs
from rodsde._noise import lanczos_sqrt


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64

WIDTHS = (4, 8, 16)


def folded(rod) -> np.ndarray:
    """The hairpin of `tests/helpers.folded_configuration`: the chain runs out along +x
    and comes back 0.7 a beside itself, the two strands' beads overlapping."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from tests.helpers import folded_configuration

    return np.asarray(folded_configuration(rod)).reshape(-1, 3)


def counts(n, state, draws=8, tolerance=1e-4) -> dict:
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.2)
    rod = rs.Rod.from_reduced(params, thermal=True)
    if state == "arc":
        r = rs.twirling_state(rod, rs.arc(rod, 0.3))[: 3 * rod.n_beads].reshape(-1, 3)
    else:
        r = jnp.asarray(folded(rod))
    mu = np.asarray(rod.effective_mobility(r))
    free = np.flatnonzero(np.diag(mu) > 0)  # the held coordinates' rows are zero
    m = jnp.asarray(mu[np.ix_(free, free)])
    bead = free // 3
    zs = jr.normal(jr.PRNGKey(0), (draws, free.size))

    def products(matvec):
        return float(np.mean([int(lanczos_sqrt(matvec, z, tolerance, 60)[1]) for z in zs]))

    ev = np.linalg.eigvalsh(np.asarray(m))
    row = dict(n_bonds=n, state=state, condition=float(ev[-1] / ev[0]),
               products=products(lambda v: m @ v))  # fmt: skip
    for kind in ("band", "blocks"):
        for w in WIDTHS:
            near = (
                np.abs(bead[:, None] - bead[None, :]) <= w
                if kind == "band"
                else (bead[:, None] // w) == (bead[None, :] // w)
            )
            p = np.where(near, np.asarray(m), 0.0)
            lowest = float(np.linalg.eigvalsh(p)[0])
            if lowest <= 0:
                row[f"{kind}_{w}"] = dict(positive_definite=False, lowest_eigenvalue=lowest)
                continue
            factor = jnp.asarray(np.linalg.cholesky(p))

            def matvec(v, factor=factor):
                u = jsl.solve_triangular(factor, v, lower=True, trans="T")
                return jsl.solve_triangular(factor, m @ u, lower=True)

            row[f"{kind}_{w}"] = dict(positive_definite=True, products=products(matvec))
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    p.add_argument("--out", default=str(Path(__file__).with_name("lanczos_preconditioner.json")))
    args = p.parse_args(argv)
    rows = []
    for n in args.sizes:
        for state in ("arc", "folded"):
            rows.append(counts(n, state))
            print(json.dumps(rows[-1]), flush=True)
    with open(args.out, "w") as f:
        json.dump(dict(tolerance=1e-4, draws=8, rows=rows, load_after=os.getloadavg()), f, indent=1)


if __name__ == "__main__":
    main()
