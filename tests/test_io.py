import json
import os
import random
import signal
import subprocess
import sys
import time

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


def test_readable_by_the_netcdf_c_library(tmp_path):
    netCDF4 = pytest.importorskip("netCDF4")
    path = tmp_path / "results.nc"
    _write(path, 2)
    with netCDF4.Dataset(path) as f:
        assert f.Conventions == "CF-1.8"
        assert list(f["xyz"][:]) == ["x", "y", "z"]
        assert f["positions"].filters()["zlib"]
        np.testing.assert_array_equal(f["positions"][:], rs.open_results(path)["positions"])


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


def test_failed_append_leaves_the_file_as_it_was(tmp_path):
    path = tmp_path / "results.nc"
    results = _write(path, 2)
    ts, positions, psi, obs = _chunk(2)
    del obs["chi"]
    with pytest.raises(KeyError):
        results.append(2, ts, positions, psi, obs, 1.0)
    assert _check_complete(path) == 1
    assert _temp_files(tmp_path) == []


def test_stale_temporary_file_is_removed(tmp_path):
    path = tmp_path / "results.nc"
    results = _write(path, 1)
    stale = tmp_path / f"{_io._temp_prefix('results.nc')}{2**31 - 1}.tmp"
    stale.write_bytes(b"left by a killed process")
    _append(results, 1)
    assert _temp_files(tmp_path) == []
    assert _check_complete(path) == 1


_WRITER = """
import sys, types

# rodsde's writer alone, without importing JAX.
package = types.ModuleType("rodsde")
package.__path__ = [{package!r}]
sys.modules["rodsde"] = package
from rodsde._io import ResultsFile

package.ResultsFile = ResultsFile
sys.path.insert(0, {tests!r})
from test_io import _append, _write

results = _write({path!r}, 0)
print("ready", flush=True)
for chunk in range(100_000):
    _append(results, chunk)
"""


@pytest.mark.parametrize("seed", range(4))
def test_append_survives_sigkill(tmp_path, seed):
    path = tmp_path / "results.nc"
    script = _WRITER.format(
        package=os.path.dirname(rs.__file__), tests=os.path.dirname(__file__), path=str(path)
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline() == "ready\n", proc.stderr.read()
        time.sleep(random.Random(seed).uniform(0.05, 0.5))
        assert proc.poll() is None, proc.stderr.read()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    done = _check_complete(path)
    # The writer may have been killed between writing a copy and renaming it.
    assert len(_temp_files(tmp_path)) <= 1
    results = rs.ResultsFile(path)
    for chunk in range(done + 1, done + 3):
        _append(results, chunk)
    assert _check_complete(path) == done + 2
    assert _temp_files(tmp_path) == []


_SIMULATION = """
import os, signal
import jax
import rodsde as rs
from rodsde import _io

jax.config.update("jax_enable_x64", True)

rod = rs.Rod(n_bonds=4, bend_modulus=3.0, twist_modulus=3.0, temperature=1.0, drive=2.0)
config = rs.RunConfig(t_end=0.04, chunks=4, saves_per_chunk=2, dt=1e-3, seed=7)
replace, calls = os.replace, []


def killed_on_third_append(src, dst):
    calls.append(1)
    if len(calls) == 4:  # create, then the appends of chunks 0, 1, and now 2
        os.kill(os.getpid(), signal.SIGKILL)
    replace(src, dst)


_io.os.replace = killed_on_third_append
rs.simulate(rod, rs.arc(rod, 0.3), config, {path!r})
"""


@pytest.mark.slow
def test_simulation_killed_mid_append_resumes_identically(tmp_path):
    path = tmp_path / "part.nc"
    proc = subprocess.run(
        [sys.executable, "-c", _SIMULATION.format(path=str(path))], capture_output=True, text=True
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert rs.ResultsFile(path).progress()[0] == 1
    rod = rs.Rod(n_bonds=4, bend_modulus=3.0, twist_modulus=3.0, temperature=1.0, drive=2.0)
    config = rs.RunConfig(t_end=0.04, chunks=4, saves_per_chunk=2, dt=1e-3, seed=7)
    y0 = rs.arc(rod, 0.3)
    whole = rs.simulate(rod, y0, config, tmp_path / "whole.nc")
    resumed = rs.simulate(rod, y0, config, path, resume=True)
    np.testing.assert_array_equal(resumed["positions"].values, whole["positions"].values)
    np.testing.assert_array_equal(resumed["chunk"].values, whole["chunk"].values)
    assert _temp_files(tmp_path) == []
