import dataclasses
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def test_importing_rodsde_leaves_jax_settings_alone():
    script = "import jax, rodsde; print(jax.config.jax_enable_x64)"
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_a_rod_refuses_a_precision_jax_cannot_give_in_one_line():
    with jax.enable_x64(False), pytest.raises(ValueError) as err:
        rs.Rod(6, 40.0, 70.0)
    assert "jax.config.update('jax_enable_x64', True)" in str(err.value)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="precision='float32' needs jax_enable_x64 off"):
        rs.Rod(6, 40.0, 70.0, precision="float32")
    with pytest.raises(ValueError, match="precision must be 'float64' or 'float32'"):
        rs.Rod(6, 40.0, 70.0, precision="float16")
    with jax.enable_x64(False):
        rod = rs.Rod(6, 40.0, 70.0, precision="float32")
    assert rod.bend_modulus.dtype == jnp.float32


def test_a_sweep_spec_checks_its_points_in_float64_whatever_the_setting():
    # The rods a spec's checks build (here the state sizes of a carried sweep).
    grid = rs.Grid(axes=dict(omega_ratio=[1.0, 1.2]), fixed=dict(bonds=6))
    with jax.enable_x64(False):
        spec = rs.SweepSpec(grid, rs.Steady(1.0, 2), carry=dict(omega_ratio=1.0))
        size = spec.state_size
        # a check that builds a rod: the one-line refusal is about the state, not the precision
        with pytest.raises(ValueError, match="initial has 3 values"):
            rs.SweepSpec(grid, rs.Steady(1.0, 2, initial=(0.0, 0.0, 0.0)))
    assert size == rs.RunParameters(bonds=6).rod().state_size


def _drift(n_bonds, precision, y=None):
    params = rs.ReducedParameters.from_omega_ratio(n_bonds, 1e3, 1.2)
    rod = rs.Rod.from_reduced(params, precision=precision)
    y = rs.arc(rod, 0.3) if y is None else jnp.asarray(y)
    f = eqx.filter_jit(lambda rod, y: rod.drift(jnp.zeros((), y.dtype), y))(rod, y)
    return np.asarray(y, np.float64), np.asarray(f, np.float64)[: 3 * (n_bonds + 1)]


def _relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@dataclasses.dataclass(frozen=True)
class _Dtype(rs.AbstractCarriedProtocol):
    """Each point returns the dtype of a new float array where it runs."""

    kind = "dtype"

    def outputs(self):
        return dict(dtype=rs.Output((), "str", "1", "dtype of jnp.zeros(())"))

    def extra_dims(self):
        return {}

    def run_from(self, point, state):
        return dict(dtype=str(jnp.zeros(()).dtype)), np.zeros(3), True


def test_sweep_points_run_in_float64_whatever_the_workers_setting():
    # compute and compute_carried are what a Dask worker runs for each point.
    from rodsde._sweep import compute, compute_carried

    item = ((0,), rs.RunParameters(bonds=6))
    with jax.enable_x64(False):
        ((_, plain, _, _, _),) = compute(_Dtype(), [item])
        ((_, carried, _, _, _),) = compute_carried(_Dtype(), item, None)
        assert str(jnp.zeros(()).dtype) == "float32"
    assert plain["dtype"] == carried["dtype"] == "float64"


def test_float32_arithmetic_is_sound_but_float32_positions_are_not_for_long_rods():
    # The bead velocities (Rotne-Prager, clamped, 0.3 rad arc, 1.2 omega_c). float32
    # arithmetic on one state agrees with float64 on it (measured 1e-4 at N = 30); but
    # rounding the state itself to float32 resolves the bond lengths only to ~1e-7 N a,
    # and the stiff stretching spring (K = 16 A) turns that into velocity errors that
    # grow as N^2: 1.3e-4 of the largest velocity at N = 8, 2.5e-3 at N = 30 (the
    # same at every L_p/L: at T = 0 the dynamics is invariant under A -> s A, t -> t/s).
    y, exact = _drift(30, "float64")
    rounded = y.astype(np.float32)
    _, at_rounded = _drift(30, "float64", rounded.astype(np.float64))
    with jax.enable_x64(False):
        _, single = _drift(30, "float32", rounded)
    assert _relative(single, at_rounded) < 5e-4
    assert _relative(at_rounded, exact) > 1e-3
    y8, exact8 = _drift(8, "float64")
    _, at_rounded8 = _drift(8, "float64", y8.astype(np.float32).astype(np.float64))
    assert _relative(at_rounded8, exact8) < 5e-4
