"""Fig. 1(e): thermal hysteresis loops of chi and M against omega/omega_c.

A thermal rod (k_BT = 1, clamped base, Rotne-Prager, C/A = 2) starts in the twirling
state; omega is raised in steps (`Config.up`, in units of omega_c of eq. 6) and then
lowered (`Config.down`) from the overwhirled state, each level held for `hold_steps`
steps of `LinearlyImplicitEulerMaruyama` at dt = DT_OMEGA / omega_c. Per level and seed, the
steady state is the mean over the second half of the hold (the first half is discarded)
of chi (rate of the free end's azimuth, accumulated step by step, rad/tau0), M (base
torque, k_BT), R/L and the extension (x_end - x_base)/L. A level is overwhirled when
that mean extension is below `rodsde.FOLD_EXTENSION` (the free end has swung back behind
the base); the `rodsde.classify` label of the means is recorded too. The seeds run side
by side (`rodsde.run_ensemble`).

    python studies/fig1e_thermal_hysteresis.py            # N = 30, L_p/L = 1e3, 2 seeds
    python studies/fig1e_thermal_hysteresis.py --quick    # N = 10 (tests)
    python studies/fig1e_thermal_hysteresis.py --paper-protocol   # 1e7-step holds

Writes fig1e_thermal_hysteresis.png and .json to --out.
"""

import dataclasses
import json
import time

import _common
import jax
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


def sweep(config: Config, progress=print) -> dict:
    """Integrate the loop, every seed a member of one `rodsde.run_ensemble`; a seed
    whose state stops being finite keeps its frames up to there."""
    params = rs.ReducedParameters.from_omega_ratio(config.n_bonds, config.persistence_ratio, 1.0)
    levels = np.array(config.up + config.down)
    dt = DT_OMEGA / params.omega_c
    drive = rs.StepDrive(params.omega_c * levels, config.hold_steps * dt)
    rod = rs.Rod.from_reduced(params, thermal=True, drive=drive)
    y0 = rs.twirling_state(rod, omega=params.omega_c * levels[0])
    keys = jax.random.split(jax.random.PRNGKey(0), config.seeds)
    members = [rs.Member(rod, y0, key, dt, len(levels) * config.hold_steps) for key in keys]
    runs = rs.run_ensemble(
        members,
        chunk_steps=config.chunk_steps,
        save_every=config.save_every,
        progress=progress,
    )
    return dict(params=params, levels=levels, dt=dt, rod=rod, runs=runs)


def steady_states(config: Config, data: dict) -> list[dict]:
    """Per level: the branch, omega/omega_c and, per seed, the means over the second
    half of the hold of chi, M, R/L and extension, the state (folded or not) and the
    `rodsde.classify` label."""
    hold = config.hold_steps * data["dt"]
    n, levels = config.n_bonds, len(data["levels"])
    means = {
        key: [
            rs.level_means(r.observables.time, getattr(r.observables, key), hold, levels)
            for r in data["runs"]
        ]
        for key in ("chi", "base_torque", "end_radius", "extension")
    }
    rows = []
    for k, ratio in enumerate(data["levels"]):
        seeds = []
        for s in range(config.seeds):
            ext, radius = means["extension"][s][k], means["end_radius"][s][k] / n
            if not np.isfinite(ext):
                seeds.append(None)
                continue
            seeds.append(
                dict(
                    chi=float(means["chi"][s][k]),
                    base_torque=float(means["base_torque"][s][k]),
                    end_radius_over_length=float(radius),
                    extension=float(ext),
                    state=rs.OVERWHIRLING if rs.is_folded(ext) else rs.TWIRLING,
                    classify=rs.classify(ext, radius),
                )
            )
        omega = float(ratio * data["params"].omega_c)
        rows.append(
            dict(
                branch="up" if k < len(config.up) else "down",
                omega_ratio=float(ratio),
                omega=omega,
                torque_twirling=float(rs.twirling_torque(data["rod"], omega)),
                seeds=seeds,
            )
        )
    return rows


