"""Self-describing results files (netCDF4/HDF5, readable with xarray or any netCDF tool).

A file holds the saved trajectory (time, positions, co-rotating twists), every observable,
and as attributes all parameters in reduced and SI units, the solver and its step, the
seed and the package version. It grows along an unlimited `time` dimension, one chunk at
a time, so a long run that stops keeps everything up to its last chunk and can resume.
"""

import json
import os

import h5netcdf
import numpy as np
import xarray as xr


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


class ResultsFile:
    """Writer for one run's results file at `path`."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)

    def create(self, n_bonds: int, attrs: dict) -> None:
        """Create the file with its dimensions and attributes (overwrites)."""
        with h5netcdf.File(self.path, "w") as f:
            f.dimensions = {
                "time": None,
                "bead": n_bonds + 1,
                "bond": n_bonds,
                "vertex": n_bonds - 1,
                "xyz": 3,
            }
            _var(f, "time", ("time",), "tau0", "time, in tau0 = a^2 / (mu0 k_BT)")
            _var(f, "positions", ("time", "bead", "xyz"), "a", "bead positions")
            _var(f, "psi", ("time", "bond"), "rad", "twist angles minus drive phase")
            _var(f, "twist_density", ("time", "vertex"), "rad/a", "Omega_3")
            for name, (units, long_name) in _TIME_SERIES.items():
                _var(f, name, ("time",), units, long_name)
            _var(f, "chunk", ("time",), "1", "index of the chunk that wrote the frame", "i8")
            f.attrs.update(_flatten(attrs))
            f.attrs["attributes_json"] = json.dumps(attrs, default=_jsonable)
            f.attrs["chunks_done"] = -1
            f.attrs["dt_last"] = np.nan

    def append(self, chunk: int, ts, positions, psi, obs: dict, dt_last: float) -> None:
        """Append one chunk of frames and record it as done."""
        with h5netcdf.File(self.path, "a") as f:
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

    def mark_stopped(self, reason: str) -> None:
        """Record that the run ended early, and why (a `StopRule` reason)."""
        with h5netcdf.File(self.path, "a") as f:
            f.attrs["stopped"] = reason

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

    def attributes(self) -> dict:
        with h5netcdf.File(self.path, "r") as f:
            return json.loads(f.attrs["attributes_json"])


def open_results(path: str | os.PathLike) -> xr.Dataset:
    """Load a results file as an `xarray.Dataset` (fully read into memory)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _var(f, name, dims, units, long_name, dtype="f8"):
    v = f.create_variable(name, dims, dtype)
    v.attrs["units"] = units
    v.attrs["long_name"] = long_name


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
