import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def test_step_drive_phase_is_integral_of_omega():
    drive = rs.step_ramp(1.0, 3.0, 0.5, hold=2.0, down=True)
    np.testing.assert_allclose(drive.omegas, [1, 1.5, 2, 2.5, 3, 2.5, 2, 1.5, 1])
    ts = jnp.linspace(0, 20, 200001)
    omegas = jax.vmap(drive)(ts)
    integral = jnp.concatenate(
        [jnp.zeros(1), jnp.cumsum(0.5 * (omegas[1:] + omegas[:-1]) * (ts[1] - ts[0]))]
    )
    np.testing.assert_allclose(jax.vmap(drive.phase)(ts), integral, atol=2e-3)
    assert float(drive(100.0)) == 1.0  # holds the last level


def test_constant_drive():
    d = rs.ConstantDrive(3.0)
    assert float(d.phase(2.0)) == 6.0 and float(d(5.0)) == 3.0


def test_bad_drives():
    with pytest.raises(ValueError, match="hold"):
        rs.StepDrive([1.0, 2.0], hold=0.0)
    with pytest.raises(ValueError, match="finite"):
        rs.StepDrive([1.0, np.nan], hold=1.0)
