"""How a thermal step draws its Brownian displacements: a square root of mu_eff times a
standard normal vector.

Fluctuation-dissipation asks for bead displacements sqrt(2 k_BT dt) S z with z standard
normal and S S^T = mu_eff (the mobility with the base held, units mu0). Any such S gives
the same distribution. `CholeskyNoise` takes S = the Cholesky factor of the dense
mobility (exact, O(N^3) time and O(N^2) memory); `LanczosNoise` applies the symmetric
square root mu_eff^(1/2) to z by a Krylov iteration that needs only products mu_eff v
(O(N^2) time per iteration, no dense matrix). Coordinates are those of the flattened
positions, 3 i + alpha for bead i.
"""

import abc
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from ._base import AbstractBase
from ._mobility import AbstractMobility


__all__ = ["AbstractNoiseMethod", "CholeskyNoise", "LanczosNoise", "lanczos_sqrt"]


def _matvec(matrix, vector):
    # As a two-column product: XLA:CPU fuses a matrix-vector product with the
    # elementwise producers of its vector and recomputes them once per row, which for
    # a freshly drawn noise vector means drawing it 3(N+1) times.
    pair = jnp.stack([vector, jnp.zeros_like(vector)], axis=1)
    return (matrix @ pair)[:, 0]


def lanczos_sqrt(
    matvec: Callable[[Float[Array, " n"]], Float[Array, " n"]],
    vector: Float[Array, " n"],
    tolerance: float,
    max_iterations: int,
) -> tuple[Float[Array, " n"], Int[Array, ""], Float[Array, ""]]:
    """M^(1/2) z for a symmetric positive (semi-)definite M given by its product, by the
    Lanczos iteration (Ando, Chow and Skolnick, J. Chem. Phys. 137, 064106 (2012)).

    After j products the approximation is x_j = |z| V_j T_j^(1/2) e_1, with V_j the
    orthonormal Krylov basis of span{z, M z, ..., M^(j-1) z} (fully re-orthogonalised)
    and T_j = V_j^T M V_j tridiagonal. The iteration stops at the first j >= 2 with
    |x_j - x_(j-1)| <= `tolerance` |x_j|, when the Krylov space is invariant (exact
    result), or after `max_iterations` products. Since the error shrinks geometrically,
    the last change bounds the relative error of x_(j-1) and, by more, that of x_j.

    **Arguments:**

    - `matvec`: v -> M v.
    - `vector`: z, shape `(n,)`.
    - `tolerance`: relative change at which to stop, in (0, 1).
    - `max_iterations`: most products M v (static), >= 1.

    **Returns:** `(x, iterations, change)`: the approximation of M^(1/2) z (shape
    `(n,)`), the number of products taken, and the last relative change (0 when the
    Krylov space became invariant).
    """
    m = int(max_iterations)
    n = vector.shape[0]
    dtype = vector.dtype
    norm = jnp.linalg.norm(vector)
    v0 = vector / jnp.where(norm > 0, norm, 1.0)
    # Below this |beta| / |alpha| the next basis vector is round-off: the space is
    # invariant and the current x is exact.
    breakdown = jnp.finfo(dtype).eps ** 0.75
    index = np.arange(m)

    def coefficients(j, alpha, beta):
        # y = sqrt(T) e_1 for the leading (j+1) x (j+1) block, zero beyond it; the
        # unused block is the identity, uncoupled, so one fixed-shape eigh serves every
        # j (its cost grows as max_iterations^3: keep that small).
        active = index <= j
        diag = jnp.where(active, alpha, 1.0)
        off = jnp.where(index[:-1] < j, beta[:-1], 0.0)
        t = jnp.diag(diag) + jnp.diag(off, 1) + jnp.diag(off, -1)
        lam, q = jnp.linalg.eigh(t)
        y = q @ (jnp.sqrt(jnp.maximum(lam, 0.0)) * q[0])
        return jnp.where(active, y, 0.0)

    def cond(state):
        *_, done = state
        return ~done

    def body(state):
        j, basis, alpha, beta, y_old, _, _ = state
        v = basis[j]
        w = matvec(v)
        a = jnp.dot(v, w)
        w = w - a * v - jnp.where(j > 0, beta[j - 1], 0.0) * basis[j - 1]
        w = w - basis.T @ (basis @ w)  # full re-orthogonalisation, O(m n)
        b = jnp.linalg.norm(w)
        alpha = alpha.at[j].set(a)
        beta = beta.at[j].set(b)
        invariant = b <= breakdown * jnp.abs(a)
        nxt = jnp.minimum(j + 1, m - 1)
        basis = basis.at[nxt].set(jnp.where(invariant | (j + 1 >= m), basis[nxt], w / b))
        y = coefficients(j, alpha, beta)
        # x_j = |z| V y_j with V orthonormal: |x_j - x_(j-1)| / |x_j| from y alone
        size = jnp.linalg.norm(y)
        change = jnp.linalg.norm(y - y_old) / jnp.where(size > 0, size, 1.0)
        change = jnp.where(invariant, 0.0, change)
        done = invariant | ((j >= 1) & (change <= tolerance)) | (j + 1 >= m)
        return j + 1, basis, alpha, beta, y, change, done

    init = (
        jnp.asarray(0),
        jnp.zeros((m, n), dtype).at[0].set(v0),
        jnp.zeros(m, dtype),
        jnp.zeros(m, dtype),
        jnp.zeros(m, dtype),
        jnp.asarray(1.0, dtype),
        norm == 0,  # z = 0: x = 0 at once
    )
    iterations, basis, _, _, y, change, _ = lax.while_loop(cond, body, init)
    return norm * (y @ basis), iterations, jnp.where(norm == 0, 0.0, change)


