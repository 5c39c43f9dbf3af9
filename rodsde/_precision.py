"""The floating-point precision a rod computes in.

rodsde computes in float64: a stiff filament's relaxation rates span six decades, and
float32 positions resolve its bond lengths only to ~1e-7 N a, which the stiff stretching
spring turns into velocity errors growing as N^2. JAX makes float64 arrays only with
`jax_enable_x64` on, a setting of the program, not of this package; a program turns it
on once, before it builds a rod:

    jax.config.update("jax_enable_x64", True)

Single precision is a choice made explicitly, `Rod(..., precision="float32")` with
`jax_enable_x64` off (measured by `benchmarks/gpu.py`; see `tests/test_precision.py` for
where it is unsafe).
"""

import contextlib

import jax


__all__ = ["check_precision", "float64"]


def check_precision(precision: str) -> None:
    """Refuse, in one line, a `precision` that JAX's `jax_enable_x64` setting cannot give."""
    if precision not in ("float64", "float32"):
        raise ValueError(f"precision must be 'float64' or 'float32', got {precision!r}.")
    x64 = bool(jax.config.jax_enable_x64)
    if precision == "float64" and not x64:
        raise ValueError(
            "a Rod computes in float64 and jax_enable_x64 is off: call "
            "jax.config.update('jax_enable_x64', True) at the start of the program (or "
            "pass precision='float32' to compute in single precision)."
        )
    if precision == "float32" and x64:
        raise ValueError(
            "precision='float32' needs jax_enable_x64 off (while it is on, JAX's float is float64)."
        )


def float64() -> contextlib.AbstractContextManager:
    """A context in which this thread computes in float64 (`jax.enable_x64(True)`), for
    the work rodsde does on a user's behalf: a sweep's points on its workers, the checks
    of a sweep's spec, and the material frames of a saved trajectory."""
    return jax.enable_x64(True)
