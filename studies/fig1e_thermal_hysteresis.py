"""Fig. 1(e): thermal hysteresis loops of chi and M against omega/omega_c.

A thermal rod (k_BT = 1, clamped base, Rotne-Prager, C/A = 2) starts in the twirling
state; omega is raised in steps (`Config.up`, in units of omega_c of eq. 6) and then
lowered (`Config.down`) from the overwhirled state, each level held for `hold_steps`
steps of `LinearlyImplicitEulerMaruyama` at dt = DT_OMEGA / omega_c (a `rodsde.Ramp`).
Per level and seed, the steady state is the mean over the second half of the hold (the
first half is discarded) of chi (rate of the free end's azimuth, accumulated step by
step, rad/tau0), M (base torque, k_BT), R/L and the extension (x_end - x_base)/L. A
level is overwhirled when that mean extension is below `rodsde.FOLD_EXTENSION` (the free
end has swung back behind the base); the `rodsde.classify` label of the means is
recorded too (`rodsde.hysteresis_levels`; the loop's transitions and coexistence window
are `rodsde.hysteresis_loop`). The seeds are the points of a sweep (`rodsde.ThermalRamp`,
`rodsde.run_sweep`), run side by side as one vmapped batch and stored in
`<out>/fig1e_thermal_hysteresis.zarr`.

    python studies/fig1e_thermal_hysteresis.py            # N = 30, L_p/L = 1e3, 2 seeds
    python studies/fig1e_thermal_hysteresis.py --quick    # N = 10 (tests)
    python studies/fig1e_thermal_hysteresis.py --paper-protocol --workers 2

Writes fig1e_thermal_hysteresis.png and .json to --out.
"""

import dataclasses
import json
import time

import _common
import numpy as np

import rodsde as rs


DT_OMEGA = 0.8  # step dt = DT_OMEGA / omega_c (eq. 6)


@dataclasses.dataclass(frozen=True)
class Config:
    """A hysteresis sweep (frequencies in units of omega_c of eq. 6, holds in steps).

    - `up`, `down`: the levels of the two branches; the loop is up, then down.
    - `hold_steps`: steps per level, a multiple of `chunk_steps`.
    - `save_every`: steps between saved frames.
    - `seeds`: independent noise realisations, integrated side by side.
    """

    n_bonds: int
    persistence_ratio: float
    up: tuple[float, ...]
    down: tuple[float, ...]
    hold_steps: int
    chunk_steps: int
    save_every: int
    seeds: int


def preset(name: str) -> Config:
    """`quick` (tests), `default` (the documented run) or `paper` (the paper's holds)."""
    if name == "quick":
        # N = 10: omega_c of the bead model is 1.09 x eq. (6), and the slow bending
        # time 1/chi_c is 63/omega_c, six times shorter than at N = 30.
        return Config(10, 1e3, (0.9, 1.1, 1.3, 1.5), (1.3, 1.1, 0.9, 0.7), 600, 200, 5, 2)
    levels_up = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3)
    levels_down = (1.2, 1.1, 1.0, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65)
    if name == "default":
        return Config(30, 1e3, levels_up, levels_down, 3000, 1000, 10, 2)
    if name == "paper":
        # 1e7 steps per level at the paper's step, taken as 1e-3/(L_p/L) = 1e-6 tau0 at
        # L_p/L = 1e3: 10 tau0 per level, 11125 steps of dt = 0.8/omega_c.
        return Config(30, 1e3, levels_up, levels_down, 11125, 445, 5, 8)
    raise ValueError(f"unknown preset {name!r}")


def spec(config: Config) -> rs.SweepSpec:
    """The loop (a `rodsde.ThermalRamp` up, then down) at every seed, one vmapped batch."""
    fixed = dict(bonds=config.n_bonds, persistence=config.persistence_ratio, temperature=1.0)
    grid = rs.Grid(axes=dict(seed=list(range(config.seeds))), fixed=dict(fixed, shape="twirling"))
    ramp = rs.ThermalRamp(
        config.hold_steps, config.chunk_steps, config.save_every,
        levels=config.up + config.down, dt_omega=DT_OMEGA,
    )  # fmt: skip
    return rs.SweepSpec(grid, ramp, name="fig1e_thermal_hysteresis", batch=config.seeds)


