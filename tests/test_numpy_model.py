"""rodsde against the independent NumPy implementation in `benchmarks/numpy_model.py`."""

import importlib.util
import pathlib

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

import rodsde as rs

from .helpers import random_configuration


_PATH = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "numpy_model.py"


def _numpy_model():
    spec = importlib.util.spec_from_file_location("numpy_model", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_forces_and_one_thermal_step_agree_with_numpy(getkey):
    nm = _numpy_model()
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 1.2)
    rod = rs.Rod.from_reduced(params, thermal=True)
    model = nm.NumpyModel.from_rod(rod)
    r, theta = random_configuration(rod, getkey(), alpha=1.0, noise=0.05)
    force, torque = rod.forces(r, theta)
    f_np, m_np = nm.np_forces(model, np.asarray(r), np.asarray(theta))
    # two implementations of the same formulas: agreement to rounding
    np.testing.assert_allclose(f_np, force, atol=1e-9 * float(jnp.max(jnp.abs(force))))
    np.testing.assert_allclose(m_np, torque, atol=1e-9 * float(jnp.max(jnp.abs(torque))))
    y0 = rod.pack(r, theta)
    dt, t0 = 1e-5, 3e-5
    path = rs.StepBrownianPath((rod.noise_size,), getkey(), dt)
    terms = dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))
    y1, *_ = rs.GeometricEulerMaruyama().step(terms, t0, t0 + dt, y0, None, None, False)
    dw = np.asarray(path.evaluate(t0, t0 + dt))
    y1_np = nm.numpy_step(model, t0, t0 + dt, np.asarray(y0), dw)
    increment = np.asarray(y1) - np.asarray(y0)
    np.testing.assert_allclose(
        y1_np - np.asarray(y0), increment, atol=1e-9 * np.max(np.abs(increment))
    )
    jax.block_until_ready(y1)
