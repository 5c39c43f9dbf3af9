"""The 3-D view of a rod: beads, the material frame as a ribbon, the rotation axis, and a
side panel of R/L, chi and M against time with a cursor.

The rod is drawn by an orthographic camera of our own on a plain 2-D `Axes`: every bead
(a disc of diameter a, the exact image of a sphere), every half of the ribbon and every
dash of the rotation axis is one polygon, and the polygons are painted back to front.
matplotlib's `mplot3d` sorts whole collections, not their pieces, so a ribbon that
winds around the axis would be drawn through itself. In the view's data coordinates one
unit is one bead diameter a, so the image of a configuration can be checked in pixels.

Built on `matplotlib.figure.Figure` without pyplot, like `rodsde.plot_run`: the user's
backend is never changed.
"""

import dataclasses
import os
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from ._trajectory import _attributes, director_series, omega_c_of, read_trajectory


if TYPE_CHECKING:
    import matplotlib.figure


__all__ = ["render_frame", "view_basis", "VIEWS", "Scene"]

VIEWS = ("lab", "co-rotating")
BEAD_COLOUR = (0.32, 0.36, 0.42)  # beads, slate
BACK_COLOUR = (0.88, 0.88, 0.86)  # the -d1 half of the ribbon
RIBBON_HALF_WIDTH = 1.0  # a: the ribbon reaches a/2 beyond the beads
_ANGLES = np.linspace(0, 2 * np.pi, 17)[:-1]
_DISC = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=-1)  # unit circle, 16 vertices


def view_basis(elevation: float, azimuth: float) -> np.ndarray:
    """Rows (right, up, towards the camera) of the orthographic camera, as unit vectors
    in the lab frame. `elevation` and `azimuth` in degrees: (0, 0) looks down -z with x
    to the right and y up; the azimuth turns the camera towards +x, the elevation lifts
    it towards +y. The rotation axis x stays horizontal on the screen (pointing right
    for |azimuth| < 90); looking along it (azimuth +-90, elevation 0) right is y^ x w."""
    el, az = np.radians(elevation), np.radians(azimuth)
    w = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    right = np.array([1.0, 0.0, 0.0]) - w[0] * w
    if np.linalg.norm(right) < 1e-9:
        right = np.cross([0.0, 1.0, 0.0], w)
    right /= np.linalg.norm(right)
    up = np.cross(w, right)
    return np.stack([right, up, w])


