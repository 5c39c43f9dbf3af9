"""Figures in the style of the paper's Fig. 1(a-d).

Built on `matplotlib.figure.Figure` directly, without pyplot, so that plotting neither
selects a backend nor registers figures with pyplot's state.
"""

import os
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr


if TYPE_CHECKING:
    import matplotlib.figure


__all__ = ["plot_run"]


def plot_run(
    ds: xr.Dataset,
    path: str | os.PathLike | None = None,
    n_snapshots: int = 8,
    omega_c: float | None = None,
) -> "matplotlib.figure.Figure":
    """Snapshots (side and end views), R(t)/L, chi(t) and M(t) of a results dataset.

    Times are shown in tau0 (and in 1/omega_c if `omega_c` is given, in rad/tau0); saves
    to `path` when given. Returns the `matplotlib.figure.Figure`.
    """
    import matplotlib as mpl  # here, not on import: most uses of the package draw nothing
    from matplotlib.figure import Figure

    t = ds["time"].values
    pos = ds["positions"].values
    n_bonds = pos.shape[1] - 1
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=[1.1, 1])
    side = fig.add_subplot(grid[0:2, 0])
    end = fig.add_subplot(grid[2, 0])
    picks = np.unique(np.linspace(0, len(t) - 1, n_snapshots).round().astype(int))
    colours = mpl.colormaps["viridis"](np.linspace(0, 1, len(picks)))
    for k, c in zip(picks, colours):
        side.plot(pos[k, :, 0], pos[k, :, 1], "-o", ms=2, color=c, label=f"t = {t[k]:.3g}")
        end.plot(pos[k, :, 1], pos[k, :, 2], "-", color=c)
    side.set(xlabel="x / a", ylabel="y / a", title="(a) snapshots, side view (x-y)")
    side.set_aspect("equal", adjustable="datalim")
    side.legend(fontsize=7, loc="best")
    end.set(xlabel="y / a", ylabel="z / a", title="end view (y-z)")
    end.set_aspect("equal", adjustable="datalim")

    ax_r = fig.add_subplot(grid[0, 1])
    ax_r.semilogy(t, np.maximum(ds["end_radius"].values / n_bonds, 1e-12))
    ax_r.set(ylabel="R / L", title="(b) end-point radius")
    ax_c = fig.add_subplot(grid[1, 1], sharex=ax_r)
    ax_c.plot(t, ds["chi"].values)
    ax_c.set(ylabel=r"$\chi$  (rad / $\tau_0$)", title="(c) crankshaft frequency")
    ax_m = fig.add_subplot(grid[2, 1], sharex=ax_r)
    ax_m.plot(t, ds["base_torque"].values)
    ax_m.set(xlabel=r"t / $\tau_0$", ylabel=r"M  ($k_BT$)", title="(d) torque at the driven end")
    if omega_c is not None:
        top = ax_r.secondary_xaxis("top", functions=(lambda x: x * omega_c, lambda x: x / omega_c))
        top.set_xlabel(r"t $\omega_c$")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
