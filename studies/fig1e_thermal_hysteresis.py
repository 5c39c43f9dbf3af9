"""Fig. 1(e): thermal hysteresis loops of chi and M against omega/omega_c.

A thermal rod (k_BT = 1, clamped base, Rotne-Prager, C/A = 2) starts in the twirling
state; omega is raised in steps (`Config.up`, in units of omega_c of eq. 6) and then
lowered (`Config.down`) from the overwhirled state, each level held for `hold_steps`
steps of `LinearlyImplicitEulerMaruyama` at dt = DT_OMEGA / omega_c. Per level and seed, the
steady state is the mean over the second half of the hold (the first half is discarded)
of chi (azimuth rate of the free end, rad/tau0), M (base torque, k_BT), R/L and the
extension (x_end - x_base)/L. A level is overwhirled when that mean extension is below
`FOLD_EXTENSION` (the free end has swung back behind the base); `rodsde.classify`,
whose R/L < 0.05 test is meant for T = 0, is recorded too but calls the large thermal
whirls near onset overwhirled. The seeds run side by side (`equinox.filter_vmap`).

    python studies/fig1e_thermal_hysteresis.py            # N = 30, L_p/L = 1e3, 2 seeds
    python studies/fig1e_thermal_hysteresis.py --quick    # N = 10 (tests)
    python studies/fig1e_thermal_hysteresis.py --paper-protocol   # 1e7-step holds

Writes fig1e_thermal_hysteresis.png and .json to --out.
"""

import argparse
import dataclasses
import json
import os
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import matplotlib
import numpy as np


matplotlib.use("Agg")
import matplotlib.pyplot as plt

import rodsde as rs


DT_OMEGA = 0.8  # step dt = DT_OMEGA / omega_c (eq. 6)
FOLD_EXTENSION = 0.0  # overwhirled: mean extension (x_end - x_base)/L below this
TWIRLING, OVERWHIRLING = "twirling", "overwhirling"  # the labels of `rodsde.classify`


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
        return Config(
            n_bonds=10,
            persistence_ratio=1e3,
            up=(0.9, 1.1, 1.3, 1.5),
            down=(1.3, 1.1, 0.9, 0.7),
            hold_steps=600,
            chunk_steps=200,
            save_every=5,
            seeds=2,
        )
    levels_up = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3)
    levels_down = (1.2, 1.1, 1.0, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65)
    if name == "default":
        return Config(30, 1e3, levels_up, levels_down, 3000, 1000, 10, 2)
    if name == "paper":
        # 1e7 steps per level at the paper's step, taken as 1e-3/(L_p/L) = 1e-6 tau0 at
        # L_p/L = 1e3: 10 tau0 per level, 11125 steps of dt = 0.8/omega_c.
        return Config(30, 1e3, levels_up, levels_down, 11125, 445, 5, 8)
    raise ValueError(f"unknown preset {name!r}")


def _frames(rod, ts, ys):
    """Per saved frame: omega, extension, R (a), base torque M (k_BT), end y, z (a)."""

    def one(t, y):
        r, _ = rod.unpack(y)
        return jnp.stack(
            [
                rod.drive(t),
                (r[-1, 0] - r[0, 0]) / rod.n_bonds,
                rs.end_radius(rod, y),
                rod.base_torque(t, y),
                r[-1, 1],
                r[-1, 2],
            ]
        )

    return jax.vmap(one)(ts, ys)


@eqx.filter_jit
def advance(rod, ys, t0, dt, keys, n_steps: int, save_every: int):
    """`n_steps` steps of every seed from states `ys` (seeds, state) at `t0`: saved
    times (frames,), last states (seeds, state), frame observables (seeds, frames, 6)."""
    solver = rs.LinearlyImplicitEulerMaruyama()

    def one(y, key):
        sol = rs.solve_thermal(rod, y, t0, n_steps, dt, key, save_every=save_every, solver=solver)
        return sol.ts, sol.ys[-1], _frames(rod, sol.ts, sol.ys)

    ts, ylast, frames = eqx.filter_vmap(one)(ys, keys)
    return ts[0], ylast, frames


