"""Sweeps on real LocalClusters, a real zarr store, and real killed processes.

The reference sweep (6 points at N = 6, ~0.3-1 s each once compiled) is computed once,
on the module's one-worker cluster; that worker compiles the integrator once and every
later sweep of the integrator in this module runs on it, warm (a worker process that
starts anew would trace the integrator again and load it from the module's compilation
cache). The tests of the machinery itself (a killed worker, `run_sweep`'s own
LocalCluster) use a protocol without physics (`helpers.Echo`), so that their workers
compile nothing.
"""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

import rodsde as rs

from .helpers import Echo


SPEC = """
name = "test"

[parameters]
bonds = 6
persistence = 1000.0
shape = "twirling_arc"

[axes]
omega_ratio = [0.9, 1.1]
alpha = {{ start = 0.1, stop = 2.9, num = 3 }}

[protocol]
kind = "run"
t_max = {t_max}
chunk_time = 5.0
time_unit = "omega_c"
rtol = 1e-5
atol = 1e-5
keep_series = true
"""
# What differs between two computations of the same point.
RUN_RECORD = ["provenance", "wall_s", "compile_s"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("jax-cache"))


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "sweep.toml"
    path.write_text(SPEC.format(t_max=60.0))
    return path


@pytest.fixture(scope="module")
def cluster(cache):
    """A one-worker LocalCluster with the environment `run_sweep` gives its own, kept
    for the module: its worker compiles the integrator once and stays warm. (One worker,
    not two: on the CI's two cores a second would compile the same program beside it.)"""
    from distributed import LocalCluster

    env = {"EQX_ON_ERROR": "nan", "TF_CPP_MIN_LOG_LEVEL": "3", "RODSDE_COMPILATION_CACHE": cache}
    with LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=":0", env=env, silence_logs=50
    ) as cluster:
        yield cluster


@pytest.fixture(scope="module")
def reference(spec_path, cache, cluster, tmp_path_factory):
    """The sweep, uninterrupted, with its progress reports."""
    store = tmp_path_factory.mktemp("reference") / "sweep.zarr"
    reports = []
    ds = rs.run_sweep(
        rs.load_spec(spec_path),
        store,
        scheduler=cluster.scheduler_address,
        progress=reports.append,
        compilation_cache=cache,
    )
    return store, ds, reports


def _physics(ds):
    """What two computations of the same sweep share: all but when, where and how long."""
    out = ds.drop_vars(RUN_RECORD)
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in ("history", "created_provenance")}
    return out


def test_sweep_is_one_labelled_dataset(reference):
    _, ds, reports = reference
    assert dict(ds.sizes) == {"omega_ratio": 2, "alpha": 3, "frame": 13}
    np.testing.assert_allclose(ds.alpha, [0.1, 1.5, 2.9])
    assert (ds.status == 1).all() and (ds.error == "").all()
    # a nearly straight rod straightens below onset; a strongly bent one folds above it
    assert ds.state.sel(omega_ratio=0.9, alpha=0.1) == "twirling"
    assert ds.state.sel(omega_ratio=1.1, alpha=2.9) == "overwhirling"
    folded = ds.sel(omega_ratio=1.1, alpha=2.9)
    assert folded.decided and folded.fold_time <= folded.t_end
    # the series stop where the run stopped (NaN after), and start from the initial arc
    assert np.isnan(folded.series_time[-1]) and folded.series_time[0] == 0
    assert np.isfinite(folded.series_extension[: folded.n_chunks.item() + 1]).all()
    record = json.loads(str(ds.provenance.values[0, 0]))
    assert record["versions"]["rodsde"] == rs.__version__ and "worker" in record
    assert json.loads(ds.attrs["sweep_spec"])["protocol"]["kind"] == "run"
    # results streamed back one by one, with an ETA that ends at zero
    assert [r.done for r in reports] == list(range(1, 7)) and reports[-1].eta == 0
    # a long-lived worker: at most its first point compiles
    assert (ds.compile_s > 0.5).sum() <= 1


