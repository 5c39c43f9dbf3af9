"""The zero-temperature bifurcation diagram by continuation, against the time-stepped ladder.

`rodsde.bifurcation_diagram` of a clamped rod (N = 30, L_p/L = 1e3, C/A = 2,
Rotne-Prager): the twirling branch with its Hopf point, and the whirling branch switched
onto there and followed through the fold of the overwhirled state up to 1.3 omega_c.
The figure overlays the levels of the time-stepped T = 0 hysteresis study
(hysteresis_zero_temperature.json, same rod), and the JSON compares chi, M and R/L on
the overwhirled branch with them level by level.

    python studies/bifurcation_diagram.py           # N = 30
    python studies/bifurcation_diagram.py --quick   # N = 10 (tests)

Writes bifurcation_diagram.png and .json to --out.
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
