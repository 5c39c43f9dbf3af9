import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs
from rodsde import _exported

from .helpers import random_rod


@pytest.fixture
def folder(tmp_path):
    """An enabled folder, with nothing of earlier tests in memory; the suite's after."""
    suite = _exported.folder()
    _exported._loaded.clear()
    _exported.enable(tmp_path)
    yield tmp_path
    _exported.enable(suite)
    _exported._loaded.clear()


@eqx.filter_jit
def _scaled(x, factor, power):
    return {"scaled": x * factor, "power": x**power}


def _scaled_structure(*args, **kwargs):
    return jax.tree.structure({"scaled": 0, "power": 0})


scaled = _exported.disk_cached(_scaled, _scaled_structure)


@eqx.filter_jit
def _checked(x):
    return eqx.error_if(x, x < 0, "negative")


checked = _exported.disk_cached(_checked, lambda x: jax.tree.structure(0))


def _files(path):
    return sorted(p.name for p in path.iterdir() if p.suffix == ".jaxexport")


def test_nothing_is_written_unless_a_folder_is_enabled(folder):
    _exported.enable(None)
    out = scaled(jnp.arange(3.0), jnp.asarray(2.0), 2)
    assert float(out["scaled"][2]) == 4.0 and not list(folder.iterdir())


def test_an_exported_program_is_written_once_and_loaded_from_disk(folder):
    x = jnp.arange(4.0)
    plain = _scaled(x, jnp.asarray(3.0), 3)
    before = dict(_exported._stats)
    first = scaled(x, jnp.asarray(3.0), 3)
    assert len(_files(folder)) == 1 and _exported._stats["exported"] == before["exported"] + 1
    _exported._loaded.clear()  # as a new process would start
    second = scaled(x + 1, jnp.asarray(3.0), 3)
    assert _exported._stats["loaded"] == before["loaded"] + 1
    assert bool(eqx.tree_equal(first, plain))
    assert bool(eqx.tree_equal(second, _scaled(x + 1, jnp.asarray(3.0), 3)))


def test_static_arguments_and_shapes_are_in_the_key_and_array_values_are_not(folder):
    x = jnp.arange(4.0)
    scaled(x, jnp.asarray(3.0), 3)
    scaled(x * 2, jnp.asarray(5.0), 3)  # new values: the same program
    assert len(_files(folder)) == 1
    scaled(x, jnp.asarray(3.0), 2)  # another static power
    scaled(jnp.arange(5.0), jnp.asarray(3.0), 3)  # another shape
    scaled(x.astype(jnp.float32), jnp.asarray(3.0), 3)  # another dtype
    assert len(_files(folder)) == 4
    assert float(scaled(x, jnp.asarray(3.0), 2)["power"][3]) == 9.0


def test_what_cannot_be_named_safely_takes_the_jitted_path(folder):
    assert _exported._key("f", (jnp.ones(2), lambda x: x)) is None  # a function leaf
    assert _exported._key("f", (jnp.ones(2), object())) is None  # an unknown object

    class Local(eqx.Module):  # a type from outside the known libraries
        x: jax.Array

    assert _exported._key("f", (Local(jnp.ones(2)),)) is None
    rod = random_rod(n_bonds=4)
    assert _exported._key("f", (rod, 3)) is not None
    assert _exported._key("f", (rod, 3)) != _exported._key("f", (random_rod(n_bonds=5), 3))


def test_traced_calls_take_the_jitted_path(folder):
    out = jax.jit(lambda x: scaled(x, jnp.asarray(2.0), 2)["scaled"])(jnp.ones(3))
    assert float(out[0]) == 2.0 and _files(folder) == []
    grad = jax.grad(lambda x: scaled(x, jnp.asarray(2.0), 2)["power"].sum())(jnp.ones(3))
    assert float(grad[0]) == 2.0 and _files(folder) == []


