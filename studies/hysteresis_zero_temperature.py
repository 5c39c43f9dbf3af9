"""Subcriticality at T = 0: a hysteresis loop of chi and M against omega/omega_c.

A clamped rod (N = 30, L_p/L = 1e3, C/A = 2, Rotne-Prager, no noise) is swept up in
omega from twirling and swept down from the overwhirled state at the top, holding
each level for `hold` (in units of 1 / chi_c) and continuing the state from level to
level: two carried sweeps of `rodsde.Steady` points (`rodsde.run_sweep`, stored level
by level in `<out>/hysteresis_zero_temperature_up.zarr` and `_down.zarr`), the down
sweep starting from the up sweep's end state at the top. Without noise a straight rod
never leaves twirling, so on the way up every level carried on from a twirling rod
starts instead from an arc of 0.02 rad (`restart_twirling`): the up sweep leaves
twirling at the first level where that arc grows into the fold within the hold, an
upper bound that depends on the arc and the hold. The down sweep's end, where the
overwhirled state unfolds, does not.
Over the second half of every hold it averages the crankshaft frequency chi (zero for a
straight rod), the base torque M, R/L and the extension (`rodsde.steady_point`). Where
the down sweep stays overwhirled below the level at which the up sweep left twirling,
the two states coexist: the bifurcation is subcritical.

A second run shows that no small-amplitude whirling state exists just above omega_c:
from a small initial arc at omega = (1 + eps) omega_c the growth rate d(log R)/dt stays at
its linear value until the rod folds, instead of falling to zero at a finite
amplitude as it would for a supercritical bifurcation.

    python studies/hysteresis_zero_temperature.py           # N = 30
    python studies/hysteresis_zero_temperature.py --store /tmp/loop  # resumable
    python studies/hysteresis_zero_temperature.py --quick   # N = 10, few levels (tests)

Writes hysteresis_zero_temperature.png and .json to --out.
"""

import time

import _common
import numpy as np

import rodsde as rs


def spec(n, persistence, levels, hold, direction, initial=None, alpha=0.02) -> rs.SweepSpec:
    """One branch of the loop: the `levels` (omega / omega_c of eq. 6) as `rodsde.Steady`
    points held `hold` tau0 each in four chunks, each carried on from the level before it
    in the list. Up (`initial` None): from the arc of `alpha` at `levels[0]`, a level
    carried on from a twirling rod restarting from the arc; down: from `initial`."""
    grid = rs.Grid(
        axes=dict(omega_ratio=[float(r) for r in levels]),
        fixed=dict(bonds=n, persistence=persistence, alpha=alpha, shape="twirling_arc"),
    )  # fmt: skip
    steady = rs.Steady(
        hold / 4, 4, initial=None if initial is None else tuple(float(v) for v in initial),
        restart_twirling=initial is None,
    )  # fmt: skip
    name = f"hysteresis_zero_temperature_{direction}"
    return rs.SweepSpec(grid, steady, name=name, carry={"omega_ratio": float(levels[0])})


def _levels(ds, omega_c) -> list[dict]:
    """The means at every level of a branch, in its order."""
    return [
        dict(
            omega_ratio=float(lv.omega_ratio),
            omega=float(lv.omega_ratio) * omega_c,
            # a straight rod spinning about its axis has no crankshaft motion
            chi=float(lv.chi) if lv.end_radius_over_length > 1e-3 else 0.0,
            torque=float(lv.torque),
            end_radius_over_length=float(lv.end_radius_over_length),
            extension=float(lv.extension),
            state=str(lv.state.values),
        )
        for lv in (ds.isel(omega_ratio=k) for k in range(ds.omega_ratio.size))
    ]


def growth_without_saturation(n, persistence, omega, t_end, samples=400):
    """R(t) from a 0.02 rad initial arc at constant omega (lab frame), and the running growth
    rate d(log R)/dt."""
    import jax.numpy as jnp

    rod = rs.Rod.from_reduced(rs.ReducedParameters(n, persistence, omega=omega))
    y0 = rs.twirling_state(rod, rs.arc(rod, 0.02))
    ts = jnp.linspace(0.0, t_end, samples + 1)
    sol = rs.solve_deterministic(rod, y0, ts, rtol=1e-7, atol=1e-7)
    obs = rs.observables(rod, sol.ts, sol.ys, sol.end_azimuth)
    radius = obs.end_radius / n
    t = np.asarray(sol.ts)
    return t, radius, obs.extension, np.gradient(np.log(radius), t)


