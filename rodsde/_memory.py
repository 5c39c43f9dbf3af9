"""Refuse a filament whose large arrays cannot fit in this machine's memory.

The Rotne-Prager mobility couples every pair of beads, so a rod of N bonds holds dense
float64 matrices of side m = 3(N+1): the mobility, the effective mobility, its Cholesky
factor, the noise factor, and of side about 4m/3 (the whole state, 4N + 3 entries) the
diffusion matrix and the implicit solvers' Jacobian and its factorisation, or the
stability Jacobian and its eigenvectors. Counted with a few temporaries that is
`_MATRICES` matrices of side m at the peak. A run that forms none of them (the explicit
thermal scheme with `LanczosNoise`) needs memory that grows only as N: the matrix-free
mobility product works on blocks of `ROWS_PER_BLOCK` rows, (rows, N+1) pair arrays at a
time (all N+1 rows at once below `BLOCKED_FROM` beads, where that is faster), and the
Krylov iteration keeps a basis of a few tens of 3(N+1) vectors; counted as
`_BLOCK_ARRAYS` block arrays and `_PER_BEAD` bytes per bead. This bounds only the part
that grows with N; the process itself (compiled code included) needs a few GiB more.
"""

import math
import os

from ._mobility import BLOCKED_FROM, ROWS_PER_BLOCK


__all__ = ["check_memory", "forms_dense_matrices"]

_MATRICES = 12  # dense 3(N+1) x 3(N+1) float64 matrices alive at the peak
# Alive at the peak of a matrix-free step: `_BLOCK_ARRAYS` (rows, N+1) float64 arrays of
# a block's pair scalars and temporaries, and per bead a Krylov basis of up to 64
# vectors and a hundred vectors of the state (XLA's temporary buffers of one step,
# benchmarks/scaling.py, with margin).
_PER_BEAD = 8 * (3 * 64 + 100)
_BLOCK_ARRAYS = 16


def _estimate(n_bonds: int, dense: bool = True) -> int:
    """Peak bytes of the arrays that grow with N, for a rod of `n_bonds` bonds."""
    if dense:
        m = 3 * (n_bonds + 1)
        return _MATRICES * 8 * m * m
    beads = n_bonds + 1
    rows = beads if beads < BLOCKED_FROM else ROWS_PER_BLOCK  # see _mobility
    return beads * (_PER_BEAD + 8 * _BLOCK_ARRAYS * rows)


def _largest(available: int, dense: bool) -> int:
    """The largest N whose large arrays fit in `available` bytes (0 if none)."""
    if dense:
        n = math.isqrt(available // (_MATRICES * 8)) // 3 - 1
    else:
        n = available // (_PER_BEAD + 8 * _BLOCK_ARRAYS * ROWS_PER_BLOCK) - 1
    while n > 0 and _estimate(n, dense) > available:
        n -= 1
    while _estimate(n + 1, dense) <= available:
        n += 1
    return max(n, 0)


def _available() -> int | None:
    """Bytes of memory this process can still use, or None if unknown."""
    available = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    available = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if available is None:
        try:
            available = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, AttributeError):
            return None
    try:  # a container's own limit (cgroup v2), if lower
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        with open("/sys/fs/cgroup/memory.current") as f:
            used = int(f.read().strip())
        if limit != "max":
            available = min(available, int(limit) - used)
    except (OSError, ValueError):
        pass
    return available if available > 0 else None


def _format_bytes(count: int) -> str:
    n = float(count)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            break
        n /= 1024
    return f"{n:.1f} {unit}" if n < 10 else f"{n:.0f} {unit}"


def forms_dense_matrices(thermal: bool, scheme: str, noise, linear_solver: str = "lu") -> bool:
    """Whether a run forms dense 3(N+1) x 3(N+1) matrices. With `linear_solver="gmres"`
    a zero-temperature run forms none, and a thermal one none where its noise method is
    matrix-free (`noise.dense` false); with the dense LU only the explicit thermal
    scheme with matrix-free noise forms none."""
    if not thermal:
        return linear_solver != "gmres"
    matrix_free_step = scheme == "explicit" or linear_solver == "gmres"
    return not matrix_free_step or bool(noise.dense)


def check_memory(n_bonds: int, available: int | None = None, *, dense: bool = True) -> int:
    """Refuse a rod whose large arrays would not fit in memory.

    Estimates the peak bytes of the dense 3(N+1) x 3(N+1) float64 matrices for
    `n_bonds` = N, or with `dense=False` (a run that forms none: the explicit thermal
    scheme with `LanczosNoise`) of the blocks of pair scalars and vectors of the
    matrix-free step, which grow as N, and compares them with `available` bytes (default:
    `MemAvailable` from `/proc/meminfo`, else the physical memory, lowered to a
    cgroup's limit; no check where none is known). Returns the estimate in bytes; raises
    `ValueError`, naming the largest N that fits, if it exceeds what is available.
    """
    if isinstance(n_bonds, bool) or int(n_bonds) != n_bonds or n_bonds < 1:
        raise ValueError(f"n_bonds must be an integer >= 1, got {n_bonds!r}.")
    need = _estimate(int(n_bonds), dense)
    if available is None:
        available = _available()
    if available is not None and need > available:
        what = "dense mobility matrices" if dense else "matrix-free step"
        raise ValueError(
            f"n_bonds = {int(n_bonds)} needs about {_format_bytes(need)} for the {what}; "
            f"this machine has {_format_bytes(available)} available, enough for n_bonds "
            f"<= {_largest(available, dense)}"
            + (
                f" (n_bonds <= {_largest(available, False)} run matrix-free: with "
                "linear_solver='gmres', and LanczosNoise when thermal, or with LanczosNoise "
                "and the explicit scheme)."
                if dense
                else "."
            )
        )
    return need
