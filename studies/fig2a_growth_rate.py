"""Fig. 2(a): growth rate over crankshaft frequency, Gamma/chi, against supercriticality.

For each rod (N, L_p/L), eps = (omega - omega_c)/omega_c is measured from the rod's own
linear-stability omega_c (`rodsde.critical_frequency`). Nonlinear zero-temperature runs
start from the twirling state on a small initial arc (0.01 rad, R/L ~ 0.5 %); Gamma is
the slope of log R and chi the median crankshaft frequency while 0.01 < R/L < 0.1
(`rodsde.GrowthRun`, each run a point of a sweep, `rodsde.run_sweep`, stored in
`<out>/fig2a_growth_rate.zarr`). The
curves are the leading eigenvalue Gamma + i chi of the linearised dynamics. At T = 0 the
stiffness only sets the time scale, so Gamma/chi against eps is the same for every L_p/L.

    python studies/fig2a_growth_rate.py            # N = 20, 30; L_p/L = 1e3, 1e2
    python studies/fig2a_growth_rate.py --quick    # N = 10, two eps (tests)

Writes fig2a_growth_rate.png and .json to --out.
"""

import time

import _common
import numpy as np

import rodsde as rs


def run(quick: bool, out: str, how: _common.Execution | None = None) -> dict:
    if quick:
        rods, eps_runs = [(10, 1e3)], [0.05, 0.2]
    else:
        rods, eps_runs = [(20, 1e3), (30, 1e3), (30, 1e2)], [0.03, 0.05, 0.1, 0.2, 0.3, 0.5]
    eps_curve = np.linspace(0.005, 0.6, 40)
    wall = time.perf_counter()
    # The nonlinear runs: a table of points (N, L_p/L, omega) at eps from each rod's
    # own omega_c, one `rodsde.GrowthRun` each.
    omega_c = {}
    for n, ratio in rods:
        params = rs.ReducedParameters.from_omega_ratio(n, ratio, 1.0)
        omega_c[n, ratio] = rs.critical_frequency(rs.Rod.from_reduced(params)).ratio
    table = [(n, ratio, omega_c[n, ratio] * (1 + e)) for n, ratio in rods for e in eps_runs]
    grid = rs.Grid(
        points=dict(zip(("bonds", "persistence", "omega_ratio"), map(list, zip(*table)))),
        fixed=dict(shape="twirling_arc", alpha=0.01),
    )
    spec = rs.SweepSpec(grid, rs.GrowthRun(), name="fig2a_growth_rate")
    ds = _common.sweep(spec, out, spec.name, quick, how)
    results = []
    for k, (n, ratio) in enumerate(rods):
        params = rs.ReducedParameters.from_omega_ratio(n, ratio, 1.0)
        rod = rs.Rod.from_reduced(params)
        w_c = omega_c[n, ratio] * params.omega_c_theory
        curve = [rs.growth_rate(rod, w_c * (1 + e)) for e in eps_curve]
        runs = []
        for i, e in enumerate(eps_runs):
            p = ds.isel(point=k * len(eps_runs) + i)
            run = {key: float(p[key]) for key in ("gamma", "chi", "gamma_linear", "chi_linear")}
            runs.append(dict(eps=e, **run, fit_points=int(p.fit_points), steps=int(p.steps)))
        curve = dict(curve_eps=eps_curve.tolist(), curve_gamma_over_chi=[g / c for g, c in curve])
        results.append(dict(n_bonds=n, persistence_ratio=ratio, omega_c=w_c, **curve, runs=runs))
    return _common.finish(out, "fig2a_growth_rate", dict(rods=results), plot, wall)


def plot(result: dict, path: str):
    fig, ax = _common.pyplot().subplots(figsize=(5.5, 4), constrained_layout=True)
    markers = iter("osD^v")
    for r in result["rods"]:
        label = f"N = {r['n_bonds']}, $L_p/L$ = {r['persistence_ratio']:g}"
        (line,) = ax.plot(r["curve_eps"], r["curve_gamma_over_chi"], "-", lw=1)
        x, y = [p["eps"] for p in r["runs"]], [p["gamma"] / p["chi"] for p in r["runs"]]
        ax.plot(x, y, next(markers), color=line.get_color(), mfc="none", label=label)
    ax.set(xlabel=r"$\varepsilon = (\omega - \omega_c)/\omega_c$", ylabel=r"$\Gamma / \chi$")
    ax.legend(
        title="nonlinear runs (symbols), linear stability (lines)", fontsize=8, title_fontsize=8
    )
    _common.save(fig, path)


def main(argv=None):
    _common.main(__doc__, run, argv, sweep=True)


if __name__ == "__main__":
    main()
