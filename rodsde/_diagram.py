"""The bifurcation diagram as data and as a figure: a labelled xarray Dataset (one
dimension per branch) and chi, M, R/L and V_par against the parameter, stable branches
solid and unstable ones dashed, folds and Hopf points marked."""

import json
from collections.abc import Callable

import numpy as np
import xarray as xr

from ._bifurcation import BifurcationDiagram
from ._continuation import Branch


__all__ = ["diagram_dataset", "diagram_summary", "plot_diagram"]

_ATTRS = dict(  # name: (units, long_name)
    chi=("rad/tau0", "crankshaft frequency chi"),
    base_torque=("k_BT", "base torque M"),
    end_radius_over_length=("1", "end radius R/L"),
    base_velocity=("a/tau0", "propulsion velocity V_par"),
    extension=("1", "extension (x_end - x_base)/L"),
)


def _branch_variables(branch: Branch, n_bonds: int) -> dict:
    dim = f"{branch.name}_point"
    values = dict(
        chi=branch.chi,
        base_torque=branch.base_torque,
        end_radius_over_length=branch.end_radius / n_bonds,
        base_velocity=branch.velocity,
        extension=branch.extension,
    )
    out = {
        f"{branch.name}_{branch.parameter}": (dim, branch.values, {"long_name": branch.parameter}),
        f"{branch.name}_stable": (dim, branch.stable.astype(np.int8), {"long_name": "stable (1)"}),
        f"{branch.name}_arclength": (dim, branch.arclength, {"units": "scaled arclength"}),
    }
    for name, v in values.items():
        out[f"{branch.name}_{name}"] = (dim, v, dict(zip(("units", "long_name"), _ATTRS[name])))
    ev = branch.eigenvalues
    attrs = {"units": "1/tau0", "long_name": "leading eigenvalues (co-rotating frame)"}
    out[f"{branch.name}_eigenvalue_real"] = ((dim, "mode"), ev.real, attrs)
    out[f"{branch.name}_eigenvalue_imag"] = ((dim, "mode"), ev.imag, attrs)
    out[f"{branch.name}_state"] = ((dim, "state"), branch.ys, {"long_name": "state y at t = 0"})
    return out


def diagram_dataset(diagram: BifurcationDiagram, attrs: dict | None = None) -> xr.Dataset:
    """The diagram as an `xarray.Dataset`: for each branch `b` (`twirling`, `whirling`)
    the parameter `b_<name>`, `b_chi`, `b_base_torque`, `b_end_radius_over_length`,
    `b_base_velocity`, `b_extension`, `b_stable`, the leading eigenvalues and the states
    along the dimension `b_point`; the bifurcation points along `bifurcation`; the Hopf
    direction and `attrs` as attributes (nested values as JSON strings)."""
    n_bonds = diagram.twirling.ys.shape[1]
    n_bonds = (n_bonds - 3) // 4
    data = {}
    for branch in diagram.branches:
        data.update(_branch_variables(branch, n_bonds))
    points = diagram.bifurcations
    rows = [p.as_dict() for p in points]
    names = ("parameter", "chi", "eigenvalue_real", "eigenvalue_imag", "velocity", "base_torque")
    for key in names:
        data[f"bifurcation_{key}"] = ("bifurcation", np.array([r[key] for r in rows], dtype=float))
    data["bifurcation_end_radius_over_length"] = (
        "bifurcation",
        np.array([r["end_radius"] / n_bonds for r in rows], dtype=float),
    )
    ds = xr.Dataset(
        data,
        coords=dict(
            bifurcation_kind=("bifurcation", np.array([r["kind"] for r in rows], dtype=object)),
            bifurcation_branch=("bifurcation", np.array([r["branch"] for r in rows], dtype=object)),
        ),
    )
    meta = dict(
        parameter=diagram.parameter,
        reference=diagram.reference,
        hopf=json.dumps(diagram.hopf.as_dict()),
        wall_time_s=diagram.wall_time_s,
    )
    for key, value in (attrs or {}).items():
        meta[key] = value if isinstance(value, (str, int, float)) else json.dumps(value)
    ds.attrs.update(meta)
    return ds


