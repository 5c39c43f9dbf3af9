import gc
import os


# The suite's time is mostly XLA:CPU compilation. Without the fusion emitters an
# integrator compiles in ~30 % less time and maps 5x fewer kernels; its results agree to
# rounding, and an implicit step runs as fast. Set before the CPU backend starts.
os.environ["XLA_FLAGS"] = (
    os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_fusion_emitters=false"
).strip()

import jax
import pytest


jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")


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
