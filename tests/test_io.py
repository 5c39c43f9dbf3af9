import json
import os
import sys

import numpy as np
import pytest
import xarray as xr

import rodsde as rs
from rodsde import _io


N_BONDS = 30
FRAMES = 20
ATTRS = dict(reduced=dict(n_bonds=N_BONDS, omega=1.5), thermal=True, seed=0, dt=None)


def _chunk(chunk, frames=FRAMES, n_bonds=N_BONDS):
    """Synthetic frames of one chunk, each a function of its time."""
    ts = (chunk * frames + 1 + np.arange(frames)) * 1e-3
    bead = np.arange(n_bonds + 1)
    positions = ts[:, None, None] * np.stack([bead, bead**2, -bead], axis=-1)
    psi = np.sin(ts[:, None] * (1 + np.arange(n_bonds)))
    obs = {name: ts * (k + 1) for k, name in enumerate(_io._TIME_SERIES)}
    obs["twist_density"] = np.cos(ts[:, None] * np.arange(n_bonds - 1))
    return ts, positions, psi, obs


def _append(results, chunk):
    ts, positions, psi, obs = _chunk(chunk)
    results.append(chunk, ts, positions, psi, obs, dt_last=1e-4 * (chunk + 1))


def _write(path, chunks):
    results = rs.ResultsFile(path)
    results.create(N_BONDS, ATTRS)
    for chunk in range(chunks):
        _append(results, chunk)
    return results


def _check_complete(path):
    """The file holds chunks 0 ... done, each whole and as written; returns done."""
    done, dt_last = rs.ResultsFile(path).progress()
    ds = rs.open_results(path)
    expected = [_chunk(c) for c in range(done + 1)]
    np.testing.assert_array_equal(ds["chunk"].values, np.repeat(np.arange(done + 1), FRAMES))
    if done >= 0:
        assert np.all(np.diff(ds["time"].values) > 0)
        assert dt_last == 1e-4 * (done + 1)
        for name, k in (("time", 0), ("positions", 1), ("psi", 2)):
            np.testing.assert_array_equal(ds[name].values, np.concatenate([e[k] for e in expected]))
        for name in [*_io._TIME_SERIES, "twist_density"]:
            np.testing.assert_array_equal(
                ds[name].values, np.concatenate([e[3][name] for e in expected])
            )
    return done


def _temp_files(directory):
    return [p for p in os.listdir(directory) if p.endswith(".tmp")]


def test_round_trip_coordinates_and_attributes(tmp_path):
    path = tmp_path / "results.nc"
    results = _write(path, 3)
    assert _check_complete(path) == 2
    assert results.attributes() == ATTRS
    t, positions, psi = results.last_frame()
    ts, p, q, _ = _chunk(2)
    assert t == ts[-1]
    np.testing.assert_array_equal(positions, p[-1])
    np.testing.assert_array_equal(psi, q[-1])
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert list(ds["xyz"].values) == ["x", "y", "z"]
        assert "xyz" in ds["positions"].coords
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds.attrs["source"] == f"rodsde {rs.__version__}"
        assert ds.attrs["title"] and ds.attrs["reduced_n_bonds"] == N_BONDS
        assert ds.attrs["history"].count("\n") == 0 and "created by" in ds.attrs["history"]
        (record,) = json.loads(ds.attrs["provenance_json"])
        assert record["versions"]["rodsde"] == rs.__version__
        assert ds.attrs["history"].startswith(record["date"])
        for name in ("time", "positions", "psi", "twist_density", "chunk", "end_radius"):
            assert ds[name].encoding["zlib"] and ds[name].encoding["complevel"] == 4
    assert _temp_files(tmp_path) == []


def test_provenance():
    record = rs.provenance()
    json.dumps(record)
    assert set(record) >= {"versions", "git_commit", "git_dirty", "date", "host", "command"}
    for name in ("rodsde", "jax", "jaxlib", "diffrax", "equinox", "numpy", "python"):
        assert record["versions"][name]
    assert record["date"].endswith("+00:00")
    assert record["command"] == sys.argv
    checkout = os.path.isdir(os.path.join(os.path.dirname(rs.__file__), "..", ".git"))
    if checkout:
        assert len(record["git_commit"]) == 40 and isinstance(record["git_dirty"], bool)


def test_continuing_a_file_records_history_but_keeps_attributes(tmp_path):
    path = tmp_path / "results.nc"
    _write(path, 2)
    _append(rs.ResultsFile(path), 2)  # as a resumed run does
    assert _check_complete(path) == 2
    assert rs.ResultsFile(path).attributes() == ATTRS
    ds = rs.open_results(path)
    assert "resumed at chunk 2 by " in ds.attrs["history"].splitlines()[1]
    records = json.loads(ds.attrs["provenance_json"])
    assert len(records) == 2 and records[1]["resumed_at_chunk"] == 2


def test_compression_shrinks_the_file(tmp_path, monkeypatch):
    _write(tmp_path / "small.nc", 10)
    monkeypatch.setattr(_io, "_COMPRESSION", {})
    _write(tmp_path / "large.nc", 10)
    small, large = (os.path.getsize(tmp_path / f"{n}.nc") for n in ("small", "large"))
    assert small < 0.7 * large
    a, b = rs.open_results(tmp_path / "small.nc"), rs.open_results(tmp_path / "large.nc")
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())