def diagram_summary(diagram: BifurcationDiagram) -> dict:
    """The bifurcation points and the Hopf direction as a JSON-ready dict; parameter
    values also relative to `diagram.reference` (eq. (6) omega_c for omega)."""
    ref = diagram.reference
    hopf = diagram.hopf.as_dict()
    hopf["ratio"] = hopf["parameter"] / ref
    points = []
    for p in diagram.bifurcations:
        row = p.as_dict()
        row["ratio"] = row["parameter"] / ref
        points.append(row)
    folds = [p for p in points if p["kind"] == "fold"]
    out = dict(
        parameter=diagram.parameter,
        reference=ref,
        hopf=hopf,
        folds=folds,
        bifurcations=points,
        branches={
            b.name: dict(points=len(b), stop=b.stop, jacobians=b.newton_iterations)
            for b in diagram.branches
        },
        wall_time_s=diagram.wall_time_s,
    )
    if folds:
        out["bistable_window"] = [min(f["parameter"] for f in folds), hopf["parameter"]]
    return out


def _segments(x, y, stable):
    """Runs of equal stability, each including the first point of the next run, so that
    the drawn curve is continuous."""
    start = 0
    for i in range(1, len(x) + 1):
        if i == len(x) or stable[i] != stable[start]:
            stop = min(i + 1, len(x))
            yield x[start:stop], y[start:stop], bool(stable[start])
            start = i


def plot_diagram(
    diagram: BifurcationDiagram,
    path: str,
    title: str | None = None,
    overlay: Callable[[dict], None] | None = None,
):
    """Write the diagram's figure to `path`: chi, M, R/L and V_par against the
    parameter over its reference, stable solid, unstable dashed, folds (triangles) and
    Hopf points (circles) marked. `overlay(axes)`, if given, draws more on the panels
    before the figure is saved (`axes` by name: `"chi"`, `"base_torque"`,
    `"end_radius"` (R/L), `"velocity"`; x is the parameter over its reference)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = diagram.reference
    n_bonds = (diagram.twirling.ys.shape[1] - 3) // 4
    panels = [
        ("chi", r"$\chi$ (rad/$\tau_0$)", 1.0),
        ("base_torque", r"$M$ ($k_BT$)", 1.0),
        ("end_radius", r"$R/L$", 1.0 / n_bonds),
        ("velocity", r"$V_\parallel$ ($a/\tau_0$)", 1.0),
    ]
    colours = dict(twirling="tab:blue", whirling="tab:red")
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    for ax, (name, label, factor) in zip(axes.ravel(), panels):
        for branch in diagram.branches:
            x = branch.values / ref
            y = getattr(branch, name) * factor
            for xs, ys, stable in _segments(x, y, branch.stable):
                ax.plot(xs, ys, "-" if stable else "--", color=colours.get(branch.name, "k"))
        for p in diagram.bifurcations:
            value = getattr(p, name) * factor
            marker = "v" if p.kind == "fold" else "o"
            ax.plot(p.parameter / ref, value, marker, color="k", ms=6, zorder=5)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if name == "velocity" and all(np.all(b.velocity == 0) for b in diagram.branches):
            ax.text(0.5, 0.6, "held base: V$_\\parallel$ = 0", transform=ax.transAxes,
                    ha="center", fontsize=8, color="0.4")  # fmt: skip
    if overlay is not None:
        overlay({name: ax for ax, (name, _, _) in zip(axes.ravel(), panels)})
    xlabel = r"$\omega/\omega_c$ (eq. 6)" if diagram.parameter == "omega" else diagram.parameter
    for ax in axes[1]:
        ax.set_xlabel(xlabel)
    handles = [
        plt.Line2D([], [], color="tab:blue", label="twirling"),
        plt.Line2D([], [], color="tab:red", label="whirling / overwhirled"),
        plt.Line2D([], [], color="k", ls="-", label="stable"),
        plt.Line2D([], [], color="k", ls="--", label="unstable"),
        plt.Line2D([], [], color="k", marker="o", ls="", label="Hopf"),
        plt.Line2D([], [], color="k", marker="v", ls="", label="fold"),
    ]
    fig.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.965),
        ncol=6,
        fontsize=8,
        frameon=False,
    )
    if title:
        fig.suptitle(title, y=0.995, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=130)
    plt.close(fig)
