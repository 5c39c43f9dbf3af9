"""The resumable store of a sweep: one zarr directory, readable with xarray.

Every output of the protocol is one array over the grid's dimensions (plus its own),
chunked one point per chunk, so that writing a point touches only that point's chunk
files. zarr writes each chunk file to a temporary name and renames it, and a point's
`status` (0 pending, 1 done, 2 failed, 3 skipped) is written after all its other
values: a process killed at any moment leaves each point either complete with `status`
set, or with `status` 0, to be computed again. The store itself is made in a temporary directory and
renamed into place, so a store either exists whole or not at all. Only one process (the
sweep's client) writes, and it holds the store's lock (`SweepStore.lock`) while it does.

Beside the outputs each point has `error` (the message of a failed point), `provenance`
(JSON: versions, git commit, date, host and worker that computed it), `wall_s` (its run
time on the worker) and `compile_s` (the XLA compilation inside that time); a
`rodsde.Steady` sweep also keeps each point's `end_state` (the state vector the points
carried on from it start from, NaN-padded to the longest) and `carries_on` (whether they
run; a point whose start failed or left the branch is skipped). The sweep's spec and
its hash are global attributes; a store is only continued by the same spec.
"""

import contextlib
import datetime
import errno
import json
import os
import shutil
import socket
import warnings
from collections.abc import Iterator

import numpy as np
import xarray as xr
import zarr

from ._provenance import provenance


__all__ = ["SweepStore", "open_sweep", "PENDING", "DONE", "FAILED", "SKIPPED"]

PENDING, DONE, FAILED, SKIPPED = 0, 1, 2, 3
STATE_DIM = "coordinate"  # the dimension of a carried sweep's end states
_TITLE = "Sweep of a rotating elastic filament (bead chain, rodsde)"
_FILL = {"f8": np.nan, "i8": -1, "bool": False, "str": ""}
_BOOKKEEPING = {
    "error": ("str", "1", "error message of a failed point"),
    "provenance": ("str", "1", "JSON: versions, git commit, date, host, worker"),
    "wall_s": ("f8", "s", "run time of the point on its worker"),
    "compile_s": ("f8", "s", "XLA compilation time within wall_s"),
}


def _array(shape, dtype):
    fill = _FILL[dtype]
    if dtype == "str":
        return np.full(shape, fill, dtype=object)
    return np.full(shape, fill, dtype={"f8": float, "i8": np.int64, "bool": bool}[dtype])


def _coord(values):
    values = np.asarray(values)
    return values.astype(object) if values.dtype.kind == "U" else values


def template(spec) -> xr.Dataset:
    """An empty store's contents for `spec` (a `rodsde.SweepSpec`): every point pending."""
    grid, protocol = spec.grid, spec.protocol
    sizes = dict(zip(grid.dims, grid.shape), **protocol.extra_dims())
    data = {}
    for name, out in protocol.outputs().items():
        dims = grid.dims + out.dims
        data[name] = xr.Variable(
            dims,
            _array([sizes[d] for d in dims], out.dtype),
            {"units": out.units, "long_name": out.long_name},
        )
    for name, (dtype, units, long_name) in _BOOKKEEPING.items():
        data[name] = xr.Variable(
            grid.dims, _array(grid.shape, dtype), {"units": units, "long_name": long_name}
        )
    if spec.keeps_states:
        data["end_state"] = xr.Variable(
            grid.dims + (STATE_DIM,),
            np.full(grid.shape + (spec.state_size,), np.nan),
            {"units": "1", "long_name": "state at the end of the point (NaN-padded)"},
        )
        data["carries_on"] = xr.Variable(
            grid.dims,
            np.zeros(grid.shape, dtype=bool),
            {"units": "1", "long_name": "whether the points carried on from this one run"},
        )
    data["status"] = xr.Variable(
        grid.dims,
        np.zeros(grid.shape, dtype=np.int8),
        {
            "long_name": "state of the point's computation",
            "flag_values": [PENDING, DONE, FAILED, SKIPPED],
            "flag_meanings": "pending done failed skipped",
        },
    )
    coords = {
        name: (dim, _coord(values))
        for name, (dim, values) in {**grid.coords(), **protocol.extra_coords()}.items()
    }
    record = provenance()
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        Conventions="CF-1.8",
        title=_TITLE,
        source=f"rodsde {record['versions']['rodsde']}",
        history=f"{record['date']} created by {' '.join(record['command'])}",
        sweep_spec=spec.to_json(),
        sweep_hash=spec.hash,
        created_provenance=json.dumps(record),
    )
    return ds


