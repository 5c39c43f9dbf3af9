"""Self-describing results files (netCDF4/HDF5, readable with xarray or any netCDF tool).

A file holds the saved trajectory (time, positions, co-rotating twists), every observable,
and as attributes all parameters in reduced and SI units, the solver and its step, the
seed, CF-1.8 global attributes and the provenance of the run (`provenance_json`: package
versions, git commit, date, host, command line). It grows along an unlimited `time`
dimension, one chunk at a time, so a long run that stops keeps everything up to its last
chunk and can resume.

Every change is atomic. HDF5 updates a file in place, and a process killed while it
resizes or writes can leave a file that no longer opens. So `create` writes a new file,
and `append` a copy of the current one extended by the chunk, to a temporary file
`.NAME.HOST.PID.tmp` in the same directory, flushes it to disk (`fsync`) and then
renames it over NAME (`os.replace`, atomic on POSIX and Windows). Whenever the process
is killed, NAME is the file as it was after some completed chunk, and the path stays one
plain netCDF file that any tool opens directly. The price is a copy of the file per
chunk, O(file size): the copy moves compressed bytes without decoding them, about
30 ms for a 20 MiB file, and an append to a file of the default size (N = 30, 20
frames a chunk, 500 frames in all) takes about 40 ms, against seconds of integration
per chunk. A temporary file left by a killed process is removed by the next write on
the same host. (One file per chunk plus a manifest would avoid the copy, but the path
would then be a directory that netCDF tools cannot open.)
"""

import contextlib
import json
import os
import shlex
import shutil
import socket

import h5netcdf
import h5py
import numpy as np
import xarray as xr

from ._provenance import provenance


__all__ = ["ResultsFile", "open_results"]

_TIME_SERIES = {
    "end_radius": ("a", "distance R of the free end from the x axis"),
    "end_azimuth": ("rad", "azimuth of the free end about x, accumulated step by step"),
    "chi": ("rad/tau0", "crankshaft frequency, time derivative of end_azimuth"),
    "chi_instantaneous": ("rad/tau0", "crankshaft frequency from deterministic velocities"),
    "base_torque": ("k_BT", "torque M exerted on the driven bond"),
    "base_velocity": ("a/tau0", "deterministic velocity of the base along x"),
    "omega": ("rad/tau0", "drive frequency"),
    "energy_stretch": ("k_BT", "stretching energy"),
    "energy_bend": ("k_BT", "bending energy"),
    "energy_twist": ("k_BT", "twisting energy"),
    "extension": ("1", "(x_end - x_base) / L"),
    "frame_rotation": ("rad/tau0", "rotation rate of the frame the chunk was solved in"),
}

_TITLE = "Elastohydrodynamics of a rotating elastic filament (bead chain, rodsde)"
_REFERENCES = (
    "H. Wada and R. R. Netz, Non-equilibrium hydrodynamics of a rotating filament, "
    "Europhys. Lett. 75, 645 (2006)"
)
_CHUNK_BYTES = 2**16  # target size of one HDF5 chunk before compression
_COMPRESSION = dict(compression="gzip", compression_opts=4, shuffle=True)