def run(
    quick: bool,
    out: str,
    protocol: str | None = None,
    config: Config | None = None,
    how: _common.Execution | None = None,
) -> dict:
    """Run the sweep (`protocol`: "quick", "default" or "paper"), write the JSON and PNG to
    `out`, return the JSON's content. The explicit limit is `rodsde.max_stable_step`, in
    quick mode its twist-mode estimate (`rodsde.step_report`). A seed whose state stops
    being finite keeps its frames up to there."""
    protocol = protocol or ("quick" if quick else "default")
    config = config or preset(protocol)
    wall = time.perf_counter()
    sweep = spec(config)
    ds = _common.sweep(sweep, out, sweep.name, quick, how)
    wall_runs = time.perf_counter() - wall
    ramp_runs = sweep.protocol.ramp_runs(ds, sweep.grid)
    ramp, runs = ramp_runs[0].ramp, [r.run for r in ramp_runs]
    rows = rs.hysteresis_levels(runs, ramp, len(config.up))
    first = runs[0].observables
    step = rs.step_report(ramp.rod(), ramp.dt, estimate=protocol == "quick")
    result = dict(
        protocol=protocol,
        config=dataclasses.asdict(config),
        reduced=ramp.params.as_dict(),
        solver="LinearlyImplicitEulerMaruyama",
        dt=ramp.dt,
        dt_omega_c=DT_OMEGA,
        hold_time=ramp.hold,
        max_stable_step=step["max_stable_step"],
        max_stable_step_how=step["how"],
        dt_over_max_stable_step=step["dt_over_limit"],
        failed_seeds=[i for i, r in enumerate(runs) if r.failed],
        loop=rs.hysteresis_loop(runs, ramp, len(config.up), rows),
        branches=rs.hysteresis_branches(rows),
        levels=rows,
        series=dict(
            t=first.time[::4].tolist(),
            omega_ratio=(first.omega[::4] / ramp.params.omega_c_theory).tolist(),
            extension=[r.observables.extension[::4].tolist() for r in runs],
        ),
        wall_time_runs_s=wall_runs,
    )
    return _common.finish(out, "fig1e_thermal_hysteresis", result, plot, wall)


def plot(result: dict, path: str):
    """(e-1) chi, (e-2) M and M/(N omega/mu_r) against omega/omega_c, up and down."""
    fig, axes = _common.pyplot().subplots(1, 3, figsize=(11, 3.6), constrained_layout=True)
    b = result["branches"]
    style = dict(
        up=dict(marker="o", ls="-", label=r"$\omega$ up (from twirling)"),
        down=dict(marker="s", ls="--", mfc="none", label=r"$\omega$ down"),
    )
    for branch in ("up", "down"):
        # the down branch starts where the up branch ended, at the top level
        top = (lambda v: [v[-1]]) if branch == "down" else (lambda v: [])
        x = top(b["up"]["omega_ratio"]) + b[branch]["omega_ratio"]
        for ax, key in zip(axes, ("chi", "base_torque", "torque_ratio")):
            y = top(b["up"][key]) + b[branch][key]
            y = [np.nan if v is None else v for v in y]
            err = top(b["up"][key + "_sem"]) + b[branch][key + "_sem"]
            err = [0.0 if e is None else e for e in err]
            ax.errorbar(x, y, err, capsize=2, **style[branch])
        for s in range(result["config"]["seeds"]):
            pts = [
                (r["omega_ratio"], r["seeds"][s]["chi"])
                for r in result["levels"]
                if r["branch"] == branch and r["seeds"][s] is not None
            ]
            axes[0].plot(*zip(*pts), ".", color="0.6", ms=3)
    axes[0].set(ylabel=r"$\chi$ (rad/$\tau_0$)", title="(e-1)")
    axes[1].set(ylabel=r"$M$ ($k_BT$)", title="(e-2)")
    axes[2].set(ylabel=r"$M / (N\omega/\mu_r)$", title="(e-2), over the twirling torque")
    c = result["config"]
    for ax in axes:
        ax.set_xlabel(r"$\omega/\omega_c$")
    axes[0].legend(
        fontsize=8,
        title=f"N = {c['n_bonds']}, $L_p/L$ = {c['persistence_ratio']:g}",
        title_fontsize=8,
    )
    _common.save(fig, path)


def main(argv=None):
    args = _common.parser(__doc__, paper=True, sweep=True).parse_args(argv)
    result = run(args.quick, args.out, _common.protocol(args), how=_common.execution(args))
    print(json.dumps(dict(loop=result["loop"], wall_time_s=result["wall_time_s"]), indent=1))


if __name__ == "__main__":
    main()
