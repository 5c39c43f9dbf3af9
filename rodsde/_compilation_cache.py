"""Where JAX's persistent compilation cache lives: one default folder shared by the
command line, the workers of a sweep and the studies."""

import hashlib
import os
import platform


__all__ = ["compilation_cache_dir", "ENV"]

ENV = "RODSDE_COMPILATION_CACHE"  # the override: a folder, used as it is


def _host_tag() -> str:
    """A short name for this machine's instruction set. XLA:CPU compiles for the host's
    CPU features, and a cached program loaded on a CPU without them can die with
    SIGILL, so machines that share a home directory must not share a cache."""
    features = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line for line in f if line.startswith(("flags", "Features"))), "")
        features += " ".join(sorted(flags.split(":", 1)[-1].split()))
    except OSError:
        pass
    return hashlib.sha256(features.encode()).hexdigest()[:12]


def compilation_cache_dir() -> str:
    """The folder of JAX's persistent compilation cache that `rodsde` commands, the
    workers of `rodsde.run_sweep(..., compilation_cache=True)` and the studies use.

    **Returns:**

    `$RODSDE_COMPILATION_CACHE` as it is, if set and not empty; else
    `~/.cache/rodsde/jax/<cpu>`, with `<cpu>` a hash of this machine's instruction set
    (code compiled for one CPU type can crash on another, so machines sharing a home
    directory keep one folder per type). The folder is not created here.
    """
    if os.environ.get(ENV):
        return os.environ[ENV]
    return os.path.join(os.path.expanduser("~"), ".cache", "rodsde", "jax", _host_tag())


def enable(cache: str, min_compile_time_secs: float) -> None:
    """Make `cache` (created if needed) JAX's persistent compilation cache for this
    process, for programs that took at least `min_compile_time_secs` to compile, and
    keep the exported solves (`rodsde._exported`) in its `exported` folder."""
    import jax

    from . import _exported

    os.makedirs(cache, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_compile_time_secs)
    _exported.enable(os.path.join(cache, "exported"))
