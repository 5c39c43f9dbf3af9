"""The zero-temperature bifurcation diagram by continuation, against the time-stepped ladder.

`rodsde.bifurcation_diagram` of a clamped rod (N = 30, L_p/L = 1e3, C/A = 2,
Rotne-Prager): the twirling branch with its Hopf point, and the whirling branch switched
onto there and followed through the fold of the overwhirled state up to 1.3 omega_c.
The figure overlays the levels of the time-stepped T = 0 hysteresis study
(hysteresis_zero_temperature.json, same rod), and the JSON compares chi, M and R/L on
the overwhirled branch with them level by level. A second figure follows the Hopf point
and the fold (the bistable window) in N = 10 ... 30 and in L_p/L = 300, 1000, 3000, one
diagram each.

    python studies/bifurcation_diagram.py           # N = 30
    python studies/bifurcation_diagram.py --quick   # N = 10 (tests)

Writes bifurcation_diagram.png, bifurcation_window.png and bifurcation_diagram.json to
--out (the quick mode only the first and the JSON).
"""

import json
import os
import time

import _common
import numpy as np

import rodsde as rs


LADDER = os.path.join(_common.OUT, "hysteresis_zero_temperature.json")


def _on_branch(branch, fold, omega):
    """chi, M and R (a) on the stable part of `branch` above `fold`, at `omega`."""
    upper = np.arange(len(branch)) > fold.index
    order = np.argsort(branch.values[upper])
    x = branch.values[upper][order]
    return {
        name: float(np.interp(omega, x, getattr(branch, name)[upper][order]))
        for name in ("chi", "base_torque", "end_radius")
    }


def compare_with_ladder(diagram, ladder, n):
    (fold,) = diagram.whirling.folds()
    rows = []
    for level in ladder["down"]:
        if level["state"] != "overwhirling":
            continue
        got = _on_branch(diagram.whirling, fold, level["omega"])
        rows.append(
            dict(
                omega_ratio=level["omega_ratio"],
                chi=got["chi"],
                chi_ladder=level["chi"],
                base_torque=got["base_torque"],
                base_torque_ladder=level["torque"],
                end_radius_over_length=got["end_radius"] / n,
                end_radius_over_length_ladder=level["end_radius_over_length"],
            )
        )
    for row in rows:
        row["largest_relative_difference"] = max(
            abs(row[k] / row[f"{k}_ladder"] - 1)
            for k in ("chi", "base_torque", "end_radius_over_length")
        )
    return rows


def ladder_overlay(ladder, reference):
    """Draw the time-stepped levels (up sweep triangles, down sweep squares)."""

    def overlay(axes):
        for name, key in (
            ("chi", "chi"),
            ("base_torque", "torque"),
            ("end_radius", "end_radius_over_length"),
        ):
            for sweep, marker in (("up", "^"), ("down", "s")):
                levels = ladder[sweep]
                x = [lv["omega_ratio"] * ladder["omega_c_theory"] / reference for lv in levels]
                axes[name].plot(
                    x, [lv[key] for lv in levels], marker, mfc="none", color="0.4", ms=5,
                    label=f"time-stepped, {sweep}",
                )  # fmt: skip
        axes["chi"].legend(fontsize=7, loc="upper left")

    return overlay


def window(n, persistence):
    """omega_h and omega_down over eq. (6)'s omega_c, and the wall time, for one rod."""
    tick = time.perf_counter()
    rod = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(n, persistence, 1.0))
    d = rs.diagram_summary(rs.bifurcation_diagram(rod))
    fold = min(f["ratio"] for f in d["folds"])
    return dict(
        n_bonds=n,
        persistence_ratio=persistence,
        hopf_ratio=d["hopf"]["ratio"],
        fold_ratio=fold,
        width=d["hopf"]["ratio"] - fold,
        lyapunov=d["hopf"]["lyapunov"],
        wall_time_s=time.perf_counter() - tick,
    )


def plot_window(rows, path):
    plt = _common.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, key, label in ((axes[0], "n_bonds", "N"), (axes[1], "persistence_ratio", "L_p/L")):
        other = "persistence_ratio" if key == "n_bonds" else "n_bonds"
        sel = sorted((r for r in rows if r[other] == (1e3 if key == "n_bonds" else 30)),
                     key=lambda r: r[key])  # fmt: skip
        x = [r[key] for r in sel]
        ax.plot(x, [r["hopf_ratio"] for r in sel], "o-", label=r"Hopf $\omega_h$")
        ax.plot(x, [r["fold_ratio"] for r in sel], "v-", label=r"fold $\omega_\downarrow$")
        ax.fill_between(x, [r["fold_ratio"] for r in sel], [r["hopf_ratio"] for r in sel],
                        alpha=0.15, label="bistable")  # fmt: skip
        ax.set_xlabel(label)
        if key == "persistence_ratio":
            ax.set_xscale("log")
            ax.set_xticks(x, [f"{v:g}" for v in x])
            ax.minorticks_off()
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(r"$\omega/\omega_c$ (eq. 6)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("L_p/L = 1000", fontsize=9)
    axes[1].set_title("N = 30", fontsize=9)
    fig.tight_layout()
    _common.save(fig, path)


def run(quick: bool, out: str) -> dict:
    wall = time.perf_counter()
    n = 10 if quick else 30
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.0)
    rod = rs.Rod.from_reduced(params)
    diagram = rs.bifurcation_diagram(rod)
    summary = rs.diagram_summary(diagram)
    result = dict(
        n_bonds=n,
        persistence_ratio=1e3,
        omega_c_theory=params.omega_c_theory,
        title=f"N = {n}, L_p/L = 1000, C/A = 2, Rotne-Prager, clamped base",
        **summary,
        continuation_wall_time_s=diagram.wall_time_s,
    )
    ladder = None
    if not quick and os.path.exists(LADDER):
        with open(LADDER) as f:
            ladder = json.load(f)
        result["ladder"] = compare_with_ladder(diagram, ladder, n)
        result["ladder_unfolds_between"] = [0.72, 0.76]
        rows = [
            dict(
                n_bonds=n,
                persistence_ratio=1e3,
                hopf_ratio=summary["hopf"]["ratio"],
                fold_ratio=summary["folds"][0]["ratio"],
                width=summary["hopf"]["ratio"] - summary["folds"][0]["ratio"],
                lyapunov=summary["hopf"]["lyapunov"],
                wall_time_s=diagram.wall_time_s,
            )
        ]
        for persistence in (300.0, 3000.0):
            rows.append(window(30, persistence))
        for bonds in (10, 15, 20, 25):
            rows.append(window(bonds, 1e3))
        result["window"] = rows
        plot_window(rows, os.path.join(out, "bifurcation_window.png"))
    os.makedirs(out, exist_ok=True)
    rs.plot_diagram(
        diagram,
        os.path.join(out, "bifurcation_diagram.png"),
        title=result["title"],
        overlay=None if ladder is None else ladder_overlay(ladder, diagram.reference),
    )
    return _common.finish(out, "bifurcation_diagram", result, wall_start=wall)


if __name__ == "__main__":
    _common.main(__doc__, run)