class AbstractNoiseMethod(eqx.Module):
    """How `rodsde.noise_to_state` applies a square root S of mu_eff (S S^T = mu_eff) to
    a standard normal vector.

    **Class variables:**

    - `name`: recorded in results files.
    - `dense`: whether it forms the dense 3(N+1) x 3(N+1) mobility.
    """

    name: eqx.AbstractClassVar[str]
    dense: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def increment(
        self,
        base: AbstractBase,
        mobility: AbstractMobility,
        positions: Float[Array, "beads 3"],
        z: Float[Array, " 3*beads"],
    ) -> Float[Array, " 3*beads"]:
        """S z (units mu0^(1/2)), zero on the held coordinates."""

    @abc.abstractmethod
    def factor(
        self, base: AbstractBase, mobility: AbstractMobility, positions: Float[Array, "beads 3"]
    ) -> Float[Array, "3*beads 3*beads"]:
        """The dense S that `increment` applies (exactly, or to its tolerance)."""

    @abc.abstractmethod
    def settings(self) -> dict:
        """The method's name and settings, JSON-ready, for results files."""


class CholeskyNoise(AbstractNoiseMethod):
    """S = the lower-triangular Cholesky factor of mu_eff (`AbstractBase.noise_factor`):
    exact, one factorisation of the dense mobility per step (O(N^3) time, O(N^2)
    memory). The default; the fastest below a few hundred bonds."""

    name: ClassVar[str] = "cholesky"
    dense: ClassVar[bool] = True

    def increment(self, base, mobility, positions, z):
        return _matvec(base.noise_factor(mobility, positions), z)

    def factor(self, base, mobility, positions):
        return base.noise_factor(mobility, positions)

    def settings(self):
        return dict(method=self.name)


class LanczosNoise(AbstractNoiseMethod):
    """S z = mu_eff^(1/2) z, the symmetric square root, by the Lanczos iteration
    `lanczos_sqrt` on the free coordinates with the matrix-free product mu_eff v
    (`AbstractBase.velocities`): O(N^2) time per iteration and no dense matrix.

    The increment has the same distribution as the Cholesky one (Gaussian, covariance
    mu_eff, up to the tolerance) but is not the same sample for the same z: it uses
    another square root.

    **Fields:**

    - `tolerance`: the iteration stops when the relative change of its approximation
      of mu_eff^(1/2) z between two iterations is at most this (Ando, Chow and
      Skolnick 2012). It estimates the relative error |S z - mu_eff^(1/2) z| / |S z| of
      each increment, and so, to first order, the relative error of the increments'
      covariance. In (0, 1); default 1e-4.
    - `max_iterations`: most products mu_eff v per increment (static, so the step
      compiles once and vmaps); >= 2, default 40. Reaching it leaves the error above
      the tolerance. Each iteration also diagonalises a `max_iterations`-square
      matrix, so keep it near what the tolerance needs (about 16 at the default
      tolerance for N = 1000, growing like log N).
    """

    tolerance: float = eqx.field(static=True, default=1e-4)
    max_iterations: int = eqx.field(static=True, default=40)
    name: ClassVar[str] = "lanczos"
    dense: ClassVar[bool] = False

    def __check_init__(self):
        tol = self.tolerance
        if isinstance(tol, bool) or not isinstance(tol, int | float | np.floating):
            raise ValueError(f"tolerance must be a number in (0, 1), got {tol!r}.")
        if not 0 < tol < 1:
            raise ValueError(f"tolerance must be a number in (0, 1), got {tol!r}.")
        its = self.max_iterations
        if isinstance(its, bool) or not isinstance(its, int | np.integer) or its < 2:
            # a float, even a whole one, is refused: this is a static loop length
            raise ValueError(f"max_iterations must be an integer >= 2, got {its!r}.")

    def sqrt_product(
        self,
        base: AbstractBase,
        mobility: AbstractMobility,
        positions: Float[Array, "beads 3"],
        z: Float[Array, " 3*beads"],
    ) -> tuple[Float[Array, " 3*beads"], Int[Array, ""], Float[Array, ""]]:
        """`lanczos_sqrt` of mu_eff on z with its held coordinates set to zero:
        `(mu_eff^(1/2) z, iterations, last relative change)`."""
        held = np.asarray(base.held, dtype=int)
        z = z.at[held].set(0.0) if held.size else z

        def matvec(v):
            return jnp.ravel(base.velocities(mobility, positions, v.reshape(positions.shape)))

        return lanczos_sqrt(matvec, z, self.tolerance, self.max_iterations)

    def increment(self, base, mobility, positions, z):
        x, _, _ = self.sqrt_product(base, mobility, positions, z)
        return x

    def factor(self, base, mobility, positions):
        # On the free block only: the held coordinates' zero eigenvalues would otherwise
        # mix with the others' and leak sqrt(round-off) into the held rows.
        free = np.setdiff1d(np.arange(positions.size), np.asarray(base.held, dtype=int))
        meff = base.effective_mobility(mobility, positions)[np.ix_(free, free)]
        lam, q = jnp.linalg.eigh(meff)
        root = (q * jnp.sqrt(jnp.maximum(lam, 0.0))[None, :]) @ q.T
        out = jnp.zeros((positions.size, positions.size), positions.dtype)
        return out.at[np.ix_(free, free)].set(root)

    def settings(self):
        return dict(method=self.name, tolerance=self.tolerance, max_iterations=self.max_iterations)