class SweepStore:
    """The store of one sweep at `path` (see the module's docstring); `open_or_create`
    makes or checks it."""

    def __init__(self, path: str | os.PathLike, spec):
        self.path, self.spec = os.fspath(path), spec
        self._group = zarr.open_group(self.path, mode="r+")
        self._arrays = {}

    @staticmethod
    def lock(path: str | os.PathLike) -> contextlib.AbstractContextManager[None]:
        """Hold the store at `path` for writing, as a context manager.

        The lock is the file `<path>.lock` beside the store, locked with `flock` and
        removed on release; it holds this process's pid, host and start time. While
        another process holds it, a second one is refused with a `RuntimeError` naming
        the store and that holder. The operating system drops the lock of a process
        that ends in any way (a crash, `SIGKILL`), so a lock left by a killed sweep does
        not block the next one: its file is taken over. (Across machines, the file
        system must support `flock`, as NFSv4 and Lustre do; where it cannot lock, a
        warning says so and the store is written without a lock.)
        """
        return _locked(os.fspath(path))

    @classmethod
    def check(cls, path: str | os.PathLike, spec) -> bool:
        """Whether a store for `spec` exists at `path` (`False`: nothing there yet).
        Refuses, touching nothing, a path holding anything else, a store made by
        another spec, or one made by an earlier version of the protocol without some of
        its outputs (the spec's hash names the protocol's settings, not its outputs)."""
        path = os.fspath(path)
        if not os.path.exists(path) or (os.path.isdir(path) and not os.listdir(path)):
            return False
        attrs = _attributes(path)
        if attrs.get("sweep_hash") != spec.hash:
            raise ValueError(
                f"{path} holds a sweep of another spec (hash {attrs.get('sweep_hash')}, "
                f"this spec {spec.hash}); give another --store or remove it."
            )
        stored = set(zarr.open_group(path, mode="r").array_keys())
        if missing := sorted(set(spec.protocol.outputs()) - stored):
            raise ValueError(
                f"{path} holds this sweep without the outputs {', '.join(missing)}, which "
                f"this version of the {spec.protocol.kind} protocol also writes (the store "
                "was made by an earlier version); give another --store or remove it."
            )
        return True

    @classmethod
    def open_or_create(cls, path: str | os.PathLike, spec) -> "SweepStore":
        """The store for `spec` at `path`, made (all points pending) if absent."""
        path = os.fspath(path)
        if not cls.check(path, spec):
            if os.path.isdir(path):
                os.rmdir(path)  # empty
            tmp = f"{path}.{socket.gethostname()}.{os.getpid()}.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            ds = template(spec)
            chunks = (1,) * len(spec.grid.dims)
            encoding = {
                name: {"chunks": chunks + v.shape[len(chunks) :]}
                for name, v in ds.data_vars.items()
            }
            try:
                ds.to_zarr(tmp, mode="w-", encoding=encoding, consolidated=False)
                os.rename(tmp, path)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        return cls(path, spec)

    def status(self) -> np.ndarray:
        """0 (pending), 1 (done), 2 (failed) or 3 (skipped) at every point, shape
        `grid.shape`."""
        return np.asarray(self._group["status"][...])

    def _array(self, name):
        if name not in self._arrays:
            self._arrays[name] = self._group[name]
        return self._arrays[name]

    def write(
        self,
        index: tuple[int, ...],
        outputs: dict,
        meta: dict,
        end_state: np.ndarray | None = None,
        carries_on: bool = True,
    ) -> None:
        """Write a finished point: its `outputs` (and in a carried sweep its `end_state`
        and `carries_on`), then `meta` (`provenance`, `wall_s`, `compile_s`), then its
        status, last."""
        for name in self.spec.protocol.outputs():
            self._array(name)[index] = outputs[name]
        if self.spec.keeps_states:
            padded = np.full(self.spec.state_size, np.nan)
            padded[: len(end_state)] = end_state
            self._array("end_state")[index] = padded
            self._array("carries_on")[index] = carries_on
        self._finish(index, DONE, "", meta)

    def fail(self, index: tuple[int, ...], error: str, meta: dict, skipped: bool = False) -> None:
        """Record a failed point with its `error` message (`skipped`: a point not run,
        since the one it carries on from failed or left the branch)."""
        self._finish(index, SKIPPED if skipped else FAILED, error, meta)

    def end_state(self, index: tuple[int, ...], size: int) -> np.ndarray:
        """The stored end state at `index` (its first `size` values)."""
        return np.asarray(self._array("end_state")[index][:size])

    def carries_on(self, index: tuple[int, ...]) -> bool:
        """Whether the points carried on from the one at `index` are to run."""
        return bool(self._array("carries_on")[index])

    def _finish(self, index, status, error, meta):
        self._array("error")[index] = error
        self._array("provenance")[index] = json.dumps(meta.get("provenance", {}))
        self._array("wall_s")[index] = meta.get("wall_s", np.nan)
        self._array("compile_s")[index] = meta.get("compile_s", np.nan)
        self._array("status")[index] = status