def _killed_and_resumed(spec_path, store, cache, *options):
    """Start `rodsde sweep` as a subprocess, SIGKILL it (and whatever it started) once 2
    points are in the store, check what is left, and run it again to the end."""
    env = dict(os.environ, RODSDE_COMPILATION_CACHE=cache)
    command = [sys.executable, "-m", "rodsde", "sweep", str(spec_path), "--store", str(store)]
    command += list(options)
    proc = subprocess.Popen(
        command,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if os.path.exists(store) and (rs.open_sweep(store).status == 1).sum() >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the client and any cluster it started
    finally:
        proc.wait()
    partial = rs.open_sweep(store)
    assert 2 <= (partial.status == 1).sum() < 6 and (partial.status != 2).all()
    resumed = subprocess.run(command, env=env, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    lines = resumed.stdout.strip().splitlines()
    assert lines[-1].startswith("6 done, 0 failed of 6 points")
    assert "ETA" in lines[1]
    return rs.open_sweep(store)


def test_a_killed_sweep_resumes_to_the_uninterrupted_dataset(
    reference, spec_path, cache, cluster, tmp_path
):
    # On the module's cluster (--scheduler), so that the test does not compile again;
    # the slow test below kills a sweep together with the LocalCluster it started. (Next
    # to the reference's test, so that pytest-xdist sends both to one process.)
    store = tmp_path / "sweep.zarr"
    ds = _killed_and_resumed(spec_path, store, cache, "--scheduler", cluster.scheduler_address)
    xr.testing.assert_identical(_physics(ds), _physics(reference[1]))


@pytest.mark.slow
def test_a_sweep_killed_with_its_local_cluster_resumes(reference, spec_path, cache, tmp_path):
    store = tmp_path / "sweep.zarr"
    ds = _killed_and_resumed(spec_path, store, cache, "--workers", "2")
    xr.testing.assert_identical(_physics(ds), _physics(reference[1]))


ECHO = rs.SweepSpec(
    rs.Grid(axes={"omega_ratio": [0.9, 1.0, 1.1], "alpha": [0.1, 1.5, 2.9]}),
    Echo(delay=0.5),
    name="echo",
)


def test_a_killed_worker_does_not_stop_the_sweep(tmp_path):
    # On run_sweep's own LocalCluster of two worker processes.
    store = tmp_path / "sweep.zarr"
    killed = []

    def kill_when_started():
        # As soon as the first point is in, kill the worker that computed it, in the
        # middle of its next.
        while not killed:
            if os.path.exists(store):
                ds = rs.open_sweep(store)
                done = ds.provenance.values[ds.status.values == 1]
                if len(done):
                    pid = json.loads(str(done[0]))["pid"]
                    assert pid != os.getpid()
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
            time.sleep(0.02)

    killer = threading.Thread(target=kill_when_started, daemon=True)
    killer.start()
    reports = []
    ds = rs.run_sweep(ECHO, store, workers=2, progress=reports.append)
    killer.join(timeout=5)
    assert killed
    assert (ds.status == 1).all() and len(reports) == 9
    # every point as its computation on its own gives it
    protocol = dataclasses.replace(ECHO.protocol, delay=0.0)
    for index in ECHO.grid.indices():
        (expected,) = protocol.run([ECHO.grid.point(index)])
        for name, value in expected.items():
            assert np.asarray(ds[name].values[index]).tolist() == np.asarray(value).tolist()
    records = {json.loads(str(p))["pid"] for p in ds.provenance.values.ravel()}
    # the killed worker's points went to the other worker or to its successor
    assert killed[0] in records and len(records) >= 2 and os.getpid() not in records


def test_sweeps_run_together_on_one_cluster_each_into_its_store(tmp_path):
    # Two sweeps of different grids on one cluster of two worker threads: the first
    # listed runs first, and each dataset is the one run_sweep gives it alone.
    first = dataclasses.replace(ECHO, protocol=Echo(delay=0.3), name="first")
    grid = rs.Grid(axes={"omega_ratio": [1.2, 1.3]}, fixed={"alpha": 0.5})
    second = rs.SweepSpec(grid, Echo(delay=0.3, frames=2), name="second")
    stores = [tmp_path / "first.zarr", tmp_path / "second.zarr"]
    reports = []
    both = rs.run_sweeps([first, second], stores, workers=2, processes=False,
                         progress=reports.append)  # fmt: skip
    assert [r.sweep for r in reports] == ["first"] * 9 + ["second"] * 2
    assert [r.total for r in reports] == [9] * 9 + [2] * 2 and reports[-1].done == 2
    for spec, ds in zip((first, second), both):
        alone = rs.run_sweep(spec, tmp_path / f"{spec.name}-alone.zarr", workers=1, processes=False)
        for name in ("status", "value", "series", "state"):
            assert ds[name].equals(alone[name]), name
    # finished: nothing runs again, and no cluster starts
    assert rs.run_sweeps([first, second], stores, workers=2, progress=reports.append)[1].equals(
        both[1]
    )
    assert len(reports) == 11
    with pytest.raises(ValueError, match="stores must be different paths"):
        rs.run_sweeps([first, second], [stores[0], stores[0]])
    with pytest.raises(ValueError, match="specs and stores must be as many"):
        rs.run_sweeps([first, second], stores[:1])


def test_a_failing_point_is_recorded_and_the_others_finish(tmp_path):
    # N = 100 000 needs ~1 TiB for its mobility: the worker refuses that point.
    grid = rs.Grid(axes={"bonds": [6, 100_000]})
    spec = rs.SweepSpec(grid, Echo())
    store = tmp_path / "failing.zarr"
    ds = rs.run_sweep(spec, store, workers=1, processes=False)
    assert ds.status.values.tolist() == [1, 2]
    assert ds.error.values[1].startswith("ValueError: n_bonds = 100000 needs about")
    assert ds.error.values[0] == "" and ds.state.values[1] == ""
    reports = []
    rs.run_sweep(spec, store, progress=reports.append)  # failed points are kept
    assert reports == []


BAD = [
    ("[axes]\nomgea_ratio = [1.0]", "unknown parameter 'omgea_ratio'"),
    ("[axes]\nalpha = []", "axis alpha is empty"),
    ("[axes]\nalpha = [0.1, 4.0]", r"alpha must be in \[-pi, pi\] \(rad\), got 4.0"),
    ("[axes]\nbonds = [1]", "bonds must be an integer >= 2, got 1"),
    ("[axes]\nbase = ['glued']", "base must be one of clamped, axial, free"),
    ("[parameters]\ntemperature = -1.0", "temperature must be finite and >= 0"),
    ("batch = 4", "batch = 4: the run protocol runs points one at a time"),
    ("[sweep]\nx = 1", "unknown entry 'sweep'"),
]
PROTOCOL = '\n[protocol]\nkind = "run"\nt_max = 10.0\nchunk_time = 5.0\n'


@pytest.mark.parametrize("text, message", BAD)
def test_bad_specs_are_refused_with_one_line(text, message, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n" + PROTOCOL)
    with pytest.raises(ValueError, match=message) as err:
        rs.load_spec(path)
    assert "\n" not in str(err.value)


YAML = """
name: test
parameters:
  bonds: 6
  persistence: 1000.0
  shape: twirling_arc
axes:
  omega_ratio: [0.9, 1.1]
  alpha: {start: 0.1, stop: 2.9, num: 3}
protocol:
  kind: run
  t_max: 60           # an integer, as 60.0
  chunk_time: 5.0
  time_unit: omega_c
  rtol: 1e-5          # a number (YAML 1.1 alone would read a string)
  atol: 1.0e-5
  steady: null        # the default
  keep_series: true
"""


def test_a_yaml_spec_is_the_same_sweep_as_its_toml(spec_path, tmp_path):
    toml = rs.load_spec(spec_path)
    for suffix in (".yaml", ".yml"):
        path = tmp_path / f"sweep{suffix}"
        path.write_text(YAML)
        spec = rs.load_spec(path)
        assert spec == toml and spec.to_json() == toml.to_json() and spec.hash == toml.hash
    assert spec.protocol.rtol == 1e-5 and spec.grid.axes["alpha"] == (0.1, 1.5, 2.9)


@pytest.mark.parametrize(
    "text, message",
    [
        ("axes:\n  alpha: [0.1, 2.9\nprotocol: {}\n", r"sweep.yaml is not valid YAML: .*"
         r"\(at line 3, column 9\), while parsing a flow sequence from line 2\.$"),
        ("axes:\n  alpha: [0.1]\n  alpha: [0.2]\n", r"sweep.yaml is not valid YAML: "
         r"duplicate key 'alpha' \(at line 3, column 3\)\.$"),
        ("axes:\n\talpha: [0.1]\n", r"sweep.yaml is not valid YAML: .*\(at line 2, column 1\)"),
        ("- 1\n- 2\n", "sweep.yaml: a spec is a mapping of entries .*, got a list"),
        ("", r"\[protocol\] kind must be one of run, hold"),
        ("axes: {alpha: []}\n" + "protocol: {kind: run, t_max: 10, chunk_time: 5}\n",
         "axis alpha is empty"),
        ("parameters: [1, 2]\nprotocol: {kind: run, t_max: 10, chunk_time: 5}\n",
         r"\[parameters\] must be a table of name = value entries, got a list"),
    ],
)  # fmt: skip
def test_bad_yaml_specs_are_refused_with_one_line(text, message, tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        rs.load_spec(path)
    assert "\n" not in str(err.value)


def test_a_spec_is_toml_or_yaml(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text("{}")
    message = r"sweep.json: a spec file ends in .toml, .yaml or .yml, got '.json'"
    with pytest.raises(ValueError, match=message):
        rs.load_spec(path)
    with pytest.raises(ValueError, match="cannot read the spec .*missing.yaml: No such file"):
        rs.load_spec(tmp_path / "missing.yaml")


@pytest.mark.parametrize(
    "protocol, message",
    [
        (
            "kind = 'walk'",
            "kind must be one of run, hold, ladder, ramp, growth, steady, got 'walk'",
        ),
        ("kind = 'run'\nt_max = 10.0\nchunk_time = 5.0\nspeed = 2", "unknown field 'speed'"),
        ("kind = 'run'\nt_max = 0.0\nchunk_time = 5.0", "t_max must be finite and > 0"),
        ("kind = 'hold'\nt_end = 1.0", "the hold protocol is thermal: temperature must be > 0"),
        ("kind = 'ladder'\nlevels = []\nchunk_time = 1.0\nchunks = 2", "levels must not be"),
    ],
)
def test_bad_protocols_are_refused_with_one_line(protocol, message, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f"[protocol]\n{protocol}\n")
    with pytest.raises(ValueError, match=message):
        rs.load_spec(path)


def test_an_unreachable_scheduler_is_refused_and_nothing_is_written(spec_path, tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    store = tmp_path / "never.zarr"
    with pytest.raises(ValueError, match=r"cannot reach the Dask scheduler at 'tcp://127"):
        rs.run_sweep(
            rs.load_spec(spec_path), store, scheduler=f"tcp://127.0.0.1:{port}", connect_timeout=1.0
        )
    assert not store.exists()


def test_the_command_prints_one_line_for_bad_input(spec_path, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes]\nalpha = []\n" + PROTOCOL)
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde", "sweep", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 1
    assert proc.stderr.strip() == (
        "rodsde sweep: error: axis alpha is empty; give it at least one value."
    )
    assert not (tmp_path / "bad.zarr").exists()


def _carried(axes=None, points=None, carry=None, protocol=None, **spec):
    grid = rs.Grid(axes=axes or {}, points=points or {}, fixed=dict(bonds=4, base="axial"))
    protocol = protocol or rs.Steady(1.0, 2)
    return rs.SweepSpec(grid, protocol, carry=carry, **spec)


def test_carried_points_start_from_their_neighbour_toward_the_root():
    # the last-named parameter is walked back first, then the one before; a value of the
    # other sign continues from its mirror; other axes are independent continuations
    spec = _carried(
        axes=dict(omega_ratio=[-0.8, 0.8, 1.1, 1.5], external_force=[-2.0, 0.0, 1.0, 3.0],
                  persistence=[100.0, 1000.0]),
        carry={"omega_ratio": 1.1, "external_force": 0.0},
    )  # fmt: skip
    labels = spec.grid.labels

    def parent(omega, force, persistence=100.0):
        index = next(i for i in spec.grid.indices() if labels(i) == dict(
            omega_ratio=omega, external_force=force, persistence=persistence))  # fmt: skip
        p = spec.parents[index]
        return None if p is None else tuple(labels(p).values())

    assert parent(1.1, 0.0) is None and parent(1.1, 0.0, 1000.0) is None
    assert parent(1.5, 0.0) == (1.1, 0.0, 100.0)
    assert parent(0.8, 3.0) == (0.8, 1.0, 100.0)
    assert parent(0.8, -2.0) == (0.8, 0.0, 100.0)
    assert parent(-0.8, 0.0) == (0.8, 0.0, 100.0)  # the motor reversed
    assert parent(1.5, 1.0, 1000.0) == (1.5, 0.0, 1000.0)
    # a table of points: the same rule among the rows
    table = _carried(
        points=dict(omega_ratio=[1.1, 1.3, 0.9, -1.3, 1.1], external_force=[0, 0, 0, 0, 2.0]),
        carry={"omega_ratio": 1.1, "external_force": 0.0},
    )
    assert [table.parents[(k,)] for k in range(5)] == [None, (0,), (0,), (1,), (0,)]


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: _carried(axes=dict(omega_ratio=[1.0, 1.2]), carry={"omega_ratio": 1.1}),
         r"carry: the root omega_ratio = 1.1 is not among \[1.0, 1.2\]"),
        (lambda: _carried(axes=dict(omega_ratio=[1.0, 1.2]), carry={"alpha": 0.1}),
         "carry: 'alpha' cannot be carried; one of omega_ratio, external_force"),
        (lambda: _carried(axes=dict(omega_ratio=[1.0, 1.2]), carry={"external_force": 0.0}),
         "carry: external_force must be a grid axis or a column of points"),
        (lambda: _carried(axes=dict(omega_ratio=[1.0, 1.2]), carry={}),
         "carry must be a table of parameter = root value"),
        (lambda: _carried(axes=dict(omega_ratio=[1.0, -1.2]), carry={"omega_ratio": 1.0}),
         r"the point \{'omega_ratio': -1.2\} has no point to continue from \(at omega_ratio"),
        (lambda: _carried(points=dict(omega_ratio=[1.0, 1.0]), carry={"omega_ratio": 1.0}),
         "carry: the point .* appears twice"),
        (lambda: _carried(axes=dict(omega_ratio=[1.0, 1.2]), carry={"omega_ratio": 1.0},
                          protocol=rs.RunToStop(10.0, 5.0)),
         "carry needs the steady protocol"),
    ],
)  # fmt: skip
def test_bad_carries_are_refused_with_one_line(build, message):
    with pytest.raises(ValueError, match=message) as err:
        build()
    assert "\n" not in str(err.value)


def test_a_carried_spec_file_is_the_api_spec(tmp_path):
    text = """
name = "branch"
[parameters]
bonds = 4
base = "axial"
[points]
omega_ratio = [1.1, 1.3, 0.9]
[protocol]
kind = "steady"
chunk_time = 1
chunks = 2
stop_unfolded = true
[carry]
omega_ratio = 1.1
"""
    (tmp_path / "s.toml").write_text(text)
    spec = rs.load_spec(tmp_path / "s.toml")
    api = _carried(
        points=dict(omega_ratio=[1.1, 1.3, 0.9]), carry={"omega_ratio": 1.1},
        protocol=rs.Steady(1.0, 2, stop_unfolded=True), name="branch",
    )  # fmt: skip
    assert spec.hash == api.hash and spec.parents == api.parents
    # the order of the carried parameters is part of the spec; a spec without carry
    # hashes as before there was one
    both = dict(omega_ratio=[1.1, 1.3], external_force=[0.0, 1.0])
    one = _carried(axes=both, carry={"omega_ratio": 1.1, "external_force": 0.0})
    other = _carried(axes=both, carry={"external_force": 0.0, "omega_ratio": 1.1})
    assert one.hash != other.hash
    assert "carry" not in _carried(axes=both).to_dict()


_WORKER_ENVIRONMENT = """
import json, os
import equinox  # at the top, as every script does: a spawned worker imports it again
from rodsde._sweep import _client

def seen():
    import equinox._config
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return equinox._config.EQX_ON_ERROR, os.environ.get("TF_CPP_MIN_LOG_LEVEL"), cores

if __name__ == "__main__":
    before = {k: os.environ.get(k) for k in ("EQX_ON_ERROR", "TF_CPP_MIN_LOG_LEVEL")}
    env = {"EQX_ON_ERROR": "nan", "TF_CPP_MIN_LOG_LEVEL": "3"}
    with _client(2, None, 30.0, env, True) as client:
        workers = list(client.scheduler_info()["workers"])
        runs = [client.submit(seen, pure=False, workers=[w]) for w in workers]
        print(json.dumps(client.gather(runs)))
    print(json.dumps(before == {k: os.environ.get(k) for k in before}))
"""


def test_local_workers_get_their_environment_and_their_own_cores(tmp_path):
    # Equinox reads EQX_ON_ERROR on import, and the sweep's worker processes import the
    # calling script again before Dask applies a nanny's env: without the variable at
    # spawn their integrators keep host callbacks, which the compilation cache refuses.
    # Each worker also keeps to its own core (where the OS lets a process choose).
    script = tmp_path / "script.py"
    script.write_text(_WORKER_ENVIRONMENT)
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    workers, restored = map(json.loads, proc.stdout.split("\n")[:2])
    assert restored is True
    assert [w[:2] for w in workers] == [["nan", "3"]] * 2
    if hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) >= 2:
        a, b = (set(w[2]) for w in workers)
        assert a and b and a.isdisjoint(b)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux affinity")
def test_local_clusters_count_the_cores_this_process_may_use():
    # A batch job's allocation (here one core, by affinity) sets the default number of
    # local workers, not the machine's core count.
    code = (
        "import os; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
        "from rodsde._sweep import usable_cores; print(usable_cores(), os.cpu_count())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    used, machine = map(int, out.stdout.split())
    assert used == 1 and machine == os.cpu_count()
