"""A trajectory for ParaView, OVITO or VisIt: one VTK file per saved frame, written by
meshio, plus a ParaView collection (`.pvd`) that gives each file its time.

Each frame is a polyline: the beads are its points and the bonds its line cells.

- point data: `radius` (a/2, for a Tube or Glyph filter), `twist_density` Omega_3
  (rad/a, at the interior beads; NaN at the two end beads, where it is not defined).
- cell data, one value per bond: `theta` (absolute twist angle psi + Theta(t), rad),
  `psi` (co-rotating angle, rad), `bond_twist_density` (the mean of Omega_3 at the
  bond's two beads, its one interior bead for an end bond, rad/a), and the material
  frame `d1`, `d2` and the unit `tangent` (3-vectors).

Lengths in a, times in tau0. The `.pvd` index is a few lines of XML that meshio does not
write; the frames themselves are meshio's VTU (XML, binary, compressed; float64 kept
exactly) or legacy VTK.
"""

import os
import pathlib
from xml.etree import ElementTree

import meshio
import numpy as np
import xarray as xr

from ._trajectory import director_series, read_trajectory


__all__ = ["export_trajectory", "EXPORT_FORMATS"]

EXPORT_FORMATS = ("vtu", "vtk")


def export_trajectory(
    results: "str | os.PathLike | xr.Dataset",
    path: str | os.PathLike,
    *,
    format: str = "vtu",
    every: int = 1,
) -> list[str]:
    """Write the trajectory of a results file as a series of VTK files for ParaView,
    OVITO or VisIt (the data they hold: see the module's description in the docs).

    **Arguments:**

    - `results`: a results file or its `xarray.Dataset`.
    - `path`: the collection file, ending in `.pvd`; the frames go beside it as
      `STEM_00000.vtu` (or `.vtk`), numbered from 0.
    - `format`: `"vtu"` (VTK XML unstructured grid, binary and compressed) or `"vtk"`
      (legacy VTK, binary), both written by meshio.
    - `every`: export every `every`-th saved frame.

    **Returns:** the paths written, the collection file first.
    """
    if format not in EXPORT_FORMATS:
        raise ValueError(f"format must be one of {', '.join(EXPORT_FORMATS)}, got {format!r}")
    path = pathlib.Path(path)
    if path.suffix.lower() != ".pvd":
        raise ValueError(f"the export's name must end in .pvd, got {os.fspath(path)!r}")
    ds = read_trajectory(results, min_frames=1, every=every)
    theta, tangent, d1, d2 = director_series(ds)
    positions = np.asarray(ds["positions"].values, dtype=float)
    psi = np.asarray(ds["psi"].values, dtype=float)
    twist = np.asarray(ds["twist_density"].values, dtype=float)
    times = np.asarray(ds["time"].values, dtype=float)
    n_beads = positions.shape[1]
    lines = np.stack([np.arange(n_beads - 1), np.arange(1, n_beads)], axis=-1)
    nan = np.full((len(times), 1), np.nan)
    point_twist = np.concatenate([nan, twist, nan], axis=1)
    padded = np.concatenate([twist[:, :1], twist, twist[:, -1:]], axis=1)
    bond_twist = 0.5 * (padded[:, 1:] + padded[:, :-1])

    path.parent.mkdir(parents=True, exist_ok=True)
    collection = ElementTree.Element(
        "VTKFile", type="Collection", version="0.1", byte_order="LittleEndian"
    )
    entries = ElementTree.SubElement(collection, "Collection")
    written = []
    for k, t in enumerate(times):
        name = f"{path.stem}_{k:05d}.{format}"
        mesh = meshio.Mesh(
            positions[k],
            [("line", lines)],
            point_data=dict(radius=np.full(n_beads, 0.5), twist_density=point_twist[k]),
            cell_data=dict(
                theta=[theta[k]],
                psi=[psi[k]],
                bond_twist_density=[bond_twist[k]],
                d1=[d1[k]],
                d2=[d2[k]],
                tangent=[tangent[k]],
            ),
        )
        target = path.parent / name
        if format == "vtu":
            meshio.vtu.write(os.fspath(target), mesh, binary=True, compression="zlib")
        else:
            meshio.vtk.write(os.fspath(target), mesh, binary=True)
        written.append(os.fspath(target))
        ElementTree.SubElement(entries, "DataSet", timestep=repr(float(t)), part="0", file=name)
    ElementTree.indent(collection)
    ElementTree.ElementTree(collection).write(path, xml_declaration=True, encoding="utf-8")
    return [os.fspath(path), *written]