def _turn_about_x(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors `v` (frames, ..., 3) about x by `angle` (frames,)."""
    c = np.cos(angle).reshape(-1, *([1] * (v.ndim - 2)))
    s = np.sin(angle).reshape(c.shape)
    y, z = v[..., 1], v[..., 2]
    return np.stack([v[..., 0], c * y - s * z, s * y + c * z], axis=-1)


@dataclasses.dataclass
class _Frames:
    t: np.ndarray  # (time,)
    r: np.ndarray  # (time, beads, 3), in the view's frame
    d1: np.ndarray  # (time, bonds, 3)
    d2: np.ndarray
    twist: np.ndarray  # (time, vertices), rad/a
    series: dict  # name -> (time,)
    shift: np.ndarray  # (time,): x of the base, subtracted from r when following it (a)


def _prepare(ds: xr.Dataset, view: str, follow: bool) -> _Frames:
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    r = np.asarray(ds["positions"].values, dtype=float)
    _, _, d1, d2 = director_series(ds)
    if view == "co-rotating" and "end_azimuth" in ds.variables:
        # Turn back by the free end's accumulated azimuth (the integral of chi): a rod
        # that whirls rigidly at chi, the overwhirled state, stands still.
        phi = -np.asarray(ds["end_azimuth"].values, dtype=float)
        r, d1, d2 = (_turn_about_x(v, phi) for v in (r, d1, d2))
    shift = r[:, 0, 0].copy() if follow else np.zeros(len(r))
    r = r - np.stack([shift, 0 * shift, 0 * shift], axis=-1)[:, None]
    n = r.shape[1] - 1
    series = {}
    for name, scale in (("end_radius", 1.0 / n), ("chi", 1.0), ("base_torque", 1.0)):
        if name in ds.variables:
            series[name] = np.asarray(ds[name].values, dtype=float) * scale
    return _Frames(
        t=np.asarray(ds["time"].values, dtype=float),
        r=r,
        d1=d1,
        d2=d2,
        twist=np.asarray(ds["twist_density"].values, dtype=float),
        series=series,
        shift=shift,
    )


def _title(ds: xr.Dataset) -> str:
    attrs = _attributes(ds)
    reduced = attrs.get("reduced", {})
    parts = []
    if "n_bonds" in reduced:
        parts.append(f"N = {reduced['n_bonds']}")
    if "persistence_ratio" in reduced:
        parts.append(f"$L_p/L$ = {reduced['persistence_ratio']:g}")
    if "omega_ratio" in reduced:
        parts.append(rf"$\omega/\omega_c$ = {reduced['omega_ratio']:g}")
    if "thermal" in attrs:
        parts.append("thermal" if attrs["thermal"] else "T = 0")
    if attrs.get("base", "clamped") != "clamped":
        parts.append(f"{attrs['base']} base")
    return ", ".join(parts)


class Scene:
    """A figure showing one frame at a time of a trajectory (see `render_frame`)."""

    def __init__(
        self,
        ds: xr.Dataset,
        *,
        view: str = "lab",
        size: tuple[int, int] = (720, 400),
        elevation: float = 20.0,
        azimuth: float = 35.0,
        ribbon: bool = True,
        omega_c: float | None = None,
        dpi: int = 100,
    ):
        width, height = _size(size)
        # A clamped base stays at the origin; a sliding or free one is followed, and the
        # dashes of the axis move past it.
        self.clamped = _attributes(ds).get("base", "clamped") == "clamped"
        self.frames = f = _prepare(ds, view, follow=not self.clamped)
        self.ribbon = ribbon
        self.omega_c = omega_c if omega_c is not None else omega_c_of(ds)
        self.camera = view_basis(elevation, azimuth)
        x_max = float(f.r[..., 0].max())
        x_min = float(f.r[..., 0].min())
        self.axis_x = (min(x_min, 0.0) - 1.5, x_max + 2.0)

        # matplotlib here, not on import: most uses of the package draw nothing
        import matplotlib as mpl
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure

        self.fig = fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        fig.set_layout_engine("constrained")
        fs = max(6.0, 8.0 * min(width / 720, height / 400))
        panels = len(f.series)
        grid = fig.add_gridspec(max(panels, 1), 2, width_ratios=[1.65, 1])
        self.ax = ax = fig.add_subplot(grid[:, 0])
        ax.set_axis_off()
        self.polys = PolyCollection([], linewidths=0.4, antialiaseds=True)
        ax.add_collection(self.polys)

        # Fixed limits that hold every frame (with the ribbon and the axis).
        pad = RIBBON_HALF_WIDTH + 0.8
        screen = f.r @ self.camera[:2].T
        ends = np.array([[self.axis_x[0], 0, 0], [self.axis_x[1], 0, 0]]) @ self.camera[:2].T
        lo = np.minimum(screen.min(axis=(0, 1)), ends.min(axis=0)) - pad
        hi = np.maximum(screen.max(axis=(0, 1)), ends.max(axis=0)) + pad
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        view_name = "lab frame" if view == "lab" else r"turning with the free end ($\chi$)"
        if not self.clamped:
            view_name += ", following the base"
        ax.set_title(f"{_title(ds)}\n{view_name}", fontsize=fs)
        self.clock = ax.text(0.01, 0.01, "", transform=ax.transAxes, fontsize=fs)

        span = max(np.max(np.abs(f.twist)), 1e-12)
        self.norm = mpl.colors.Normalize(-span, span)
        self.cmap = mpl.colormaps["coolwarm"]
        if ribbon:
            bar = fig.colorbar(
                mpl.cm.ScalarMappable(self.norm, self.cmap),
                ax=ax,
                orientation="horizontal",
                fraction=0.04,
                pad=0.02,
                shrink=0.55,
            )
            bar.set_label(r"twist density $\Omega_3$ (rad/$a$) on the $d_1$ side", fontsize=fs)
            bar.ax.tick_params(labelsize=fs * 0.85)

        self.cursors = []
        labels = {
            "end_radius": "R / L",
            "chi": r"$\chi$ (rad/$\tau_0$)",
            "base_torque": r"M ($k_BT$)",
        }
        first = None
        for k, (name, values) in enumerate(f.series.items()):
            axk = fig.add_subplot(grid[k, 1], sharex=first)
            first = first or axk
            positive = values[values > 0]
            if name == "end_radius" and positive.size and positive.max() > 10 * positive.min():
                axk.semilogy(f.t, np.maximum(values, 1e-12), lw=1)
                axk.yaxis.set_minor_formatter(mpl.ticker.NullFormatter())
            else:
                axk.plot(f.t, values, lw=1)
            axk.set_ylabel(labels[name], fontsize=fs)
            axk.tick_params(labelsize=fs * 0.85)
            if k < panels - 1:
                axk.tick_params(labelbottom=False)
            line = axk.axvline(f.t[0], color="0.3", lw=0.8)
            (dot,) = axk.plot([f.t[0]], [values[0]], "o", ms=3, color="C3")
            self.cursors.append((line, dot, values))
        if first is not None:
            axk.set_xlabel(r"t / $\tau_0$", fontsize=fs)
            if self.omega_c is not None:
                oc = self.omega_c
                top = first.secondary_xaxis("top", functions=(lambda x: x * oc, lambda x: x / oc))
                top.set_xlabel(r"t $\omega_c$", fontsize=fs)
                top.tick_params(labelsize=fs * 0.85)
        self.index = None
        self.show(0)
        fig.canvas.draw()
        # Freeze the layout: the moving clock must not shift the panels between frames.
        fig.set_layout_engine("none")

    @property
    def n_frames(self) -> int:
        return len(self.frames.t)

    def show(self, i: int) -> None:
        """Draw frame `i` (0-based)."""
        f = self.frames
        polys, colours, depths = self._rod(f.r[i], f.d1[i], f.d2[i], f.twist[i], f.shift[i])
        order = np.argsort(depths, kind="stable")
        self.polys.set_verts([polys[j] for j in order])
        self.polys.set_facecolor(colours[order])
        self.polys.set_edgecolor(np.clip(colours[order] * 0.8, 0, 1))
        t = f.t[i]
        stamp = rf"t = {t:.4g} $\tau_0$"
        if self.omega_c is not None:
            stamp += rf" = {t * self.omega_c:.4g} / $\omega_c$"
        if not self.clamped:
            stamp += f"\nbase at x = {f.shift[i]:.4g} a"
        self.clock.set_text(stamp)
        for line, dot, values in self.cursors:
            line.set_xdata([t, t])
            dot.set_data([t], [values[i]])
        self.index = i

    def _rod(self, r, d1, d2, twist, shift):
        """Polygons (screen coordinates), RGBA colours and depths of one frame."""
        cam = self.camera
        polys, colours, depths = [], [], []

        def add(points3, colour):
            screen = points3 @ cam[:2].T
            polys.append(screen)
            colours.append(colour)
            depths.append(float(np.mean(points3 @ cam[2])))

        # Rotation axis, dashed, one polygon per dash so the rod passes in front and behind.
        x0, x1 = self.axis_x
        edges = np.arange(x0 - shift % 1.6, x1, 0.8)
        edges = edges[: len(edges) // 2 * 2]
        for a, b in zip(edges[::2], edges[1::2]):
            seg = np.array([[a, 0, 0], [b, 0, 0]])
            screen = seg @ cam[:2].T
            normal = np.array([-(screen[1, 1] - screen[0, 1]), screen[1, 0] - screen[0, 0]])
            normal *= 0.06 / max(np.linalg.norm(normal), 1e-12)
            polys.append(np.concatenate([screen - normal, screen[::-1] + normal]))
            colours.append((0.1, 0.1, 0.1, 1.0))
            depths.append(float(np.mean(seg @ cam[2])))
        if self.clamped:
            plate = np.array([[-0.6, y, z] for y, z in ((-2, -2), (2, -2), (2, 2), (-2, 2))])
            add(plate, (0.6, 0.6, 0.6, 0.45))

        if self.ribbon:
            # A strip through the bead centres along d1, vertices at the beads at the ends
            # and at the bond midpoints in between (each bond's own d1 there).
            mid = 0.5 * (r[1:] + r[:-1])
            centre = np.concatenate([r[:1], mid, r[-1:]])
            d = np.concatenate([d1[:1], d1, d1[-1:]])
            normal = np.concatenate([d2[:1], d2, d2[-1:]])
            # Piece j runs from centre j to centre j + 1 and holds bead j; the end
            # pieces take the twist of their nearest interior bead.
            omega3 = np.concatenate([twist[:1], twist, twist[-1:]])
            for j in range(len(centre) - 1):
                shade = 0.55 + 0.45 * abs(float(0.5 * (normal[j] + normal[j + 1]) @ cam[2]))
                front = np.array(self.cmap(self.norm(omega3[j])))
                for sign, base in ((1.0, front), (-1.0, np.array((*BACK_COLOUR, 1.0)))):
                    w = sign * RIBBON_HALF_WIDTH
                    edge = (centre[j + 1] + w * d[j + 1], centre[j] + w * d[j])
                    quad = np.array([centre[j], centre[j + 1], *edge])
                    add(quad, (*(base[:3] * shade), 1.0))
        for k, point in enumerate(r):
            screen = point @ cam[:2].T
            polys.append(screen + 0.5 * _DISC)
            colours.append((*BEAD_COLOUR, 1.0))
            depths.append(float(point @ cam[2]))
        return polys, np.asarray(colours), np.asarray(depths)


def _size(size) -> tuple[int, int]:
    try:
        width, height = (int(s) for s in size)
        ok = all(int(s) == s for s in size)
    except (TypeError, ValueError):
        ok = False
    if not ok or width < 160 or height < 120:
        raise ValueError(
            f"size must be two whole numbers of pixels, width >= 160 and height >= 120, "
            f"got {size!r}"
        )
    return width, height


def render_frame(
    results: "str | os.PathLike | xr.Dataset",
    index: int = -1,
    path: str | os.PathLike | None = None,
    *,
    view: str = "lab",
    size: tuple[int, int] = (720, 400),
    elevation: float = 20.0,
    azimuth: float = 35.0,
    ribbon: bool = True,
    omega_c: float | None = None,
) -> "matplotlib.figure.Figure":
    """One frame of `rodsde.animate` as a figure: the rod in 3-D beside R/L, chi and M
    against time with a cursor at the frame's time.

    **Arguments:**

    - `results`: a results file or its `xarray.Dataset` (`rodsde.open_results`).
    - `index`: the saved frame to show (negative counts from the end).
    - `path`: where to save the image (any format matplotlib writes), optional.
    - `view`: `"lab"`, or `"co-rotating"`: turned back about x by the free end's
      accumulated azimuth (the integral of chi), in which a steadily overwhirling rod
      stands still.
    - `size`: (width, height) in pixels.
    - `elevation`, `azimuth`: the camera (degrees, see `view_basis`); (0, 0) looks down
      -z at the x-y plane.
    - `ribbon`: draw the material frame as a ribbon along d1 (its d1 half coloured by
      the twist density Omega_3); otherwise beads only.
    - `omega_c`: frequency (rad/tau0) for the time stamp in 1/omega_c; default the
      file's eq. (6) value.

    **Returns:** the `matplotlib.figure.Figure`; its first axes is the 3-D view, whose
    data coordinates are the camera's (right, up) in units of a.
    """
    ds = read_trajectory(results, min_frames=1)
    n = ds.sizes["time"]
    if not -n <= index < n:
        raise ValueError(f"index {index} is out of range for {n} frames")
    scene = Scene(
        ds,
        view=view,
        size=size,
        elevation=elevation,
        azimuth=azimuth,
        ribbon=ribbon,
        omega_c=omega_c,
    )
    scene.show(index % n)
    if path is not None:
        scene.fig.savefig(path, dpi=scene.fig.dpi)
    return scene.fig