def _holder(fd: int) -> str:
    try:
        record = json.loads(os.pread(fd, 4096, 0).decode())
        return f"pid {record['pid']} on {record['host']}, since {record['since']}"
    except (OSError, ValueError, KeyError, TypeError):  # not written yet
        return "a process that is starting"


@contextlib.contextmanager
def _locked(path: str) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    name = f"{os.path.normpath(path)}.lock"
    os.makedirs(os.path.dirname(name) or ".", exist_ok=True)
    while True:
        fd = os.open(name, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = _holder(fd)
            os.close(fd)
            if err.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise RuntimeError(
                    f"{path} is being written by another sweep ({holder}); wait for it to "
                    f"end, or give another --store."
                ) from None
            warnings.warn(f"cannot lock {name} ({err.strerror}); writing {path} unlocked.")
            yield
            return
        # The previous holder removes the file on release: if it did so after this
        # process opened it, the lock is on a file nobody else will find. Try again.
        try:
            here, held = os.stat(name), os.fstat(fd)
            if (here.st_dev, here.st_ino) == (held.st_dev, held.st_ino):
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        since = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        record = dict(pid=os.getpid(), host=socket.gethostname(), since=since)
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(record).encode(), 0)
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(name)  # while still locked, so no one takes a file about to go
        os.close(fd)  # releases the lock


def _attributes(path: str) -> dict:
    try:
        return dict(zarr.open_group(path, mode="r").attrs)
    except (OSError, ValueError, KeyError, zarr.errors.BaseZarrError) as err:
        raise ValueError(f"{path} exists and is not a sweep store ({err}).") from None


def open_sweep(path: str | os.PathLike) -> xr.Dataset:
    """The sweep stored at `path` as one labelled `xarray.Dataset`, loaded into memory:
    dimensions the grid's axes (plus `point`, `frame`, `level` where the spec has them),
    the outputs, `status` (0 pending, 1 done, 2 failed, 3 skipped), `error`, `provenance`,
    `wall_s`, `compile_s`; the spec is the attribute `sweep_spec` (JSON)."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise ValueError(f"no sweep store at {path}.")
    if "sweep_hash" not in _attributes(path):
        raise ValueError(f"{path} is not a sweep store (no sweep_hash attribute).")
    # chunks=None: plain NumPy, never a Dask graph (which would run on any active client).
    with xr.open_zarr(path, consolidated=False, chunks=None) as ds:
        ds = ds.load()
    # zarr returns strings as NumPy's StringDType; plain Python strings read more easily.
    for name, v in list(ds.variables.items()):
        if v.dtype.kind == "T":
            ds[name] = v.astype(object)
    return ds
