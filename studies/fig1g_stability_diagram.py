"""Fig. 1(g): zero-temperature stability diagram in the (omega, alpha) plane.

A clamped rod (N = 30, L_p/L = 1e3, C/A = 2, Rotne-Prager) starts as a circular arc of
total bending angle alpha with the stationary twirling twist profile, and is spun at
omega. Each run is followed until its final state is certain:

- twirling: the rod has straightened, R/L < 0.01 with extension > 0.99 (a stable fixed
  point below omega_c, approached at the linear-stability rate);
- overwhirling: the free end has folded back past the base plane (extension < 0) and
  stays folded for two consecutive chunks.

Runs that decide neither way within `t_max` are labelled by `rodsde.classify` on their
last state (twirling, overwhirling, or transient: still on its way) and flagged. Runs
follow the rotation (`rodsde.follow`): once bent (R/L > 0.05) a chunk is integrated in
the frame that turns with its crankshaft frequency, where the whirling rod is nearly at
rest.

At T = 0 the diagram does not depend on the stiffness: all rates scale with A, so
times are counted in units of 1 / chi_c (the whirl frequency at onset).

The grid is a sweep (`rodsde.RunToStop` at every point of a `rodsde.Grid`, run by
`rodsde.run_sweep` on Dask): each run is stored in `<out>/fig1g_stability_diagram.zarr`
as it finishes, and an interrupted study continues from there when run again.

    python studies/fig1g_stability_diagram.py            # 20 x 12 grid, N = 30
    python studies/fig1g_stability_diagram.py --workers 2 --store /tmp/fig1g
    python studies/fig1g_stability_diagram.py --scheduler tcp://HOST:8786
    python studies/fig1g_stability_diagram.py --quick    # N = 10, 2 x 2 grid at
                                                         # 0.985, 1.015 omega_c (tests)

Writes fig1g_stability_diagram.png and .json to --out.
"""

import json
import time

import _common
import numpy as np

import rodsde as rs


OMEGA_RATIOS = np.array(
    [0.80, 0.85, 0.88, 0.90, 0.92, 0.94, 0.95, 0.96, 0.97, 0.98]
    + [0.99, 1.00, 1.01, 1.02, 1.03, 1.04, 1.06, 1.08, 1.12, 1.20]
)
ALPHAS = np.array([0.1, 0.25, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.8, 2.1, 2.5, 2.9])


def spec(n_bonds, persistence, ratios, alphas, chi_c, t_max, chunk=5.0) -> rs.SweepSpec:
    """The (omega, alpha) grid, each point a `rodsde.RunToStop` from the arc with the
    twirling twist profile; `t_max` and `chunk` in units of 1 / chi_c."""
    grid = rs.Grid(
        axes=dict(omega_ratio=[float(r) for r in ratios], alpha=[float(a) for a in alphas]),
        fixed=dict(bonds=n_bonds, persistence=persistence, shape="twirling_arc"),
    )
    stop = rs.RunToStop(float(t_max / chi_c), float(chunk / chi_c), rtol=1e-5, atol=1e-5)
    return rs.SweepSpec(grid, stop, name="fig1g_stability_diagram")


