import gc
import os
import shutil
import tempfile


# The suite's time is mostly XLA:CPU compilation. Without the fusion emitters an
# integrator compiles in ~30 % less time and maps 5x fewer kernels; its results agree to
# rounding, and an implicit step runs as fast. LLVM's optimisation level 1 (instead of
# the default 2) takes another ~40 % off the compile-bound tests (a linear-stability test
# 21.7 -> 11.8 s, a followed run 25.3 -> 16.3 s) while a run-bound equilibrium test
# keeps its speed (27.8 -> 26.6 s; level 0 made it 46.5 s), with the same results. Set
# before the CPU backend starts.
os.environ["XLA_FLAGS"] = (
    os.environ.get("XLA_FLAGS", "")
    + " --xla_cpu_use_fusion_emitters=false --xla_backend_optimization_level=1"
).strip()

import jax
import pytest


jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

_CACHE = "RODSDE_TEST_COMPILATION_CACHE"


def pytest_configure(config):
    # One persistent compilation cache per test session, shared by the xdist workers
    # (they inherit the variable from the controller, which removes the folder at the
    # end): a program compiled by one worker, or dropped by `jax.clear_caches` below,
    # is loaded instead of compiled again. Programs with host callbacks are not cached.
    if _CACHE not in os.environ:
        os.environ[_CACHE] = tempfile.mkdtemp(prefix="rodsde-test-jax-")
        config._rodsde_cache_owner = True
    jax.config.update("jax_compilation_cache_dir", os.environ[_CACHE])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    # A size limit turns on the cache's file lock, so the workers never read a
    # half-written entry.
    jax.config.update("jax_compilation_cache_max_size", 4 * 2**30)


def pytest_unconfigure(config):
    if getattr(config, "_rodsde_cache_owner", False):
        shutil.rmtree(os.environ.pop(_CACHE), ignore_errors=True)


@pytest.fixture
def getkey():
    keys = iter(jax.random.split(jax.random.PRNGKey(5678), 1000))
    return lambda: next(keys)


def _memory_maps():
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return 0


@pytest.fixture(autouse=True)
def _release_compiled_code():
    # Every compiled XLA:CPU program maps its kernels' code into the process (about a
    # thousand mappings for an integrator) for as long as it is cached. Over a long
    # test session that reaches Linux's vm.max_map_count (65530 by default) and the
    # compiler then segfaults; past a third of that, drop the caches.
    yield
    if _memory_maps() > 20_000:
        jax.clear_caches()
        gc.collect()
