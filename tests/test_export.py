import os
from xml.etree import ElementTree

import meshio
import numpy as np
import pytest

import rodsde as rs

from .helpers import whirling_rod, write_results


@pytest.mark.parametrize("fmt", ["vtu", "vtk"])
def test_export_reads_back_with_positions_twist_and_frames(tmp_path, fmt):
    times, positions, psi = whirling_rod(n_frames=4, n_bonds=6)
    results = write_results(tmp_path / "r.nc", times, positions, psi, omega=2.0)
    ds = rs.open_results(results)
    written = rs.export_trajectory(results, tmp_path / "out" / "rod.pvd", format=fmt)
    assert written[0] == str(tmp_path / "out" / "rod.pvd") and len(written) == 5
    entries = ElementTree.parse(written[0]).getroot().find("Collection")
    steps = [float(e.get("timestep")) for e in entries]
    files = [e.get("file") for e in entries]
    np.testing.assert_array_equal(steps, times)
    assert files == [os.path.basename(p) for p in written[1:]]
    for k, file in enumerate(written[1:]):
        mesh = meshio.read(file)
        np.testing.assert_allclose(mesh.points, positions[k], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(mesh.cells_dict["line"], [[i, i + 1] for i in range(6)])
        twist = mesh.point_data["twist_density"]
        assert np.isnan(twist[[0, -1]]).all()
        np.testing.assert_allclose(twist[1:-1], ds["twist_density"].values[k], atol=1e-12)
        np.testing.assert_array_equal(mesh.point_data["radius"], 0.5)
        cells = {name: value[0] for name, value in mesh.cell_data.items()}
        np.testing.assert_allclose(cells["psi"], psi[k], atol=1e-12)
        np.testing.assert_allclose(cells["theta"], psi[k] + 2.0 * times[k], atol=1e-12)
        # The twist density is the twist angle's difference per bond (transport frame).
        np.testing.assert_allclose(np.diff(cells["theta"]), twist[1:-1], atol=1e-12)
        t, d1, d2 = cells["tangent"], cells["d1"], cells["d2"]
        bonds = np.diff(positions[k], axis=0)
        np.testing.assert_allclose(t, bonds / np.linalg.norm(bonds, axis=1)[:, None], atol=1e-12)
        np.testing.assert_allclose(np.cross(t, d1), d2, atol=1e-12)
        np.testing.assert_allclose(np.sum(d1 * t, axis=1), 0.0, atol=1e-12)
        mid = 0.5 * (np.r_[twist[1], twist[1:-1]] + np.r_[twist[1:-1], twist[-2]])
        np.testing.assert_allclose(cells["bond_twist_density"], mid, atol=1e-12)


def test_export_every_kth_frame_and_refusals(tmp_path):
    results = write_results(tmp_path / "r.nc", *whirling_rod(n_frames=5, n_bonds=4))
    written = rs.export_trajectory(results, tmp_path / "t.pvd", every=2)
    assert [os.path.basename(p) for p in written[1:]] == [f"t_0000{k}.vtu" for k in range(3)]
    with pytest.raises(ValueError, match="must end in .pvd"):
        rs.export_trajectory(results, tmp_path / "t.xdmf")
    with pytest.raises(ValueError, match="format must be one of vtu, vtk"):
        rs.export_trajectory(results, tmp_path / "t.pvd", format="xdmf")