def test_a_program_with_a_host_callback_is_not_exported_and_still_runs(folder):
    assert float(checked(jnp.asarray(1.0))) == 1.0
    assert _files(folder) == []
    with pytest.raises(Exception, match="negative"):
        checked(jnp.asarray(-1.0))


def test_a_damaged_file_is_exported_again(folder):
    x = jnp.arange(3.0)
    scaled(x, jnp.asarray(2.0), 2)
    (name,) = _files(folder)
    (folder / name).write_bytes(b"not a program")
    _exported._loaded.clear()
    assert float(scaled(x, jnp.asarray(2.0), 2)["scaled"][2]) == 4.0
    _exported._loaded.clear()
    before = _exported._stats["loaded"]
    scaled(x, jnp.asarray(2.0), 2)
    assert _exported._stats["loaded"] == before + 1  # the rewritten file loads


_LOAD_IN_A_NEW_PROCESS = textwrap.dedent(
    """
    import sys
    import jax
    import jax.numpy as jnp
    import numpy as np
    import rodsde as rs
    from rodsde import _exported, _observables, _solve

    # the suite's settings, which are part of the key
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_numpy_dtype_promotion", "strict")
    jax.config.update("jax_numpy_rank_promotion", "raise")
    traced = []
    end_radius, drift = _observables.end_radius, _solve._implicit_drift
    _observables.end_radius = lambda *a: traced.append(1) or end_radius(*a)
    _solve._implicit_drift = lambda *a: traced.append(1) or drift(*a)
    _exported.enable(sys.argv[1])
    rod = rs.Rod(n_bonds=4, bend_modulus=40.0, twist_modulus=70.0, drive=2.0)
    y0 = rs.arc(rod, 0.3)
    if sys.argv[3] == "solve":
        out = rs.solve_deterministic(rod, y0, jnp.linspace(0.0, 0.05, 3)).ys
    else:
        out = rs.observables(rod, jnp.zeros(1), y0[None], jnp.zeros(1)).base_torque
    np.save(sys.argv[2], np.asarray(out))
    print(_exported._stats["loaded"], _exported._stats["exported"], len(traced))
    """
)


def _in_a_new_process(folder, out, what):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    script = [sys.executable, "-c", _LOAD_IN_A_NEW_PROCESS, str(folder), str(out), what]
    run = subprocess.run(script, env=env, capture_output=True, text=True, check=True)
    return tuple(map(int, run.stdout.split())), np.load(out)


def _small_rod():
    rod = rs.Rod(n_bonds=4, bend_modulus=40.0, twist_modulus=70.0, drive=2.0)
    return rod, rs.arc(rod, 0.3)


def test_a_new_process_loads_the_observables_of_a_rod_without_tracing_them(folder, tmp_path):
    rod, y0 = _small_rod()
    _exported.enable(None)
    plain = rs.observables(rod, jnp.zeros(1), y0[None], jnp.zeros(1))
    _exported.enable(folder)
    cached = rs.observables(rod, jnp.zeros(1), y0[None], jnp.zeros(1))
    assert bool(eqx.tree_equal(cached, plain)) and len(_files(folder)) == 1
    counts, torque = _in_a_new_process(folder, tmp_path / "out.npy", "observables")
    assert counts == (1, 0, 0)  # loaded, none exported, nothing traced
    assert np.array_equal(torque, plain.base_torque)


@pytest.mark.slow
def test_a_new_process_runs_the_rod_solve_without_tracing_it(folder, tmp_path):
    rod, y0 = _small_rod()
    ts = jnp.linspace(0.0, 0.05, 3)
    _exported.enable(None)
    plain = rs.solve_deterministic(rod, y0, ts)
    _exported.enable(folder)
    cached = rs.solve_deterministic(rod, y0, ts)
    assert bool(eqx.tree_equal(cached, plain))  # bit for bit, structure and all
    assert len(_files(folder)) == 1
    counts, ys = _in_a_new_process(folder, tmp_path / "out.npy", "solve")
    assert counts == (1, 0, 0)
    assert np.array_equal(ys, plain.ys)
