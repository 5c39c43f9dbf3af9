"""Sweeps: a grid of runs and a protocol, run on Dask, streamed into a resumable store.

The client (the process that calls `run_sweep`) sends points to the workers of a Dask
cluster, by default a `LocalCluster` of one single-threaded worker process per core,
collects each result as it finishes (`distributed.as_completed`) and writes it to the
store at once (`rodsde.SweepStore`); it is the only process that writes. Workers are
long-lived processes: each compiles a program once per array shape (N, base, mobility)
and reuses it for every later point it gets, since every physical parameter is an array
in the compiled program. A point that raises is recorded with its error; a worker that
dies has its points sent to another (Dask retries them); a sweep that is killed is
continued by running it again, which skips the finished points. While it runs, the
client holds the store's lock (`rodsde.SweepStore.lock`): a second sweep into the same
store is refused.
"""

import contextlib
import dataclasses
import datetime
import functools
import hashlib
import json
import logging
import math
import os
import re
import threading
import time
import tomllib
import types
import typing
from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr

from ._compilation_cache import compilation_cache_dir, enable as enable_cache
from ._grid import Grid
from ._parameters import check
from ._precision import float64
from ._protocol import AbstractProtocol, Ladder, RunToStop, ThermalHold
from ._protocol_growth import GrowthRun
from ._protocol_ramp import ThermalRamp
from ._protocol_steady import AbstractCarriedProtocol, Steady
from ._provenance import provenance
from ._store import DONE, FAILED, open_sweep, PENDING, SKIPPED, SweepStore
from ._validate import is_number


__all__ = ["SweepSpec", "load_spec", "run_sweep", "run_sweeps", "SweepProgress"]

PROTOCOLS = {p.kind: p for p in (RunToStop, ThermalHold, Ladder, ThermalRamp, GrowthRun, Steady)}
CARRY_PARAMETERS = ("omega_ratio", "external_force")


