import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import rodsde as rs
from rodsde._trajectory import director_series, drive_phase, read_trajectory

from .helpers import whirling_rod, write_results


def test_material_frames_are_those_of_the_absolute_angles(tmp_path):
    times, positions, psi = whirling_rod(n_frames=3, n_bonds=5)
    ds = rs.open_results(write_results(tmp_path / "r.nc", times, positions, psi, omega=2.0))
    np.testing.assert_array_equal(drive_phase(ds), 2.0 * times)
    theta, t, d1, d2 = director_series(ds)
    np.testing.assert_allclose(theta, psi + 2.0 * times[:, None], rtol=1e-15)
    for k in range(3):
        t_k = rs.tangents(jnp.asarray(positions[k]))
        normals = rs.TransportFrame().normals(t_k)
        d1_k, d2_k = rs.material_frames(t_k, normals, jnp.asarray(theta[k]))
        np.testing.assert_allclose(d1[k], d1_k, atol=1e-14)
        np.testing.assert_allclose(d2[k], d2_k, atol=1e-14)


def test_a_changing_drive_is_integrated():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    ds = xr.Dataset(dict(omega=("time", [1.0, 1.0, 3.0, 3.0])), coords=dict(time=t))
    np.testing.assert_allclose(drive_phase(ds), [0.0, 1.0, 3.0, 6.0])


def test_missing_foreign_and_short_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such results file: .*nothere.nc"):
        read_trajectory(tmp_path / "nothere.nc")
    (tmp_path / "text.nc").write_text("not netCDF")
    with pytest.raises(ValueError, match="text.nc is not a rodsde results file"):
        read_trajectory(tmp_path / "text.nc")
    xr.Dataset(dict(a=("x", [1.0]))).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    with pytest.raises(ValueError, match="no variable time, positions, psi, twist_density"):
        read_trajectory(tmp_path / "other.nc")
    one = write_results(tmp_path / "one.nc", *(a[:1] for a in whirling_rod(n_bonds=4)))
    with pytest.raises(ValueError, match="one.nc gives 1 frame; at least 2 are needed"):
        read_trajectory(one, min_frames=2)