def loop(config: Config, data: dict, rows: list[dict], window: int = 20) -> dict:
    """The loop, per seed and over all seeds (frequencies omega/omega_c).

    - `fold_level`, `unfold_level` (per seed): the level during which the extension,
      smoothed over `window` frames, first drops below `rodsde.FOLD_EXTENSION` (the
      up-sweep's transition), and the later level during which it first rises above it
      again (the down-sweep's); `width` is their difference.
    - `hysteresis_levels`: levels at which every seed's down-sweep is overwhirled while
      every seed's up-sweep was twirling (steady-state labels).
    """
    levels = data["levels"]
    hold = config.hold_steps * data["dt"]
    seeds = []
    for run in data["runs"]:
        t = run.observables.time
        smooth = rs.running_mean(run.observables.extension, window)
        fold = rs.first_crossing(smooth, rs.FOLD_EXTENSION)
        later = None
        if fold is not None:
            later = rs.first_crossing(smooth[fold:], rs.FOLD_EXTENSION, below=False)
        unfold = None if later is None else fold + later

        def level(i):
            return None if i is None else float(levels[min(int(t[i] // hold), len(levels) - 1)])

        fold_level, unfold_level = level(fold), level(unfold)
        branch = None if fold is None else ("up" if t[fold] < len(config.up) * hold else "down")
        width = None if None in (fold_level, unfold_level) else fold_level - unfold_level
        seeds.append(
            dict(fold_level=fold_level, fold_branch=branch, unfold_level=unfold_level, width=width)
        )

    def states(branch):
        return {
            r["omega_ratio"]: [s["state"] for s in r["seeds"]]
            for r in rows
            if r["branch"] == branch and all(s is not None for s in r["seeds"])
        }

    up, down = states("up"), states("down")
    both = sorted(
        w
        for w in set(up) & set(down)
        if all(s == rs.TWIRLING for s in up[w]) and all(s == rs.OVERWHIRLING for s in down[w])
    )
    return dict(hysteresis_levels=both, seeds=seeds, window_frames=window)


def branch_means(rows: list[dict]) -> dict:
    """Seed-averaged chi, M and M/(N omega/mu_r) per branch, with standard errors."""
    out = {}
    for branch in ("up", "down"):
        sel = [r for r in rows if r["branch"] == branch]
        entry = dict(omega_ratio=[r["omega_ratio"] for r in sel])
        for key in ("chi", "base_torque", "end_radius_over_length", "extension"):
            vals = [[s[key] for s in r["seeds"] if s is not None] for r in sel]
            entry[key] = [float(np.mean(v)) if v else None for v in vals]
            entry[key + "_sem"] = [
                float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None for v in vals
            ]
        for key in ("base_torque", "base_torque_sem"):
            entry[key.replace("base_torque", "torque_ratio")] = [
                None if m is None else m / r["torque_twirling"] for m, r in zip(entry[key], sel)
            ]
        out[branch] = entry
    return out


def run(quick: bool, out: str, protocol: str | None = None, config: Config | None = None) -> dict:
    """Run the sweep (`protocol`: "quick", "default" or "paper"), write the JSON and PNG to
    `out`, return the JSON's content."""
    protocol = protocol or ("quick" if quick else "default")
    config = config or preset(protocol)
    wall = time.perf_counter()
    data = sweep(config)
    wall_runs = time.perf_counter() - wall
    rows = steady_states(config, data)
    params = data["params"]
    if protocol == "quick":
        # 2 / (4 mu_r C): the fastest (twist) rate, see docs/solvers.md
        limit, how = 1.0 / (2 * params.rotational_mobility * params.twist_modulus), "estimate"
    else:
        limit, how = (
            rs.max_stable_step(data["rod"], rs.twirling_state(data["rod"])),
            "max_stable_step",
        )
    result = dict(
        protocol=protocol,
        config=dataclasses.asdict(config),
        reduced=params.as_dict(),
        solver="LinearlyImplicitEulerMaruyama",
        dt=data["dt"],
        dt_omega_c=DT_OMEGA,
        hold_time=config.hold_steps * data["dt"],
        max_stable_step=limit,
        max_stable_step_how=how,
        dt_over_max_stable_step=data["dt"] / limit,
        failed_seeds=[i for i, r in enumerate(data["runs"]) if r.failed],
        loop=loop(config, data, rows),
        branches=branch_means(rows),
        levels=rows,
        series=dict(
            t=data["runs"][0].observables.time[::4].tolist(),
            omega_ratio=(data["runs"][0].observables.omega[::4] / params.omega_c).tolist(),
            extension=[r.observables.extension[::4].tolist() for r in data["runs"]],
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
    parser = _common.parser(__doc__)
    parser.add_argument(
        "--paper-protocol", action="store_true", help="the paper's 1e7-step holds (long)"
    )
    args = parser.parse_args(argv)
    protocol = "paper" if args.paper_protocol else ("quick" if args.quick else "default")
    result = run(args.quick, args.out, protocol)
    print(json.dumps(dict(loop=result["loop"], wall_time_s=result["wall_time_s"]), indent=1))


if __name__ == "__main__":
    main()