class ResultsFile:
    """Writer for one run's results file at `path`."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._written = False

    def create(self, n_bonds: int, attrs: dict) -> None:
        """Create the file with its dimensions and attributes (overwrites).

        `attrs` (nested dicts of numbers, strings, booleans, None, arrays) are stored
        flattened, and nested as the JSON string `attributes_json` that `attributes`
        returns; the provenance of this process is stored apart, in `provenance_json`.
        """
        record = provenance()
        with (
            _replacing(self.path, copy=False) as tmp,
            # Free space is reused across appends instead of leaking as chunks grow.
            h5netcdf.File(tmp, "w", fs_strategy="fsm", fs_persist=True) as f,
        ):
            sizes = {
                "time": None,
                "bead": n_bonds + 1,
                "bond": n_bonds,
                "vertex": n_bonds - 1,
                "xyz": 3,
            }
            f.dimensions = sizes
            xyz = f.create_variable("xyz", ("xyz",), h5py.string_dtype())
            xyz[:] = np.array(["x", "y", "z"], dtype=object)
            xyz.attrs["long_name"] = "Cartesian component"

            def var(name, dims, units, long_name, dtype="f8"):
                row = int(np.prod([sizes[d] for d in dims[1:]], dtype=int))
                frames = max(1, min(4096, _CHUNK_BYTES // (8 * row)))
                chunks = (frames, *(sizes[d] for d in dims[1:]))
                v = f.create_variable(name, dims, dtype, chunks=chunks, **_COMPRESSION)
                v.attrs["units"] = units
                v.attrs["long_name"] = long_name

            var("time", ("time",), "tau0", "time, in tau0 = a^2 / (mu0 k_BT)")
            var("positions", ("time", "bead", "xyz"), "a", "bead positions")
            var("psi", ("time", "bond"), "rad", "twist angles minus drive phase")
            var("twist_density", ("time", "vertex"), "rad/a", "Omega_3")
            for name, (units, long_name) in _TIME_SERIES.items():
                var(name, ("time",), units, long_name)
            var("chunk", ("time",), "1", "index of the chunk that wrote the frame", "i8")
            f.attrs.update(_flatten(attrs))
            f.attrs.update(
                Conventions="CF-1.8",
                title=_TITLE,
                source=f"rodsde {record['versions']['rodsde']}",
                history=_history_line(record, "created"),
                references=_REFERENCES,
            )
            f.attrs["attributes_json"] = json.dumps(attrs, default=_jsonable)
            f.attrs["provenance_json"] = json.dumps([record], default=_jsonable)
            f.attrs["chunks_done"] = -1
            f.attrs["dt_last"] = np.nan
        self._written = True

    def append(
        self,
        chunk: int,
        ts,
        positions,
        psi,
        obs: dict,
        dt_last: float,
        stopped: str | None = None,
    ) -> None:
        """Append one chunk of frames and record it as done, atomically; `stopped` records
        that the run ends with this chunk before its duration, and why."""
        with _replacing(self.path, copy=True) as tmp, h5netcdf.File(tmp, "a") as f:
            n0 = f.dimensions["time"].size
            n1 = n0 + len(ts)
            f.resize_dimension("time", n1)
            f.variables["time"][n0:n1] = np.asarray(ts)
            f.variables["positions"][n0:n1] = np.asarray(positions)
            f.variables["psi"][n0:n1] = np.asarray(psi)
            f.variables["twist_density"][n0:n1] = np.asarray(obs["twist_density"])
            for name in _TIME_SERIES:
                f.variables[name][n0:n1] = np.asarray(obs[name])
            f.variables["chunk"][n0:n1] = chunk
            f.attrs["chunks_done"] = chunk
            f.attrs["dt_last"] = float(dt_last)
            if stopped is not None:
                f.attrs["stopped"] = stopped
            if not self._written:
                # Another process continues this file: record it too.
                record = provenance()
                f.attrs["history"] = (
                    f"{f.attrs.get('history', '')}\n"
                    f"{_history_line(record, f'resumed at chunk {chunk}')}"
                ).strip()
                previous = json.loads(f.attrs.get("provenance_json", "[]"))
                f.attrs["provenance_json"] = json.dumps(
                    [*previous, dict(record, resumed_at_chunk=chunk)], default=_jsonable
                )
        self._written = True

    def progress(self) -> tuple[int, float]:
        """(last completed chunk index, last step size); (-1, nan) if none."""
        with h5netcdf.File(self.path, "r") as f:
            return int(f.attrs["chunks_done"]), float(f.attrs["dt_last"])

    def last_frame(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, positions, psi) of the last saved frame."""
        with h5netcdf.File(self.path, "r") as f:
            return (
                float(f.variables["time"][-1]),
                np.asarray(f.variables["positions"][-1]),
                np.asarray(f.variables["psi"][-1]),
            )

    def last_value(self, name: str) -> float:
        """The per-frame series `name` (e.g. `end_azimuth`) at the last saved frame."""
        with h5netcdf.File(self.path, "r") as f:
            return float(f.variables[name][-1])

    def stopped(self) -> str | None:
        """Why the run ended before its duration (a `StopRule` reason), `None` if not."""
        with h5netcdf.File(self.path, "r") as f:
            reason = f.attrs.get("stopped")
        return None if reason is None else str(reason)

    def attributes(self) -> dict:
        """The `attrs` given to `create` (not the provenance)."""
        with h5netcdf.File(self.path, "r") as f:
            return json.loads(f.attrs["attributes_json"])


def open_results(path: str | os.PathLike) -> xr.Dataset:
    """Load a results file as an `xarray.Dataset` (fully read into memory)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _history_line(record: dict, what: str) -> str:
    return f"{record['date']}: {what} by {shlex.join(record['command']) or 'python'}"


def _temp_prefix(name: str) -> str:
    return f".{name}.{socket.gethostname()}."


def _remove_stale(directory: str, name: str) -> None:
    """Remove temporary files that killed processes on this host left behind."""
    prefix = _temp_prefix(name)
    try:
        entries = os.listdir(directory or ".")
    except OSError:
        return
    for entry in entries:
        if not (entry.startswith(prefix) and entry.endswith(".tmp")):
            continue
        pid = entry[len(prefix) : -len(".tmp")]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            with contextlib.suppress(OSError):
                os.remove(os.path.join(directory, entry))
        except OSError:
            pass  # alive, or not ours to judge


@contextlib.contextmanager
def _replacing(path: str, copy: bool):
    """Yield a temporary path in `path`'s directory (a copy of `path` if `copy`); on
    success flush it to disk and rename it over `path`, on failure remove it."""
    target = os.path.realpath(path)
    directory, name = os.path.split(target)
    _remove_stale(directory, name)
    tmp = os.path.join(directory, f"{_temp_prefix(name)}{os.getpid()}.tmp")
    try:
        if copy:
            shutil.copyfile(target, tmp)
            shutil.copymode(target, tmp)
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "_"))
        elif isinstance(v, bool):
            out[key] = int(v)
        elif v is None:
            out[key] = "none"
        elif isinstance(v, (int, float, str, np.generic)):
            out[key] = v
        else:
            out[key] = json.dumps(v, default=_jsonable)
    return out