def sweep(config: Config, progress=print) -> dict:
    """Integrate the loop; frames (seeds, times, 6) and times (times,), with non-finite
    frames (a failed chunk) set to NaN and that seed stopped there."""
    params = rs.ReducedParameters.from_omega_ratio(config.n_bonds, config.persistence_ratio, 1.0)
    levels = np.array(config.up + config.down)
    dt = DT_OMEGA / params.omega_c
    drive = rs.StepDrive(params.omega_c * levels, config.hold_steps * dt)
    rod = rs.Rod.from_reduced(params, thermal=True, drive=drive)
    keys = jax.random.split(jax.random.PRNGKey(0), config.seeds)
    ys = jnp.stack([rs.twirling_state(rod, omega=params.omega_c * levels[0])] * config.seeds)
    if config.hold_steps % config.chunk_steps:
        raise ValueError("hold_steps must be a multiple of chunk_steps.")
    chunks = len(levels) * config.hold_steps // config.chunk_steps
    alive = np.ones(config.seeds, bool)
    times, frames = [], []
    wall = time.perf_counter()
    # float64 arrays, not Python floats: a weakly typed t0 would recompile after chunk 1
    t0, dt_array = jnp.zeros((), float), jnp.full((), dt)
    for chunk in range(chunks):
        ts, ylast, fr = advance(rod, ys, t0, dt_array, keys, config.chunk_steps, config.save_every)
        ts, fr = np.asarray(ts), np.array(fr)
        fr[~alive] = np.nan
        bad = ~np.all(np.isfinite(fr), axis=(1, 2))
        alive &= ~bad
        # A seed that failed keeps its finite frames; later chunks are NaN for it.
        ys = jnp.where(jnp.asarray(alive)[:, None], ylast, ys)
        times.append(ts)
        frames.append(fr)
        t0 = jnp.full((), ts[-1])
        level = chunk * config.chunk_steps // config.hold_steps
        ext = np.nanmean(fr[:, :, 1], axis=1)
        progress(
            f"[{time.perf_counter() - wall:7.1f} s] chunk {chunk + 1}/{chunks}, "
            f"omega/omega_c = {levels[level]:.3g}, extension {np.round(ext, 3)}"
        )
        if not alive.any():
            break
    return dict(
        params=params,
        levels=levels,
        dt=dt,
        rod=rod,
        times=np.concatenate(times),
        frames=np.concatenate(frames, axis=1),
        alive=alive,
    )


def steady_states(config: Config, data: dict) -> list[dict]:
    """Per level: the branch, omega/omega_c and, per seed, the means over the second
    half of the hold of chi, M, R/L and extension, the state (folded or not) and the
    `rodsde.classify` label."""
    t, frames = data["times"], data["frames"]
    hold = config.hold_steps * data["dt"]
    n = config.n_bonds
    rows = []
    for k, ratio in enumerate(data["levels"]):
        sel = (t > (k + 0.5) * hold) & (t <= (k + 1) * hold + 1e-9 * hold)
        seeds = []
        for s in range(config.seeds):
            f = frames[s, sel]
            if len(f) < 2 or not np.all(np.isfinite(f)):
                seeds.append(None)
                continue
            positions = np.zeros((len(f), 1, 3))
            positions[:, 0, 1], positions[:, 0, 2] = f[:, 4], f[:, 5]
            chi = rs.azimuth_rate(t[sel], positions)
            ext, radius = float(f[:, 1].mean()), float(f[:, 2].mean() / n)
            seeds.append(
                dict(
                    chi=float(chi.mean()),
                    base_torque=float(f[:, 3].mean()),
                    end_radius_over_length=radius,
                    extension=ext,
                    state=OVERWHIRLING if ext < FOLD_EXTENSION else TWIRLING,
                    classify=rs.classify(ext, radius),
                )
            )
        rows.append(
            dict(
                branch="up" if k < len(config.up) else "down",
                omega_ratio=float(ratio),
                omega=float(ratio * data["params"].omega_c),
                torque_twirling=float(
                    n * ratio * data["params"].omega_c / data["params"].rotational_mobility
                ),
                seeds=seeds,
            )
        )
    return rows


