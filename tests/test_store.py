"""The sweep store on its own: no cluster and no integration; fake outputs stand in for a
protocol's, and real processes hold, and are killed holding, the store's lock."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import rodsde as rs

from .helpers import fake_outputs


SPEC_TEXT = """
name = "store"

[parameters]
bonds = 6

[axes]
omega_ratio = [0.9, 1.1]
alpha = [0.1, 1.5, 2.9]

[protocol]
kind = "run"
t_max = 60.0
chunk_time = 5.0
keep_series = true
"""
SPEC = rs.SweepSpec.from_dict(
    {
        "name": "store",
        "parameters": {"bonds": 6},
        "axes": {"omega_ratio": [0.9, 1.1], "alpha": [0.1, 1.5, 2.9]},
        "protocol": {"kind": "run", "t_max": 60.0, "chunk_time": 5.0, "keep_series": True},
    }
)
META = {"provenance": {"pid": 1, "host": "here"}, "wall_s": 0.5, "compile_s": 0.25}


def unreachable() -> str:
    """A scheduler address nobody listens on: a sweep that tries to compute fails."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


def files(path) -> dict:
    return {
        os.path.join(d, f): open(os.path.join(d, f), "rb").read()
        for d, _, fs in os.walk(path)
        for f in fs
    }


def test_a_new_store_is_every_point_pending(tmp_path):
    store = tmp_path / "s.zarr"
    assert not rs.SweepStore.check(store, SPEC)
    st = rs.SweepStore.open_or_create(store, SPEC)
    assert rs.SweepStore.check(store, SPEC)
    assert st.status().shape == (2, 3) and (st.status() == 0).all()
    assert os.listdir(tmp_path) == ["s.zarr"]  # made aside and renamed: no leftovers
    ds = rs.open_sweep(store)
    assert dict(ds.sizes) == {"omega_ratio": 2, "alpha": 3, "frame": 13}
    assert set(SPEC.protocol.outputs()) < set(ds.data_vars)
    assert ds.attrs["sweep_hash"] == SPEC.hash
    assert json.loads(ds.attrs["sweep_spec"]) == SPEC.to_dict()
    assert ds.t_end.attrs["units"] == "tau0" and ds.wall_s.attrs["units"] == "s"
    # the fill values of a pending point
    assert np.isnan(ds.t_end).all() and (ds.steps == -1).all() and (ds.state == "").all()
    assert not ds.decided.any() and (ds.error == "").all()
    # an empty folder is taken; the same spec opens it again
    (tmp_path / "empty.zarr").mkdir()
    rs.SweepStore.open_or_create(tmp_path / "empty.zarr", SPEC)
    assert rs.SweepStore.open_or_create(store, SPEC).status().shape == (2, 3)


def test_points_round_trip(tmp_path):
    store = tmp_path / "s.zarr"
    st = rs.SweepStore.open_or_create(store, SPEC)
    st.write((1, 2), fake_outputs(SPEC.protocol, 7), META)
    st.fail((0, 1), "ValueError: no", {})
    ds = rs.open_sweep(store)
    assert ds.status.values.tolist() == [[0, 2, 0], [0, 0, 1]]
    point = ds.sel(omega_ratio=1.1, alpha=2.9)
    assert point.state == "s7" and point.stop == "s7" and point.decided
    assert point.t_end == 7.0 and point.steps == 7 and point.n_chunks == 7
    np.testing.assert_array_equal(point.series_time, np.full(13, 7.0))
    assert json.loads(point.provenance.item()) == META["provenance"]
    assert point.wall_s == 0.5 and point.compile_s == 0.25 and point.error == ""
    failed = ds.sel(omega_ratio=0.9, alpha=1.5)
    assert failed.error == "ValueError: no" and np.isnan(failed.t_end)
    assert json.loads(failed.provenance.item()) == {} and np.isnan(failed.wall_s)
    assert isinstance(ds.state.values[0, 0], str)  # plain Python strings


