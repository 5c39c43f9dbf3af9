import dataclasses
import json

import numpy as np
import pytest
import xarray as xr

import rodsde as rs
from rodsde._diagram import _segments

from .helpers import synthetic_diagram


def test_dataset_holds_every_branch_and_point(tmp_path):
    d = synthetic_diagram(n_bonds=4)
    ds = rs.diagram_dataset(d, attrs=dict(parameters=dict(n_bonds=4), omega_c_theory=2.0))
    for b in d.branches:
        dim = f"{b.name}_point"
        np.testing.assert_array_equal(ds[f"{b.name}_omega"], b.values)
        np.testing.assert_array_equal(ds[f"{b.name}_chi"], b.chi)
        np.testing.assert_array_equal(ds[f"{b.name}_base_torque"], b.base_torque)
        np.testing.assert_array_equal(ds[f"{b.name}_base_velocity"], b.velocity)
        np.testing.assert_array_equal(ds[f"{b.name}_extension"], b.extension)
        np.testing.assert_array_equal(ds[f"{b.name}_end_radius_over_length"], b.end_radius / 4)
        assert ds[f"{b.name}_stable"].dtype == np.int8
        np.testing.assert_array_equal(ds[f"{b.name}_stable"], b.stable)
        np.testing.assert_array_equal(ds[f"{b.name}_arclength"], b.arclength)
        ev = ds[f"{b.name}_eigenvalue_real"] + 1j * ds[f"{b.name}_eigenvalue_imag"]
        np.testing.assert_array_equal(ev, b.eigenvalues)
        assert ds[f"{b.name}_eigenvalue_real"].dims == (dim, "mode")
        assert ds[f"{b.name}_state"].dims == (dim, "state")
        np.testing.assert_array_equal(ds[f"{b.name}_state"], b.ys)
        assert ds[f"{b.name}_chi"].attrs["units"] == "rad/tau0"
        assert ds[f"{b.name}_base_torque"].attrs["units"] == "k_BT"
    assert ds.sizes["twirling_point"] == 5 and ds.sizes["whirling_point"] == 6
    # the bifurcation points, twirling branch first
    assert list(ds["bifurcation_kind"].values) == ["hopf", "fold"]
    assert list(ds["bifurcation_branch"].values) == ["twirling", "whirling"]
    np.testing.assert_array_equal(ds["bifurcation_parameter"], [3.5, 2.2])
    np.testing.assert_array_equal(ds["bifurcation_eigenvalue_imag"], [1.5, 0.0])
    np.testing.assert_allclose(ds["bifurcation_end_radius_over_length"], [0.35 / 4, 0.22 / 4])
    # attributes: nested values as JSON
    assert ds.attrs["parameter"] == "omega" and ds.attrs["reference"] == 2.0
    assert json.loads(ds.attrs["hopf"]) == d.hopf.as_dict()
    assert json.loads(ds.attrs["parameters"]) == dict(n_bonds=4)
    assert ds.attrs["omega_c_theory"] == 2.0 and ds.attrs["wall_time_s"] == 1.25
    # as `rodsde branch` writes it
    ds.to_netcdf(tmp_path / "branches.nc", engine="h5netcdf")
    with xr.open_dataset(tmp_path / "branches.nc", engine="h5netcdf") as back:
        np.testing.assert_array_equal(back["whirling_chi"], d.whirling.chi)
        assert list(back["bifurcation_kind"].values) == ["hopf", "fold"]


def test_summary_gives_the_points_relative_to_the_reference():
    d = synthetic_diagram(reference=2.0)
    s = rs.diagram_summary(d)
    json.dumps(s)
    assert s["parameter"] == "omega" and s["reference"] == 2.0
    assert s["hopf"]["ratio"] == pytest.approx(3.5 / 2.0)
    assert s["hopf"]["subcritical"] is True  # l1 = 0.8 > 0
    (fold,) = s["folds"]
    assert fold["parameter"] == 2.2 and fold["ratio"] == pytest.approx(1.1)
    assert [p["kind"] for p in s["bifurcations"]] == ["hopf", "fold"]
    # bistable between the lowest fold and the Hopf point
    assert s["bistable_window"] == [2.2, 3.5]
    assert s["branches"]["twirling"] == dict(points=5, stop="bounds", jacobians=35)
    assert s["branches"]["whirling"]["points"] == 6
    assert s["wall_time_s"] == 1.25


def test_summary_without_a_fold_has_no_bistable_window():
    d = synthetic_diagram()
    d = dataclasses.replace(d, whirling=dataclasses.replace(d.whirling, bifurcations=()))
    s = rs.diagram_summary(d)
    assert s["folds"] == [] and "bistable_window" not in s


def test_segments_split_by_stability_and_join_up():
    # Runs of equal stability, each drawn through the first point of the next run.
    x = np.arange(6.0)
    stable = np.array([1, 1, 0, 0, 0, 1], bool)
    runs = [(list(a), s) for a, _, s in _segments(x, 10 * x, stable)]
    assert runs == [([0.0, 1.0, 2.0], True), ([2.0, 3.0, 4.0, 5.0], False), ([5.0], True)]


def test_plot_writes_the_figure_and_hands_over_the_panels(tmp_path):
    seen = {}

    def overlay(axes):
        seen.update(axes)
        axes["chi"].plot([1.0], [0.0], "x")

    path = tmp_path / "diagram.png"
    rs.plot_diagram(synthetic_diagram(), str(path), title="made up", overlay=overlay)
    assert set(seen) == {"chi", "base_torque", "end_radius", "velocity"}
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