def _floats(cls, fields: dict) -> dict:
    """`fields` of dataclass `cls` with integers given for float fields as floats (so
    that 20 and 20.0 in a spec file are one spec, with one hash)."""
    out = dict(fields)
    for field in dataclasses.fields(cls):
        value, kind = out.get(field.name), field.type
        floating = kind is float or (
            isinstance(kind, types.UnionType) and float in typing.get_args(kind)
        )
        if floating and isinstance(value, int) and not isinstance(value, bool):
            out[field.name] = float(value)
    return out


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep: the `grid` of points (`rodsde.Grid`) and the `protocol` run at each
    (`rodsde.RunToStop`, `rodsde.ThermalHold`, `rodsde.Ladder`, `rodsde.ThermalRamp`,
    `rodsde.GrowthRun` or `rodsde.Steady`).

    - `name`: a label, kept in the store.
    - `batch`: at most this many points of equal shape go to a worker together, as one
      vmapped ensemble (thermal holds and ramps only; 1 sends points one by one).
    - `carry`: a continuation (`rodsde.Steady` only), parameter (`omega_ratio`,
      `external_force`, varied by the grid) -> root value, in order. Each point then
      starts from the end state of its parent, not from its own shape: the point that
      differs from the root in the last-named parameter where it differs at all, and
      there has the next value toward the root's (a value of the other sign than a
      non-zero root's continues from its mirror value, e.g. the motor reversed). Only
      the roots (the root values, with any values of the other parameters) start from
      their shapes. A point runs once its parent has; the points of different branches
      run side by side (`parents`).

    Every point is checked against the protocol here, before anything runs. `hash`
    identifies the spec: a store made by another spec is refused.
    """

    grid: Grid
    protocol: AbstractProtocol
    name: str = "sweep"
    batch: int = 1
    carry: dict[str, float] | None = None

    def __post_init__(self):
        if not isinstance(self.protocol, AbstractProtocol):
            raise ValueError(f"protocol must be a sweep protocol, got {self.protocol!r}.")
        if isinstance(self.batch, bool) or not isinstance(self.batch, int) or self.batch < 1:
            raise ValueError(f"batch must be an integer >= 1, got {self.batch!r}.")
        if self.batch > 1 and not self.protocol.batchable:
            raise ValueError(
                f"batch = {self.batch}: the {self.protocol.kind} protocol runs points one at "
                f"a time (adaptive solves cannot share steps); use batch = 1."
            )
        varied = set(self.grid.axes) | set(self.grid.points)
        param = getattr(self.protocol, "param", None)
        if param in varied:
            raise ValueError(
                f"{param} is the ladder's parameter and cannot also be a grid axis or column."
            )
        seen = set()
        with float64():
            for index in self.grid.indices():
                point = self.grid.point(index)
                if point not in seen:
                    seen.add(point)
                    self.protocol.check_point(point)
        if self.carry is not None:
            self._check_carry(varied)
            self.parents  # every point has one, or is a root

    def _check_carry(self, varied):
        if not isinstance(self.carry, dict) or not self.carry:
            raise ValueError(
                f"carry must be a table of parameter = root value, got {self.carry!r}."
            )
        if not isinstance(self.protocol, AbstractCarriedProtocol):
            raise ValueError(
                f"carry needs the steady protocol (a point starts from another's end state); "
                f"the {self.protocol.kind} protocol starts every point from its own shape."
            )
        if self.batch != 1:
            raise ValueError(f"carry runs points one at a time; batch must be 1, got {self.batch}.")
        carry = {}
        for name, root in self.carry.items():
            if name not in CARRY_PARAMETERS:
                raise ValueError(
                    f"carry: {name!r} cannot be carried; one of {', '.join(CARRY_PARAMETERS)}."
                )
            if name not in varied:
                raise ValueError(f"carry: {name} must be a grid axis or a column of points.")
            root = check(name, float(root) if is_number(root) else root)
            values = self.grid.axes.get(name, self.grid.points.get(name))
            if root not in values:
                raise ValueError(f"carry: the root {name} = {root!r} is not among {list(values)}.")
            carry[name] = root
        object.__setattr__(self, "carry", carry)

    @property
    def keeps_states(self) -> bool:
        """Whether the store keeps each point's end state (a `rodsde.Steady` sweep, so
        that another sweep can start from them, and a carried one its children)."""
        return isinstance(self.protocol, AbstractCarriedProtocol)

    @functools.cached_property
    def parents(self) -> dict[tuple, tuple | None]:
        """With `carry`: each point's index -> the index of the point it starts from
        (`None` for a root); refuses a grid where a point has none."""
        if self.carry is None:
            return {i: None for i in self.grid.indices()}
        names = list(self.carry)
        by_labels, fibres = {}, {}
        for i in self.grid.indices():
            labels = self.grid.labels(i)
            key = tuple(labels[n] for n in names)
            fibre = tuple(sorted((k, v) for k, v in labels.items() if k not in self.carry))
            if (fibre, key) in by_labels:
                raise ValueError(f"carry: the point {labels} appears twice.")
            by_labels[fibre, key] = i
            fibres.setdefault(fibre, []).append(key)
        parents = {}
        for (fibre, key), i in by_labels.items():
            differs = [k for k, n in enumerate(names) if key[k] != self.carry[n]]
            if not differs:
                parents[i] = None
                continue
            k, root = differs[-1], self.carry[names[differs[-1]]]
            value, others = key[k], key[:k] + key[k + 1 :]
            mirror = root != 0 and value * root < 0
            candidates = [
                c[k]
                for c in fibres[fibre]
                if c[:k] + c[k + 1 :] == others
                and (c[k] == -value if mirror else min(value, root) <= c[k] <= max(value, root))
                and c[k] != value
            ]
            if not candidates:
                where = f"at {names[k]} = {-value!r}" if mirror else f"toward {names[k]} = {root!r}"
                raise ValueError(
                    f"carry: the point {self.grid.labels(i)} has no point to continue from "
                    f"({where}); add one."
                )
            parent = min(candidates, key=lambda v: abs(v - value))
            parents[i] = by_labels[fibre, key[:k] + (parent,) + key[k + 1 :]]
        return parents

    @functools.cached_property
    def _state_sizes(self) -> dict:
        sizes = {}
        for i in self.grid.indices():
            p = self.grid.point(i)
            if (p.bonds, p.base) not in sizes:
                with float64():
                    sizes[p.bonds, p.base] = p.rod().state_size
        return sizes

    @property
    def state_size(self) -> int:
        """The longest state vector of the grid's points (the store's `end_state`)."""
        return max(self._state_sizes.values())

    def state_size_at(self, index: tuple[int, ...]) -> int:
        """The length of the state vector at the point `index`."""
        p = self.grid.point(index)
        return self._state_sizes[p.bonds, p.base]

    def to_dict(self) -> dict:
        protocol = dict(kind=self.protocol.kind, **self.protocol.as_dict())
        out = dict(name=self.name, batch=self.batch, grid=self.grid.as_dict(), protocol=protocol)
        if self.carry is not None:  # absent otherwise: the hashes of earlier stores hold
            out["carry"] = [[k, v] for k, v in self.carry.items()]  # in order
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @property
    def hash(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict) -> "SweepSpec":
        """A spec from the contents of a spec file (see `load_spec`)."""
        data = dict(data)
        known = ("name", "batch", "parameters", "axes", "points", "protocol", "carry")
        for key in data:
            if key not in known:
                raise ValueError(f"unknown entry {key!r} in the spec; known: {', '.join(known)}.")
        for key in ("parameters", "axes", "points", "protocol", "carry"):
            if not isinstance(data.get(key, {}), dict):
                kind = type(data[key]).__name__
                raise ValueError(f"[{key}] must be a table of name = value entries, got a {kind}.")
        protocol = dict(data.get("protocol", {}))
        kind = protocol.pop("kind", None)
        if kind not in PROTOCOLS:
            raise ValueError(
                f"[protocol] kind must be one of {', '.join(PROTOCOLS)}, got {kind!r}."
            )
        cls_ = PROTOCOLS[kind]
        fields = [f.name for f in dataclasses.fields(cls_)]
        for key in protocol:
            if key not in fields:
                known = ", ".join(fields)
                raise ValueError(f"unknown field {key!r} in [protocol] ({kind}); known: {known}.")
        protocol = {k: None if v == "none" else v for k, v in protocol.items()}
        if "levels" in protocol:
            protocol["levels"] = _expand("levels", protocol["levels"])
        grid = Grid(
            axes={k: _expand(k, v) for k, v in dict(data.get("axes", {})).items()},
            points=dict(data.get("points", {})),
            fixed=dict(data.get("parameters", {})),
        )
        return cls(
            grid=grid,
            protocol=cls_(**_floats(cls_, protocol)),
            name=data.get("name", "sweep"),
            batch=data.get("batch", 1),
            carry=data.get("carry"),
        )


def _expand(name, values):
    """A list, or a table `{start, stop, num}` for `num` evenly spaced values."""
    if isinstance(values, dict):
        if set(values) != {"start", "stop", "num"}:
            raise ValueError(f"{name}: a range is {{start, stop, num}}, got keys {sorted(values)}.")
        num = values["num"]
        if not isinstance(num, int) or num < 1:
            raise ValueError(f"{name}: num must be an integer >= 1, got {num!r}.")
        return [round(float(v), 12) for v in np.linspace(values["start"], values["stop"], num)]
    return values


SPEC_SUFFIXES = (".toml", ".yaml", ".yml")


def _yaml_loader():
    import yaml

    class Loader(yaml.SafeLoader):
        """YAML as a spec file needs it: a repeated key is an error (as in TOML), and
        `1e-5` is a number (PyYAML follows YAML 1.1, where a float needs a dot)."""

        def construct_mapping(self, node, deep=False):
            if isinstance(node, yaml.MappingNode):
                seen = set()
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue
                    key = self.construct_object(key_node, deep=True)
                    if key in seen:
                        raise yaml.constructor.ConstructorError(
                            None, None, f"duplicate key {key!r}", key_node.start_mark
                        )
                    seen.add(key)
            return super().construct_mapping(node, deep=deep)

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+.0123456789"),
    )
    return Loader


def _read_yaml(f, path: str) -> dict:
    import yaml

    try:
        data = yaml.load(f, Loader=_yaml_loader())
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f" (at line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = err.problem or err.context or "syntax error"
        if err.problem and err.context and err.context_mark:  # where the construct began
            where += f", {err.context} from line {err.context_mark.line + 1}"
        raise ValueError(f"{path} is not valid YAML: {problem}{where}.") from None
    except yaml.YAMLError as err:
        raise ValueError(f"{path} is not valid YAML: {' '.join(str(err).split())}.") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(
            f"{path}: a spec is a mapping of entries (name, parameters, axes, points, "
            f"protocol), got a {type(data).__name__}."
        )
    return data


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read a sweep spec from a TOML (`.toml`) or YAML (`.yaml`, `.yml`) file, both of one
    schema (the format is in the docs, "Running at scale"); a problem in it raises a
    `ValueError` that names it."""
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in SPEC_SUFFIXES:
        raise ValueError(f"{path}: a spec file ends in .toml, .yaml or .yml, got {suffix!r}.")
    try:
        with open(path, "rb") as f:
            if suffix == ".toml":
                data = tomllib.load(f)
            else:
                data = _read_yaml(f, path)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path} is not valid TOML: {err}.") from None
    except OSError as err:
        raise ValueError(f"cannot read the spec {path}: {err.strerror}.") from None
    try:
        return SweepSpec.from_dict(data)
    except TypeError as err:  # a value of the wrong kind deep inside
        raise ValueError(f"{path}: {err}.") from None