def run(quick: bool, out: str, how: _common.Execution | None = None) -> dict:
    n, persistence = (10, 1e3) if quick else (30, 1e3)
    params = rs.ReducedParameters.from_omega_ratio(n, persistence, 1.0)
    critical = rs.critical_frequency(rs.Rod.from_reduced(params))
    # The grid is in omega / omega_c of eq. (6); the separatrix end is compared with
    # the linear-stability omega_c.
    omega_theory = params.omega_c_theory
    linear_ratio = critical.omega_c / omega_theory
    if quick:
        ratios = np.round(linear_ratio * np.array([0.985, 1.015]), 4)
        alphas = np.array([0.1, 2.9])
        t_max = 300.0
    else:
        ratios, alphas, t_max = OMEGA_RATIOS, ALPHAS, 400.0
    wall = time.perf_counter()
    sweep = spec(n, persistence, ratios, alphas, critical.chi_c, t_max)
    ds = _common.sweep(sweep, out, sweep.name, quick, how)
    wall = time.perf_counter() - wall
    labels = ds.state.values.tolist()
    flat = ds.stack(run=("omega_ratio", "alpha"))
    runs = [flat.isel(run=k) for k in range(flat.sizes["run"])]
    sep = rs.separatrix(ratios, alphas, labels)
    summary = dict(
        n_bonds=n,
        persistence_ratio=persistence,
        omega_c_theory=omega_theory,
        omega_c_linear=critical.omega_c,
        chi_c=critical.chi_c,
        omega_ratios=[float(r) for r in ratios],
        alphas=[float(a) for a in alphas],
        labels=labels,
        undecided=[(float(r.omega_ratio), float(r.alpha)) for r in runs if not r.decided],
        separatrix=[
            dict(omega_ratio=float(r), alpha_low=float(lo), alpha_high=float(hi), monotone=bool(m))
            for r, lo, hi, m in zip(ratios, sep.alpha_low, sep.alpha_high, sep.monotone)
        ],
        separatrix_end_bracket=[sep.end_low, sep.end_high],
        separatrix_end=sep.end,
        separatrix_end_over_linear=sep.end / linear_ratio,
        runs=[
            dict(
                omega_ratio=float(r.omega_ratio),
                alpha=float(r.alpha),
                label=str(r.state.values),
                decided=bool(r.decided),
                t=float(r.t_end),
                steps=int(r.steps),
                wall=float(r.wall_s),
                compile=float(r.compile_s),
            )
            for r in runs
        ],
        workers=len({json.loads(str(p))["pid"] for p in ds.provenance.values.ravel()}),
        wall_seconds=wall,
    )
    return _common.finish(out, "fig1g_stability_diagram", summary, _plot)


def _plot(summary, path):
    ratios = np.array(summary["omega_ratios"])
    alphas = np.array(summary["alphas"])
    fig, ax = _common.pyplot().subplots(figsize=(5.5, 4.2), constrained_layout=True)
    style = {
        "twirling": dict(marker="s", mfc="white", mec="C0"),
        "overwhirling": dict(marker="o", mfc="C3", mec="C3"),
        "transient": dict(marker="x", mfc="0.4", mec="0.4"),
    }
    for i, r in enumerate(ratios):
        for j, a in enumerate(alphas):
            ax.plot(r, a, ls="", ms=5, **style[summary["labels"][i][j]])
    sep = summary["separatrix"]
    xs = [s["omega_ratio"] for s in sep if np.isfinite(s["alpha_high"])]
    ys = [0.5 * (s["alpha_low"] + s["alpha_high"]) for s in sep if np.isfinite(s["alpha_high"])]
    ax.plot(xs, ys, "k-", lw=1.2, label="separatrix")
    ax.axvline(
        summary["omega_c_linear"] / summary["omega_c_theory"],
        color="0.5",
        ls="--",
        label=r"linear stability $\omega_c$",
    )
    for name, st in style.items():
        ax.plot([], [], ls="", label=name if name != "transient" else "undecided", **st)
    ax.set_xlabel(r"$\omega/\omega_c$ (eq. 6)")
    ax.set_ylabel(r"initial bending angle $\alpha$ (rad)")
    ax.set_title(f"N = {summary['n_bonds']}, T = 0")
    ax.legend(fontsize=8, loc="upper right")
    _common.save(fig, path, dpi=150)


def main(argv=None):
    s = _common.main(__doc__, run, argv, sweep=True)
    linear = s["omega_c_linear"] / s["omega_c_theory"]
    print(f"separatrix end at omega/omega_c = {s['separatrix_end']:.4f} (bracket "
          f"{s['separatrix_end_bracket']}), linear stability {linear:.4f}; "
          f"{len(s['undecided'])} undecided; wall {s['wall_seconds']:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