def test_a_point_is_done_only_once_all_its_values_are_written(tmp_path):
    class Interrupted(Exception):
        pass

    class Breaks:
        def __array__(self, *args, **kwargs):
            raise Interrupted

    store = tmp_path / "s.zarr"
    st = rs.SweepStore.open_or_create(store, SPEC)
    values = fake_outputs(SPEC.protocol, 3)
    with pytest.raises(Interrupted):
        st.write((0, 0), dict(values, extension=Breaks()), META)
    ds = rs.open_sweep(store)
    assert ds.status[0, 0] == 0  # pending: computed again by the next run
    assert ds.state[0, 0] == "s3" and np.isnan(ds.extension[0, 0])  # the part written
    st = rs.SweepStore(store, SPEC)
    st.write((0, 0), values, META)
    assert rs.open_sweep(store).status[0, 0] == 1


def test_a_finished_store_is_returned_without_computing(tmp_path):
    store = tmp_path / "s.zarr"
    st = rs.SweepStore.open_or_create(store, SPEC)
    for k, index in enumerate(SPEC.grid.indices()):
        st.write(index, fake_outputs(SPEC.protocol, k), META)
    before = files(store)
    mtimes = {p: os.stat(p).st_mtime_ns for p in before}
    first = rs.open_sweep(store)
    reports = []
    # A sweep that had anything to compute would fail to reach this scheduler.
    ds = rs.run_sweep(SPEC, store, scheduler=unreachable(), progress=reports.append)
    assert (ds.status == 1).all() and ds.steps.values.ravel().tolist() == list(range(6))
    assert reports == [] and files(store) == before
    assert mtimes == {p: os.stat(p).st_mtime_ns for p in before}
    xr.testing.assert_identical(ds, first)
    st.fail((1, 1), "RuntimeError: lost", {})
    assert rs.run_sweep(SPEC, store, scheduler=unreachable()).status[1, 1] == 2  # kept
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler"):
        rs.run_sweep(SPEC, store, scheduler=unreachable(), retry_failed=True, connect_timeout=1.0)
    assert not os.path.exists(f"{store}.lock")


def test_a_store_of_another_spec_is_refused_untouched(tmp_path):
    spec_path = tmp_path / "sweep.toml"
    spec_path.write_text(SPEC_TEXT)
    other = rs.SweepSpec(
        rs.Grid(axes={"alpha": [0.1]}, fixed={"bonds": 6}), rs.RunToStop(10.0, 5.0)
    )
    store = tmp_path / "other.zarr"
    rs.SweepStore.open_or_create(store, other)
    before = {
        os.path.join(d, f): open(os.path.join(d, f), "rb").read()
        for d, _, fs in os.walk(store)
        for f in fs
    }
    with pytest.raises(ValueError, match="holds a sweep of another spec"):
        rs.run_sweep(rs.load_spec(spec_path), store)
    after = {p: open(p, "rb").read() for p in before}
    assert after == before and len(before) == sum(len(fs) for _, _, fs in os.walk(store))
    # the same spec, stored by a version of its protocol without one of today's outputs
    spec = rs.load_spec(spec_path)
    older = tmp_path / "older.zarr"
    rs.SweepStore.open_or_create(older, spec)
    dropped = sorted(spec.protocol.outputs())[0]
    shutil.rmtree(older / dropped)
    with pytest.raises(ValueError, match=f"holds this sweep without the outputs {dropped},"):
        rs.run_sweep(spec, older)
    assert not (older / dropped).exists() and (older / "status").exists()
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "x.txt").write_text("mine")
    with pytest.raises(ValueError, match="exists and is not a sweep store"):
        rs.run_sweep(rs.load_spec(spec_path), tmp_path / "plain")
    assert os.listdir(tmp_path / "plain") == ["x.txt"]


# ---- the lock ------------------------------------------------------------------------

HOLD = """
import sys, time
import rodsde as rs
with rs.SweepStore.lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(300)
"""