@dataclasses.dataclass(frozen=True)
class SweepProgress:
    """One finished point, passed to `run_sweep`'s `progress` callback: its `labels`
    (the varied parameters), `outcome` (the `state` output if there is one, else
    "done", or the error), the counts `done`, `failed` and `total`, the point's run time
    on its worker `wall_s`, the time to write it `write_s`, `elapsed` and `eta` (s) of
    this run, and the `sweep`'s name."""

    labels: dict
    outcome: str
    failed_point: bool
    done: int
    failed: int
    total: int
    wall_s: float
    write_s: float
    elapsed: float
    eta: float
    sweep: str = ""


# ---- on the workers -------------------------------------------------------------------

_WORKER = {}


def _on_compile(event, duration, **kwargs):
    if event == "/jax/core/compile/backend_compile_duration":
        _WORKER["compile_s"] += duration


def _record(cache: str | bool | None) -> dict:
    if "provenance" not in _WORKER:
        import jax

        _WORKER["provenance"], _WORKER["compile_s"] = provenance(), 0.0
        jax.monitoring.register_event_duration_secs_listener(_on_compile)
        if cache is True:
            cache = compilation_cache_dir()  # this worker's, on this worker's machine
        if cache:
            enable_cache(cache, min_compile_time_secs=0.0)
    record = dict(_WORKER["provenance"], pid=os.getpid())
    record["date"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    with contextlib.suppress(ImportError, ValueError):
        from distributed import get_worker

        record["worker"] = get_worker().address
    return record


def _error(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}"


def compute(
    protocol: AbstractProtocol, points: list, cache: str | bool | None = None
) -> list[tuple]:
    """Run `protocol` at `points`, a list of (index, `RunParameters`); returns one
    (index, outputs or None, error or None, meta, {}) per point (the last is what a
    carried point passes on, `compute_carried`). A failure is returned, not raised, so
    that one point cannot take the others of its batch down. `cache`: the folder of the
    persistent compilation cache (`True`: this worker's `rodsde.compilation_cache_dir()`),
    set on a worker's first call."""
    record = _record(cache)
    start, compiled = time.perf_counter(), _WORKER["compile_s"]
    try:
        with float64():
            outputs = protocol.run([p for _, p in points])
    except Exception as err:
        if len(points) > 1:  # find the one that fails
            return [r for point in points for r in compute(protocol, [point], cache)]
        outputs, error = None, _error(err)
    else:
        error = None
    meta = _meta(record, start, compiled, len(points))
    if outputs is None:
        return [(points[0][0], None, error, meta, {})]
    return [(index, out, None, meta, {}) for (index, _), out in zip(points, outputs)]


def _meta(record: dict, start: float, compiled: float, points: int = 1) -> dict:
    """Provenance, run time and compile time per point of `points` run together since
    `start` (`time.perf_counter`) and `compiled` (the worker's compile seconds then)."""
    wall = (time.perf_counter() - start) / points
    return dict(
        provenance=record, wall_s=wall, compile_s=(_WORKER["compile_s"] - compiled) / points
    )


def _skipped(parent_status: int) -> str:
    why = {DONE: "ended off the branch", FAILED: "failed"}.get(parent_status, "was skipped")
    return f"skipped: the point it carries on from {why}"


def compute_carried(
    protocol: AbstractCarriedProtocol,
    item: tuple,
    parent: list | np.ndarray | None,
    cache: str | bool | None = None,
) -> list[tuple]:
    """Run one point `item` (index, `RunParameters`) of a carried sweep from `parent`:
    `None` (a root: from its own shape), a stored end state, or the parent's result
    (this function's return value, which Dask passes in once the parent has run). Returns
    [(index, outputs or None, error or None, meta, carried)], `carried` a dict of
    `end_state` and `carries_on`, or of `skipped` (not run: its parent failed or left
    the branch)."""
    index, point = item
    state = parent
    if isinstance(parent, list):
        _, _, error, _, carried = parent[0]
        if error is not None or not carried.get("carries_on", False):
            status = SKIPPED if carried.get("skipped") else (FAILED if error else DONE)
            return [(index, None, _skipped(status), {}, dict(skipped=True))]
        state = carried["end_state"]
    record = _record(cache)
    start, compiled = time.perf_counter(), _WORKER["compile_s"]
    carried, outputs, error = {}, None, None
    try:
        with float64():
            outputs, end_state, carries_on = protocol.run_from(point, state)
        carried = dict(end_state=end_state, carries_on=bool(carries_on))
    except Exception as err:
        error = _error(err)
    return [(index, outputs, error, _meta(record, start, compiled), carried)]


# ---- on the client --------------------------------------------------------------------


def usable_cores() -> int:
    """The cores this process may run on: its affinity on Linux (a batch job's
    allocation, a `taskset`), not the machine's count."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, timeout: float, env: dict, processes: bool):
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as err:
            raise ValueError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s "
                f"({type(err).__name__})."
            ) from None
        with client:
            yield client
        return
    n = usable_cores() if workers is None else workers
    with (
        _spawned_with(env if processes else {}),
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=processes,
            dashboard_address=":0",  # any free port: None still binds 8787
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        if processes and hasattr(os, "sched_setaffinity"):
            from ._cores import CoreShare

            client.register_plugin(CoreShare(n))
        yield client


@contextlib.contextmanager
def _spawned_with(env: dict):
    """Start the local worker processes with `env` in their environment from the start.

    A spawned worker imports the script that started the sweep again (as `__mp_main__`)
    before Dask applies a nanny's `env`, so variables read when a library is imported
    (`EQX_ON_ERROR` by Equinox, `TF_CPP_MIN_LOG_LEVEL` by XLA) would be missed by any
    script that imports rodsde at its top, and Dask's `pre-spawn-environ` yields to a
    variable already set (JAX sets `TF_CPP_MIN_LOG_LEVEL` on import). So this process's
    environment holds `env` while the cluster runs (its workers are spawned, and
    respawned, from it) and is restored when the cluster closes."""
    with _ENV_LOCK:  # sweeps in several threads: the first keeps, the last restores
        for k in env:
            _ENV_SAVED.setdefault(k, os.environ.get(k))
        _ENV_HOLDERS[0] += 1
        os.environ.update(env)
    try:
        yield
    finally:
        with _ENV_LOCK:
            _ENV_HOLDERS[0] -= 1
            if not _ENV_HOLDERS[0]:
                for k, v in _ENV_SAVED.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
                _ENV_SAVED.clear()


_ENV_LOCK, _ENV_SAVED, _ENV_HOLDERS = threading.Lock(), {}, [0]


def _skip_carried(spec: SweepSpec, st: SweepStore, status, pending: list) -> list:
    """Order the `pending` points of a carried sweep parents first, record as skipped
    those whose parent is stored failed, skipped or off the branch (and not to be run
    again), and return the rest."""

    def depth(i):
        d = 0
        while (i := spec.parents[i]) is not None:
            d += 1
        return d

    runs, out = set(pending), []
    for i in sorted(pending, key=depth):
        parent = spec.parents[i]
        if parent is None or parent in runs:
            out.append(i)
            continue
        if status[parent] == DONE and st.carries_on(parent):
            out.append(i)
            continue
        st.fail(i, _skipped(status[parent]), {}, skipped=True)
        runs.discard(i)
        status[i] = SKIPPED
    return out


def _batches(spec: SweepSpec, indices: list[tuple]) -> list[list[tuple]]:
    if spec.batch == 1:
        return [[i] for i in indices]
    groups: dict = {}
    for i in indices:
        p = spec.grid.point(i)
        groups.setdefault((p.bonds, p.base, p.mobility), []).append(i)
    return [g[k : k + spec.batch] for g in groups.values() for k in range(0, len(g), spec.batch)]


def run_sweep(
    spec: SweepSpec,
    store: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    progress: Callable[[SweepProgress], None] | None = None,
    connect_timeout: float = 10.0,
    compilation_cache: str | bool | None = None,
    processes: bool = True,
) -> xr.Dataset:
    """Run every point of `spec` not yet in the store at `store` and return the whole
    sweep (`open_sweep`).

    - `workers`: worker processes of the default `LocalCluster` (one thread each, each
      process on its own share of the cores on Linux;
      default one per core this process may use, its affinity on Linux: a batch job's
      allocation, not the node's count); `scheduler`: the address of an existing Dask scheduler
      to use instead (refused with a `ValueError` if it cannot be reached within
      `connect_timeout` s).
    - `retry_failed`: compute the points recorded as failed again (default: keep them).
    - `progress`: called with a `SweepProgress` after each point is written.
    - `compilation_cache`: a folder for JAX's persistent compilation cache on the
      workers, so that a new or restarted worker loads the integrators instead of
      compiling them (~8 s instead of ~25 s for the first point at N = 6 here), or
      `True` for each worker's `rodsde.compilation_cache_dir()` (the default folder of
      the `rodsde` commands, found on the worker's own machine); the local workers then
      run with `EQX_ON_ERROR=nan` (set it on a cluster's workers for the same effect).
    - `processes=False`: the local workers are threads of this process instead; they
      start at once and share its compiled programs (for small sweeps and tests;
      `compilation_cache` is then not used).

    The store is made on the first run and is continued by later ones (a store made by
    another spec is refused, untouched). Each point is written as soon as it finishes.
    The store is locked while this runs (`rodsde.SweepStore.lock`): a store another
    live process is writing is refused with a `RuntimeError`, before any cluster starts.
    """
    (ds,) = run_sweeps(
        [spec], [store], workers=workers, scheduler=scheduler, retry_failed=retry_failed,
        progress=progress, connect_timeout=connect_timeout,
        compilation_cache=compilation_cache, processes=processes,
    )  # fmt: skip
    return ds


def run_sweeps(
    specs: Sequence[SweepSpec],
    stores: Sequence[str | os.PathLike],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    progress: Callable[[SweepProgress], None] | None = None,
    connect_timeout: float = 10.0,
    compilation_cache: str | bool | None = None,
    processes: bool = True,
) -> list[xr.Dataset]:
    """`run_sweep` for several sweeps at once, `specs[k]` into `stores[k]`, on one
    cluster: the points of all of them are submitted together, those of an earlier spec
    ahead of a later one's (so list the sweep of the longest points first), and a
    worker that has finished one sweep's points takes the next sweep's instead of
    waiting for the others. Returns the datasets in the order of `specs`. The options
    are `run_sweep`'s; `SweepProgress.sweep` names the spec of each finished point.
    Every store is locked and checked before the cluster starts."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}.")
    specs, stores = list(specs), [os.fspath(s) for s in stores]
    if not specs or len(specs) != len(stores):
        raise ValueError(
            f"specs and stores must be as many, at least one; got {len(specs)} and {len(stores)}."
        )
    if len({os.path.abspath(s) for s in stores}) != len(stores):
        raise ValueError("stores must be different paths, one per spec.")
    todo = (PENDING, FAILED, SKIPPED) if retry_failed else (PENDING,)
    with contextlib.ExitStack() as locks:
        for store in stores:
            locks.enter_context(SweepStore.lock(store))
        complete = [
            SweepStore.check(store, spec)
            and not np.isin(SweepStore(store, spec).status(), todo).any()
            for spec, store in zip(specs, stores)
        ]
        if all(complete):
            return [open_sweep(store) for store in stores]
        # Checks inside compiled programs (`equinox.error_if`) run as host callbacks, and JAX
        # does not cache a program with callbacks on disk. With EQX_ON_ERROR=nan a failed
        # check poisons the state with NaN instead (the point then fails as non-finite), the
        # integrators can be cached, and a restarted worker loads them instead of compiling.
        # (XLA:CPU logs two spurious lines at ERROR level for every program it loads from
        # the cache, "+prefer-no-gather is not supported on the host", hence the log level.)
        env = {}
        if not processes and scheduler is None:
            compilation_cache = None  # the workers are this process: leave its settings alone
        if compilation_cache is not None:
            env = {"EQX_ON_ERROR": "nan", "TF_CPP_MIN_LOG_LEVEL": "3"}
        with _client(workers, scheduler, connect_timeout, env, processes) as client:
            from distributed import as_completed

            runs = [
                _SweepRun(spec, store, todo)
                for spec, store, done in zip(specs, stores, complete)
                if not done
            ]
            futures = {}
            for k, run in enumerate(runs):
                for future, indices in run.submit(client, compilation_cache, len(runs) - k):
                    futures[future] = (run, indices)
            for future in as_completed(futures):
                run, indices = futures[future]
                try:
                    results = future.result()
                except Exception as err:  # the task could not run (e.g. killed workers)
                    results = [(i, None, _error(err), {}, {}) for i in indices]
                # A carried point's children are submitted already: the scheduler keeps its
                # result for them while they wait.
                future.release()
                for result in results:
                    report = run.record(*result)
                    if progress is not None:
                        progress(report)
        return [open_sweep(store) for store in stores]


class _SweepRun:
    """One sweep of `run_sweeps` on the client: its store, the points to compute, and
    the counts for the progress reports."""

    def __init__(self, spec: SweepSpec, store: str, todo: tuple):
        self.spec = spec
        self.st = st = SweepStore.open_or_create(store, spec)
        status = st.status()
        pending = [i for i in spec.grid.indices() if status[i] in todo]
        if spec.keeps_states:
            pending = _skip_carried(spec, st, status, pending)
            status = st.status()
        self.pending = pending
        again = set(pending)
        self.done = int((status == DONE).sum())
        self.failed = sum(
            1 for i in spec.grid.indices() if status[i] in (FAILED, SKIPPED) and i not in again
        )
        self.computed, self.start = 0, time.perf_counter()

    def submit(self, client, cache, priority: int) -> list[tuple]:
        """Submit the pending points; returns (future, point indices) pairs."""
        spec, out = self.spec, []
        if not spec.keeps_states:
            for batch in _batches(spec, self.pending):
                points = [(i, spec.grid.point(i)) for i in batch]
                future = client.submit(
                    compute, spec.protocol, points, cache, pure=False, priority=priority
                )
                out.append((future, batch))
            return out
        submitted = {}
        for i in self.pending:  # parents before children
            parent = spec.parents[i]
            if parent is None:
                start_from = None
            elif parent in submitted:
                start_from = submitted[parent]
            else:
                start_from = self.st.end_state(parent, spec.state_size_at(parent))
            submitted[i] = client.submit(
                compute_carried, spec.protocol, (i, spec.grid.point(i)), start_from, cache,
                pure=False, priority=priority,
            )  # fmt: skip
            out.append((submitted[i], [i]))
        return out

    def record(self, index, outputs, error, meta, carried) -> SweepProgress:
        """Write one finished point to the store; returns its progress report."""
        tick = time.perf_counter()
        if error is None:
            self.st.write(index, outputs, meta, **carried)
            self.done += 1
        else:
            self.st.fail(index, error, meta, skipped=carried.get("skipped", False))
            self.failed += 1
        write = time.perf_counter() - tick
        self.computed += 1
        elapsed = time.perf_counter() - self.start
        state = (outputs or {}).get("state")
        return SweepProgress(
            labels=self.spec.grid.labels(index),
            outcome=error or ("done" if state is None or np.ndim(state) else str(state)),
            failed_point=error is not None,
            done=self.done,
            failed=self.failed,
            total=self.spec.grid.size,
            wall_s=meta.get("wall_s", math.nan),
            write_s=write,
            elapsed=elapsed,
            eta=elapsed / self.computed * (len(self.pending) - self.computed),
            sweep=self.spec.name,
        )