def run(quick: bool, out: str, how: _common.Execution | None = None) -> dict:
    n, persistence = (10, 1e3) if quick else (30, 1e3)
    params = rs.ReducedParameters.from_omega_ratio(n, persistence, 1.0)
    omega_c = params.omega_c_theory
    critical = rs.critical_frequency(rs.Rod.from_reduced(params))
    chi_c = critical.chi_c
    # Levels in omega / omega_c of eq. (6); the quick mode (N = 10, where the
    # linear-stability omega_c is 9 % above eq. 6) places them around the linear one.
    linear = critical.omega_c / omega_c
    if quick:
        up = np.round(linear * np.array([0.95, 1.15]), 4)
        down = up[:1]  # from the folded rod at the top of the up-sweep
        hold, eps = 40.0 / chi_c, 0.15
    else:
        up = np.round(np.arange(0.90, 1.1601, 0.02), 3)
        down = np.round(np.arange(1.16, 0.5999, -0.04), 3)
        hold, eps = 40.0 / chi_c, 0.05
    wall = time.perf_counter()
    up_sweep = spec(n, persistence, up, hold, "up")
    ds_up = _common.sweep(up_sweep, out, up_sweep.name, quick, how)
    top = ds_up.end_state.sel(omega_ratio=up[-1]).values
    down_sweep = spec(n, persistence, down, hold, "down", initial=top)
    ds_down = _common.sweep(down_sweep, out, down_sweep.name, quick, how)
    levels_up, levels_down = _levels(ds_up, omega_c), _levels(ds_down, omega_c)
    # Subcriticality: growth from an initial arc just above the linear-stability omega_c.
    omega_eps = (1 + eps) * critical.omega_c
    gamma_linear, chi_linear = rs.growth_rate(
        rs.Rod.from_reduced(rs.ReducedParameters(n, persistence, omega=omega_eps)), omega_eps
    )
    t_end = (np.log(0.6 / 0.01) / gamma_linear) * 1.3
    t, radius, extension, rate = growth_without_saturation(n, persistence, omega_eps, t_end)
    # After the initial arc's fast transient (R passes a minimum), while 0.02 < R/L < 0.3.
    top = int(np.argmax(radius))
    bottom = int(np.argmin(radius[: top + 1]))
    small = (t > t[bottom]) & (radius > 0.02) & (radius < 0.3) & (t < t[top])
    wall = time.perf_counter() - wall

    def first_over(levels):
        over = [lv["omega_ratio"] for lv in levels if lv["state"] == "overwhirling"]
        return over[0] if over else None

    summary = dict(
        n_bonds=n,
        persistence_ratio=persistence,
        omega_c_theory=omega_c,
        omega_c_linear=critical.omega_c,
        chi_c=chi_c,
        hold_tau0=hold,
        up=levels_up,
        down=levels_down,
        up_jump_ratio=first_over(levels_up),
        down_last_overwhirling_ratio=min(
            (lv["omega_ratio"] for lv in levels_down if lv["state"] == "overwhirling"),
            default=None,
        ),
        growth=dict(
            eps=eps,
            omega=omega_eps,
            gamma_linear=gamma_linear,
            chi_linear=chi_linear,
            rate_min_while_small=float(np.min(rate[small])),
            rate_max_while_small=float(np.max(rate[small])),
            max_end_radius_over_length=float(np.max(radius)),
            final_extension=float(extension[-1]),
            t=t.tolist(),
            end_radius_over_length=radius.tolist(),
        ),
        wall_seconds=wall,
    )
    return _common.finish(out, "hysteresis_zero_temperature", summary, _plot)


def _plot(s, path):
    fig, axes = _common.pyplot().subplots(1, 3, figsize=(12, 3.6))
    for key, ax, label in (
        ("chi", axes[0], r"$\chi$ (rad/$\tau_0$)"),
        ("torque", axes[1], r"$M$ ($k_BT$)"),
    ):
        for branch, style in (("up", "o-"), ("down", "s--")):
            x = [lv["omega_ratio"] for lv in s[branch]]
            ax.plot(x, [lv[key] for lv in s[branch]], style, ms=4, label=f"sweep {branch}")
        ax.axvline(s["omega_c_linear"] / s["omega_c_theory"], color="0.6", ls=":")
        ax.set_xlabel(r"$\omega/\omega_c$")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    g = s["growth"]
    ax = axes[2]
    ax.semilogy(g["t"], g["end_radius_over_length"], "C2-")
    t = np.array(g["t"])
    r0 = g["end_radius_over_length"][len(t) // 10]
    ax.semilogy(
        t, r0 * np.exp(g["gamma_linear"] * (t - t[len(t) // 10])), "k:", label=r"linear $\Gamma$"
    )
    ax.set_xlabel(r"$t$ ($\tau_0$)")
    ax.set_ylabel(r"$R/L$")
    ax.set_title(rf"$\varepsilon$ = {g['eps']:g}: no saturation before the fold", fontsize=9)
    ax.set_ylim(1e-3, 1.5)
    ax.legend(fontsize=8)
    fig.suptitle(f"T = 0, N = {s['n_bonds']}, hold {s['hold_tau0']:.3g} $\\tau_0$ per level")
    fig.tight_layout()
    _common.save(fig, path, dpi=150)


def main(argv=None):
    s = _common.main(__doc__, run, argv, sweep=True)
    print(
        f"up sweep leaves twirling at {s['up_jump_ratio']}, down sweep overwhirls down to "
        f"{s['down_last_overwhirling_ratio']}; wall {s['wall_seconds']:.0f} s"
    )


if __name__ == "__main__":
    main()
