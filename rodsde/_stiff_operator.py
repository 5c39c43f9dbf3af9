"""The stiff Jacobian as a matrix-free operator, and (I - h J) x = b solved by
preconditioned GMRES, for rods too long for a dense (4N+3)^2 factorisation.

J v is `stiff_jacobian_product`: the local force blocks (O(N)) and one matrix-free
mobility product (O(N^2) work, O(N) memory). The preconditioner is I - h J0, with J0 the
same Jacobian under the free-draining mobility, which is local along the chain: in the
twist differences psi_k - psi_{k-1} (the twist angles themselves accumulate the
kinematic twist from the base) and with each bead's coordinates together, it is block
tridiagonal in blocks of four beads, read from 48 products and solved in O(N). Rotne-
Prager hydrodynamics only rescales the local rates by O(1) factors, so GMRES on the
preconditioned system needs about as many iterations at any step size and N: 40-60 to
1e-8 (`benchmarks/implicit_large_n.py`), the long-range coupling that J0 leaves out.
"""

import diffrax as dfx
import equinox as eqx
import jax.numpy as jnp
import lineax as lx
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._block_tridiagonal import BlockTridiagonalLU, probe_block_tridiagonal
from ._jacobian import _frame_velocity, local_force_blocks, stiff_jacobian_product
from ._mobility import FreeDraining
from ._rod import Rod


__all__ = ["StiffOperator", "shifted_preconditioner", "solve_shifted"]

_BEADS_PER_BLOCK = 4  # couplings of the free-draining J reach three beads


class StiffOperator(eqx.Module):
    """`scale` times the stiff Jacobian of `rod` at `positions` (from the local force
    `blocks`), seen from a frame turning at `frame_rotation` about x (rad/tau0), as
    products (1/tau0 times `scale`): what an `AbstractStiffTerm` returns, and what the
    GMRES solves of `ChordKvaerno5` and `LinearlyImplicitEulerMaruyama` with
    `linear_solver="gmres"` apply. Made by `StiffOperator.at(rod, t, y, scale,
    frame_rotation)`; `mv(v)` is the product, `local_mv(v)` its free-draining (block
    tridiagonal) part, from which the preconditioner is built."""

    rod: Rod
    positions: Float[Array, "beads 3"]
    blocks: tuple[Array, Array]
    scale: Float[Array, ""]
    frame_rotation: Float[Array, ""]

    @classmethod
    def at(
        cls,
        rod: Rod,
        t: Float[ArrayLike, ""],
        y: Float[Array, " state"],
        scale: Float[ArrayLike, ""] = 1.0,
        frame_rotation: Float[ArrayLike, ""] = 0.0,
    ):
        r, _ = rod.configuration(t, y)
        return cls(
            rod,
            r,
            local_force_blocks(rod, t, y),
            jnp.asarray(scale, y.dtype),
            jnp.asarray(frame_rotation, y.dtype),
        )

    def mv(self, v: Float[Array, " state"]) -> Float[Array, " state"]:
        product = stiff_jacobian_product(self.rod, self.positions, self.blocks, v)
        return self.scale * (product - _frame_velocity(self.rod, v, self.frame_rotation))

    def local_mv(self, v: Float[Array, " state"]) -> Float[Array, " state"]:
        """The product with the free-draining mobility: the banded part."""
        rod, free = self.rod, FreeDraining()
        product = stiff_jacobian_product(rod, self.positions, self.blocks, v, free)
        return self.scale * (product - _frame_velocity(rod, v, self.frame_rotation))


def _order(rod: Rod) -> np.ndarray:
    """State indices bead by bead: x, y, z of bead i, then psi of bond i."""
    n3 = 3 * rod.n_beads
    rows = [[3 * i, 3 * i + 1, 3 * i + 2] + ([n3 + i] if i < rod.n_bonds else []) for i in
            range(rod.n_beads)]  # fmt: skip
    return np.concatenate(rows)


def _to_local(rod: Rod, v):
    """To twist differences, bead by bead."""
    n3 = 3 * rod.n_beads
    psi = v[n3:]
    return v.at[n3:].set(jnp.concatenate([psi[:1], jnp.diff(psi)]))[_order(rod)]


def _from_local(rod: Rod, w):
    n3 = 3 * rod.n_beads
    v = jnp.zeros_like(w).at[_order(rod)].set(w)
    return v.at[n3:].set(jnp.cumsum(v[n3:]))


def shifted_preconditioner(op: StiffOperator, h: Float[ArrayLike, ""]) -> BlockTridiagonalLU:
    """(I - h J0) factorised, J0 the free-draining part of `op`, in the local ordering
    (twist differences, bead by bead): 48 banded products and O(N) work."""
    rod = op.rod

    def local(w):
        return _to_local(rod, _from_local(rod, w) - h * op.local_mv(_from_local(rod, w)))

    blocks = probe_block_tridiagonal(local, rod.state_size, 4 * _BEADS_PER_BLOCK, op.scale.dtype)
    return blocks.factor()


def solve_shifted(
    op: StiffOperator,
    h: Float[ArrayLike, ""],
    b: Float[Array, " state"],
    *,
    rtol: float = 1e-8,
    atol: Float[ArrayLike, ""] = 0.0,
    restart: int = 10,
    max_restarts: int = 20,
    preconditioner: BlockTridiagonalLU | None = None,
) -> tuple[Float[Array, " state"], dfx.RESULTS, Array]:
    """x with (I - h J) x = b, by GMRES preconditioned with (I - h J0)^-1 (see the module
    docstring), to a residual below `rtol` times the largest |b_i|, or `atol` where that
    is larger (for a `b` near round-off), in every component.

    `preconditioner`: `shifted_preconditioner(op, h)`, where several systems share it.

    Returns x, a `diffrax.RESULTS` code (lineax's, where GMRES has not converged within
    `max_restarts` cycles of `restart` iterations) and the number of cycles taken."""
    rod = op.rod
    lu = shifted_preconditioner(op, h) if preconditioner is None else preconditioner

    def precondition(v):
        return _from_local(rod, lu.solve(_to_local(rod, v)))

    structure = jnp.zeros_like(b)
    operator = lx.FunctionLinearOperator(lambda v: v - h * op.mv(v), structure)
    preconditioner = lx.FunctionLinearOperator(precondition, structure)
    tolerance = jnp.maximum(rtol * jnp.max(jnp.abs(b)), jnp.maximum(atol, 1e-300))
    solver = lx.GMRES(
        rtol=0.0, atol=tolerance, restart=restart, max_steps=max_restarts,
        stagnation_iters=max_restarts,
    )  # fmt: skip
    sol = lx.linear_solve(
        operator, b, solver, options=dict(preconditioner=preconditioner), throw=False
    )
    return sol.value, dfx.RESULTS.promote(sol.result), sol.stats["num_steps"]
