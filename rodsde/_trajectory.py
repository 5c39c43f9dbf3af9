"""A results file read back for viewing: its frames checked, the absolute twist angles and
the material frames of every saved frame.

Shared by `rodsde.animate`, `rodsde.render_frame` and `rodsde.export_trajectory`.
Reduced units: length a, time tau0.
"""

import json
import os

import equinox as eqx
import jax
import numpy as np
import xarray as xr

from ._frames import AbstractFrame, LabFrame, material_frames, tangents, TransportFrame
from ._io import open_results
from ._precision import float64


__all__ = ["read_trajectory", "drive_phase", "frame_of", "director_series", "omega_c_of"]

_FRAMES = {"TransportFrame": TransportFrame, "LabFrame": LabFrame}
_NEEDED = ("time", "positions", "psi", "twist_density")


def read_trajectory(
    results: "str | os.PathLike | xr.Dataset", min_frames: int = 1, every: int = 1
) -> xr.Dataset:
    """The results file (or dataset) `results`, every `every`-th frame, checked to hold
    the variables of a rodsde results file and at least `min_frames` frames after the
    thinning; any problem is a `ValueError` (an `OSError` for a missing file) whose
    one-line message names it."""
    if int(every) != every or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}.")
    if isinstance(results, xr.Dataset):
        ds, name = results, "the dataset"
    else:
        name = os.fspath(results)
        if not os.path.exists(name):
            raise FileNotFoundError(f"no such results file: {name}")
        if os.path.isdir(name):
            raise IsADirectoryError(f"{name} is a directory, not a results file")
        try:
            ds = open_results(name)
        except Exception as err:  # h5py, h5netcdf and xarray raise many kinds
            raise ValueError(
                f"{name} is not a rodsde results file (not a readable netCDF/HDF5 file: "
                f"{type(err).__name__})"
            ) from None
    missing = [v for v in _NEEDED if v not in ds.variables]
    if missing:
        raise ValueError(f"{name} is not a rodsde results file (no variable {', '.join(missing)})")
    n = ds.sizes["time"]
    ds = ds.isel(time=slice(None, None, int(every)))
    kept = ds.sizes["time"]
    if kept < min_frames:
        thinned = f" (every {every} of its {n} frames)" if every > 1 else ""
        raise ValueError(
            f"{name} gives {kept} frame{'s' if kept != 1 else ''}{thinned}; "
            f"at least {min_frames} are needed"
        )
    return ds


def _attributes(ds: xr.Dataset) -> dict:
    try:
        return json.loads(ds.attrs.get("attributes_json", "{}"))
    except (TypeError, ValueError):
        return {}


def frame_of(ds: xr.Dataset) -> AbstractFrame:
    """The reference frame the file's twist angles are measured from (its `frame`
    attribute; `TransportFrame` if it has none)."""
    name = _attributes(ds).get("frame", "TransportFrame")
    if name not in _FRAMES:
        raise ValueError(f"unknown reference frame {name!r} in the results file")
    return _FRAMES[name]()


def omega_c_of(ds: xr.Dataset) -> float | None:
    """omega_c of eq. (6) recorded in the file (rad/tau0), `None` if it has none."""
    value = _attributes(ds).get("reduced", {}).get("omega_c_theory")
    return None if value is None else float(value)


def drive_phase(ds: xr.Dataset) -> np.ndarray:
    """Theta(t) (rad) at the saved times: omega t for a constant drive; for a changing
    one, Theta(t_0) = omega(t_0) t_0 and the trapezoidal integral of the saved omega
    after it (exact for a drive constant between saves)."""
    t = np.asarray(ds["time"].values, dtype=float)
    if "omega" not in ds.variables:
        return np.zeros_like(t)
    omega = np.asarray(ds["omega"].values, dtype=float)
    if np.all(omega == omega[0]):
        return omega[0] * t
    steps = 0.5 * (omega[1:] + omega[:-1]) * np.diff(t)
    return omega[0] * t[0] + np.concatenate([[0.0], np.cumsum(steps)])


@eqx.filter_jit
def _directors(frame, positions, theta):
    def one(r, th):
        t = tangents(r)
        d1, d2 = material_frames(t, frame.normals(t), th)
        return t, d1, d2

    return jax.vmap(one)(positions, theta)


def director_series(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(theta, tangents, d1, d2) of every saved frame: the absolute twist angles
    theta = psi + Theta(t) (rad, shape `(time, bonds)`) and the unit tangents and
    material directors of every bond (shape `(time, bonds, 3)`), from the file's
    reference frame (`rodsde.material_frames`)."""
    positions = np.asarray(ds["positions"].values, dtype=float)
    theta = np.asarray(ds["psi"].values, dtype=float) + drive_phase(ds)[:, None]
    with float64():  # whatever the caller's JAX setting: angles reach 1e5 rad
        t, d1, d2 = _directors(frame_of(ds), positions, theta)
    return theta, np.asarray(t), np.asarray(d1), np.asarray(d2)