def _smoothed(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing running mean over `window` frames (shorter at the start)."""
    c = np.cumsum(np.concatenate([[0.0], x]))
    k = np.arange(1, len(x) + 1)
    lo = np.maximum(k - window, 0)
    return (c[k] - c[lo]) / (k - lo)


def loop(config: Config, data: dict, rows: list[dict], window: int = 20) -> dict:
    """The loop, per seed and over all seeds (frequencies omega/omega_c).

    - `fold_level`, `unfold_level` (per seed): the level during which the extension,
      smoothed over `window` frames, first drops below `FOLD_EXTENSION` (the up-sweep's
      transition), and the later level during which it first rises above it again (the
      down-sweep's); `width` is their difference.
    - `hysteresis_levels`: levels at which every seed's down-sweep is overwhirled while
      every seed's up-sweep was twirling (steady-state labels).
    """
    t, levels = data["times"], data["levels"]
    hold = config.hold_steps * data["dt"]
    seeds = []
    for ext in data["frames"][:, :, 1]:
        smooth = _smoothed(np.nan_to_num(ext, nan=1.0), window)
        folded = np.nonzero(smooth < FOLD_EXTENSION)[0]
        fold = folded[0] if folded.size else None
        unfolded = [] if fold is None else np.nonzero(smooth[fold:] > FOLD_EXTENSION)[0]
        unfold = None if not len(unfolded) else fold + unfolded[0]

        def level(i):
            return None if i is None else float(levels[min(int(t[i] // hold), len(levels) - 1)])

        fold_level, unfold_level = level(fold), level(unfold)
        seeds.append(
            dict(
                fold_level=fold_level,
                fold_branch=None
                if fold is None
                else ("up" if t[fold] < len(config.up) * hold else "down"),
                unfold_level=unfold_level,
                width=None
                if fold_level is None or unfold_level is None
                else fold_level - unfold_level,
            )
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
        if all(s == TWIRLING for s in up[w]) and all(s == OVERWHIRLING for s in down[w])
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
        failed_seeds=[int(i) for i in np.nonzero(~data["alive"])[0]],
        loop=loop(config, data, rows),
        branches=branch_means(rows),
        levels=rows,
        series=dict(
            t=data["times"][::4].tolist(),
            omega_ratio=(data["frames"][0, ::4, 0] / params.omega_c).tolist(),
            extension=data["frames"][:, ::4, 1].tolist(),
        ),
        wall_time_runs_s=wall_runs,
    )
    result["wall_time_s"] = time.perf_counter() - wall
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "fig1e_thermal_hysteresis.json"), "w") as f:
        json.dump(result, f, indent=1)
    plot(result, os.path.join(out, "fig1e_thermal_hysteresis.png"))
    return result


def plot(result: dict, path: str):
    """(e-1) chi, (e-2) M and M/(N omega/mu_r) against omega/omega_c, up and down."""
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6), constrained_layout=True)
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
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small, fast version")
    parser.add_argument(
        "--paper-protocol", action="store_true", help="the paper's 1e7-step holds (long)"
    )
    parser.add_argument("--out", default=os.path.join("docs", "studies", "data"))
    args = parser.parse_args(argv)
    protocol = "paper" if args.paper_protocol else ("quick" if args.quick else "default")
    result = run(args.quick, args.out, protocol)
    print(json.dumps(dict(loop=result["loop"], wall_time_s=result["wall_time_s"]), indent=1))


if __name__ == "__main__":
    main()