def _holder(store) -> subprocess.Popen:
    """A process that takes the lock of `store` and keeps it until it is killed."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(store)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline() == "held\n"
    return proc


def test_the_lock_is_held_by_one_holder_at_a_time(tmp_path):
    store = tmp_path / "s.zarr"
    with rs.SweepStore.lock(store):
        record = json.loads(open(f"{store}.lock").read())
        assert record["pid"] == os.getpid() and record["host"] == socket.gethostname()
        with pytest.raises(RuntimeError, match=rf"pid {os.getpid()} on "):
            with rs.SweepStore.lock(store):
                pass
    assert not os.path.exists(f"{store}.lock")  # removed on release
    with rs.SweepStore.lock(str(store) + "/"):  # one store, however it is written
        with pytest.raises(RuntimeError, match="is being written by another sweep"):
            rs.SweepStore.lock(store).__enter__()
    with rs.SweepStore.lock(tmp_path / "new" / "s.zarr"):  # in a folder not made yet
        assert os.path.exists(tmp_path / "new" / "s.zarr.lock")


@pytest.mark.slow
def test_a_store_another_process_writes_is_refused_with_one_line(tmp_path):
    spec_path = tmp_path / "sweep.toml"
    spec_path.write_text(SPEC_TEXT)
    store = tmp_path / "sweep.zarr"
    proc = _holder(store)
    try:
        holder = rf"pid {proc.pid} on {socket.gethostname()}, since [0-9T:+-]+"
        message = rf"{store} is being written by another sweep \({holder}\); wait for it"
        with pytest.raises(RuntimeError, match=message) as err:
            rs.run_sweep(SPEC, store, scheduler=unreachable())
        assert "\n" not in str(err.value)
        command = [sys.executable, "-m", "rodsde", "sweep", str(spec_path), "--quiet"]
        cli = subprocess.run(command, capture_output=True, text=True)
        assert cli.returncode == 1
        assert cli.stderr.count("\n") == 1
        assert cli.stderr.startswith(f"rodsde sweep: error: {store} is being written by")
        assert not store.exists()  # refused before anything was made
    finally:
        proc.kill()
        proc.wait()


def test_a_lock_left_by_a_killed_writer_is_taken_over(tmp_path):
    # A writer SIGKILLed while it holds the lock, in the middle of writing points: the
    # next run takes the lock over and finds every point complete or pending.
    spec_path = tmp_path / "sweep.toml"
    spec_path.write_text(SPEC_TEXT.replace("[0.1, 1.5, 2.9]", str(list(range(-3, 4)))))
    spec = rs.load_spec(spec_path)
    store = tmp_path / "sweep.zarr"
    rs.SweepStore.open_or_create(store, spec)
    write = f"""
import sys, time
import numpy as np
import rodsde as rs
from tests.helpers import fake_outputs
META = {{}}
spec = rs.load_spec({str(spec_path)!r})
with rs.SweepStore.lock({str(store)!r}):
    st = rs.SweepStore({str(store)!r}, spec)
    print("held", flush=True)
    for k, index in enumerate(spec.grid.indices()):
        st.write(index, fake_outputs(spec.protocol, k), META)
        print(k, flush=True)
    time.sleep(300)
"""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen(
        [sys.executable, "-c", write], stdout=subprocess.PIPE, text=True, cwd=root
    )
    try:
        assert proc.stdout.readline() == "held\n"
        assert proc.stdout.readline() == "0\n"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert json.loads(open(f"{store}.lock").read())["pid"] == proc.pid  # left behind
    ds = rs.open_sweep(store)
    done = ds.status.values == 1
    assert 1 <= done.sum() < spec.grid.size and (ds.status.values != 2).all()
    for name in spec.protocol.outputs():  # a point marked done has all its values
        values = ds[name].values[done]
        assert (values != "").all() if values.dtype == object else np.isfinite(values).all()
    with rs.SweepStore.lock(store):  # taken over
        st = rs.SweepStore(store, spec)
        for k, index in enumerate(spec.grid.indices()):
            if st.status()[index] != 1:
                st.write(index, fake_outputs(spec.protocol, k), META)
    assert not os.path.exists(f"{store}.lock")
    ds = rs.run_sweep(spec, store, scheduler=unreachable())
    assert (ds.status == 1).all()
    assert ds.steps.values.ravel().tolist() == list(range(spec.grid.size))
