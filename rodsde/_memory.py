"""Refuse a filament whose dense matrices cannot fit in this machine's memory.

The Rotne-Prager mobility couples every pair of beads, so a rod of N bonds holds dense
float64 matrices of side m = 3(N+1): the mobility, the effective mobility, its Cholesky
factor, the noise factor, and of side about 4m/3 (the whole state, 4N + 3 entries) the
diffusion matrix and the implicit solvers' Jacobian and its factorisation, or the
stability Jacobian and its eigenvectors. Counted with a few temporaries that is
`_MATRICES` matrices of side m at the peak. This bounds only the part that grows as N^2;
the process itself (compiled code included) needs a few GiB more.
"""

import os


__all__ = ["check_memory"]

_MATRICES = 12  # dense 3(N+1) x 3(N+1) float64 matrices alive at the peak


def _estimate(n_bonds: int) -> int:
    """Peak bytes of the dense matrices of a rod of `n_bonds` bonds."""
    m = 3 * (n_bonds + 1)
    return _MATRICES * 8 * m * m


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


def check_memory(n_bonds: int, available: int | None = None) -> int:
    """Refuse a rod whose dense matrices would not fit in memory.

    Estimates the peak bytes of the dense 3(N+1) x 3(N+1) float64 matrices for
    `n_bonds` = N and compares them with `available` bytes (default: `MemAvailable`
    from `/proc/meminfo`, else the physical memory, lowered to a cgroup's limit; no
    check where none is known). Returns the estimate in bytes; raises `ValueError` if it
    exceeds what is available.
    """
    if isinstance(n_bonds, bool) or int(n_bonds) != n_bonds or n_bonds < 1:
        raise ValueError(f"n_bonds must be an integer >= 1, got {n_bonds!r}.")
    need = _estimate(int(n_bonds))
    if available is None:
        available = _available()
    if available is not None and need > available:
        raise ValueError(
            f"n_bonds = {int(n_bonds)} needs about {_format_bytes(need)} for the dense "
            f"mobility matrices; this machine has {_format_bytes(available)} available."
        )
    return need
