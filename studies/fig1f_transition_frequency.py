"""Fig. 1(f): the transition frequency omega* against L_p/L under a stepwise ramp.

Thermal rods (k_BT = 1, clamped base, Rotne-Prager, C/A = 2) start in the twirling state
at omega_0 below the transition; omega is raised by omega_c/100 (eq. 6) every hold of
`hold_steps` steps. omega* is the drive of the level during which the rod first folds
over: the free end's extension (x_end - x_base)/L, averaged over `fold_window` saved
frames, drops below `rodsde.FOLD_EXTENSION`. Each (L_p/L, seed) run is a job; the jobs share one
compiled, vmapped integrator (`LinearlyImplicitEulerMaruyama`, dt = DT_OMEGA / omega_c) in a
fixed number of slots, and a slot whose rod has folded (and run `after_steps` more) takes
the next job. Reduced units: lengths a, times tau0, frequencies 1/tau0, torques k_BT.

    python studies/fig1f_transition_frequency.py                    # N = 30, 4 stiffnesses
    python studies/fig1f_transition_frequency.py --quick            # N = 10 (tests)
    python studies/fig1f_transition_frequency.py --paper-protocol   # 1e7-step holds

Writes fig1f_transition_frequency.png and .json to --out.
"""

import dataclasses
import json
import math
import time

import _common
import jax
import numpy as np

import rodsde as rs


DT_OMEGA = 0.8  # step dt = DT_OMEGA / omega_c (eq. 6)
STEP = 0.01  # omega raised by STEP * omega_c per hold, as in the paper
# Bead-model omega_c (linear stability at T = 0) over eq. (6), from
# studies/omega_c_convergence.py; used when `compute_omega_c` is off (quick mode).
MODEL_OMEGA_C_RATIO = {10: 1.0925, 15: 1.0423, 20: 1.0220, 30: 1.0048}


@dataclasses.dataclass(frozen=True)
class Job:
    """One ramp: stiffness L_p/L, noise seed, hold (steps) and first level omega_0/omega_c."""

    persistence_ratio: float
    seed: int
    hold_steps: int
    start: float


@dataclasses.dataclass(frozen=True)
class Config:
    """A study: N, the jobs, and how they are integrated (steps of dt = DT_OMEGA/omega_c).

    - `chunk_steps`: steps per compiled call; holds are whole numbers of chunks.
    - `save_every`: steps between saved frames.
    - `slots`: trajectories integrated side by side (the vmapped batch).
    - `levels`: length of every ramp; a job that has not folded by then is censored.
    - `after_steps`: steps run after the fold is detected (for the time series).
    - `compute_omega_c`: compute the bead model's T = 0 omega_c (else the table).
    - `fold_window`: saved frames over which the extension is smoothed for the fold test.
    - `explicit`: `GeometricEulerMaruyama` instead of `LinearlyImplicitEulerMaruyama`.
    - `refine`: the solver steps at dt / refine, every step count above multiplied by
      refine (the same holds, chunks and frames in time), for comparing schemes and
      steps.
    - `max_kick`: if > 0, a stiffness whose step would move a free bead by more than
      `max_kick` (a) per step, sqrt(2 mu0 k_BT dt), runs with `refine` raised until it
      does not (the bias of large kicks, see `rodsde.choose_thermal_step`); jobs are run in
      groups of equal refine.
    """

    n_bonds: int
    jobs: tuple[Job, ...]
    chunk_steps: int
    save_every: int
    slots: int
    levels: int
    after_steps: int
    compute_omega_c: bool
    series_ratio: float  # L_p/L whose chi(t), omega(t) go in panels (f-2), (f-3)
    fold_window: int = 20
    explicit: bool = False
    refine: int = 1
    max_kick: float = 0.0


def _jobs(ratios_starts, seeds, hold_steps):
    """Seeds 0 ... seeds - 1 for every (L_p/L, omega_0/omega_c) pair."""
    return tuple(Job(r, s, hold_steps, start) for r, start in ratios_starts for s in range(seeds))


def preset(name: str) -> Config:
    """`quick` (tests), `default` (the documented run) or `paper` (the paper's holds)."""
    if name == "quick":
        # N = 10: the slow bending time 1/chi_c is 63/omega_c, six times shorter than
        # at N = 30 (380/omega_c), so the holds are six times shorter in steps.
        # A stiff control (L_p/L = 1e3, two seeds) shows that the lowering is thermal.
        return Config(
            n_bonds=10,
            jobs=_jobs([(10.0, 0.88)], 4, 300) + _jobs([(1000.0, 1.12)], 2, 300),
            chunk_steps=100,
            save_every=5,
            slots=6,
            levels=40,
            after_steps=100,
            compute_omega_c=False,
            series_ratio=10.0,
        )
    if name == "default":
        # Four seeds at L_p/L = 10, where the two holds are compared, three elsewhere.
        jobs = (
            _jobs([(10.0, 0.84)], 4, 2000)
            + _jobs([(3.0, 0.50), (100.0, 0.95), (1000.0, 1.04)], 3, 2000)
            + tuple(Job(10.0, 100 + s, 4000, 0.84) for s in range(4))
        )
        return Config(
            n_bonds=30,
            jobs=jobs,
            chunk_steps=500,
            save_every=10,
            slots=8,
            levels=40,
            after_steps=2000,
            compute_omega_c=True,
            series_ratio=10.0,
        )
    if name == "paper":
        # 1e7 steps per hold at the paper's step, taken as 1e-3 / (L_p/L) tau0 (1e-4 at
        # L_p/L = 10, 1e-6 at 1e3): 1e4/(L_p/L) tau0 = 8900/omega_c, i.e. 11125 steps
        # of dt = 0.8/omega_c.
        ratios = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1000.0]
        long_hold = tuple(Job(10.0, 100 + s, 3 * 11125, 0.70) for s in range(16))
        return Config(
            n_bonds=30,
            jobs=_jobs([(r, 0.50) for r in ratios], 16, 11125) + long_hold,
            chunk_steps=445,
            save_every=5,
            slots=32,
            levels=80,
            after_steps=11125,
            compute_omega_c=True,
            series_ratio=10.0,
            fold_window=40,
        )
    raise ValueError(f"unknown preset {name!r}")


def _params(n, ratio):
    return rs.ReducedParameters.from_omega_ratio(n, ratio, 1.0)


def make_rod(n: int, job: Job, levels: int) -> tuple[rs.Rod, float]:
    """Thermal rod with the job's ramp as a `StepDrive`, and the step unit
    dt = DT_OMEGA / omega_c (tau0) in which holds are counted."""
    params = _params(n, job.persistence_ratio)
    dt = DT_OMEGA / params.omega_c
    omegas = params.omega_c * (job.start + STEP * np.arange(levels))
    drive = rs.StepDrive(omegas, job.hold_steps * dt)
    return rs.Rod.from_reduced(params, thermal=True, drive=drive), dt


def scheme(config: Config) -> tuple[rs.GeometricEulerMaruyama, int]:
    """The solver and the number of its steps per step unit."""
    if not (isinstance(config.refine, int) and config.refine >= 1):
        raise ValueError(f"refine must be an integer >= 1, got {config.refine!r}.")
    solver = rs.GeometricEulerMaruyama() if config.explicit else rs.LinearlyImplicitEulerMaruyama()
    return solver, config.refine


def refine_for(config: Config, ratio: float) -> int:
    """`config.refine`, raised for L_p/L = `ratio` as `config.max_kick` requires."""
    if config.max_kick <= 0:
        return config.refine
    unit = DT_OMEGA / _params(config.n_bonds, ratio).omega_c
    return max(config.refine, math.ceil(2 * unit / config.max_kick**2 - 1e-9))


def run_all(config: Config, progress=print) -> list[dict]:
    """`run_jobs` for each group of jobs with the same `refine_for`; summaries in the
    order of `config.jobs`."""
    groups = {}
    for i, job in enumerate(config.jobs):
        groups.setdefault(refine_for(config, job.persistence_ratio), []).append(i)
    done = {}
    for refine, indices in sorted(groups.items()):
        group = dataclasses.replace(
            config, jobs=tuple(config.jobs[i] for i in indices), refine=refine, max_kick=0.0
        )
        for i, summary in zip(indices, run_jobs(group, progress)):
            done[i] = dict(summary, refine=refine)
    return [done[i] for i in range(len(config.jobs))]


def run_jobs(config: Config, progress=print) -> list[dict]:
    """Integrate every job of `config` as the members of one `rodsde.run_ensemble` in
    `config.slots` slots, each until `after_steps` after its fold or the end of its
    ramp; one summary dict per job (see `summarise`)."""
    n = config.n_bonds
    for job in config.jobs:
        if job.hold_steps % config.chunk_steps:
            raise ValueError(f"hold_steps {job.hold_steps} not a multiple of chunk_steps.")
    solver, refine = scheme(config)
    members, units = [], []
    for job in config.jobs:
        rod, unit = make_rod(n, job, config.levels)
        key = jax.random.PRNGKey(job.seed)
        steps = config.levels * job.hold_steps * refine
        members.append(rs.Member(rod, rs.twirling_state(rod), key, unit / refine, steps))
        units.append(unit)
    stop = rs.FoldStop(window=config.fold_window, after_steps=config.after_steps * refine)
    runs = rs.run_ensemble(
        members,
        chunk_steps=config.chunk_steps * refine,
        save_every=config.save_every * refine,
        solver=solver,
        slots=config.slots,
        stop=stop,
        progress=progress,
    )
    return [
        summarise(run, job, unit, _params(n, job.persistence_ratio).omega_c, n, stop)
        for run, job, unit in zip(runs, config.jobs, units)
    ]


def summarise(run: rs.MemberRun, job: Job, dt: float, omega_c: float, n: int, stop) -> dict:
    """omega* (`rodsde.ramp_transition`), the per-level steady means
    (`rodsde.ramp_levels`) and the time series of one job."""
    obs, hold = run.observables, job.hold_steps * dt
    return dict(
        persistence_ratio=job.persistence_ratio,
        seed=job.seed,
        hold_steps=job.hold_steps,
        hold_time=hold,
        start_ratio=job.start,
        dt=dt,
        omega_c=omega_c,
        failed=run.failed,
        **rs.ramp_transition(obs, hold, omega_c, stop),
        levels=rs.ramp_levels(obs, hold, omega_c, n),
        series=dict(
            t=obs.time.tolist(),
            omega_ratio=(obs.omega / omega_c).tolist(),
            chi=obs.chi.tolist(),
            extension=obs.extension.tolist(),
        ),
    )


def statistics(jobs: list[dict]) -> list[dict]:
    """omega*/omega_c per (L_p/L, hold) over the seeds (`rodsde.transition_statistics`)."""
    groups = {}
    for j in jobs:
        groups.setdefault((j["persistence_ratio"], j["hold_steps"]), []).append(j)
    return [
        dict(
            persistence_ratio=ratio,
            hold_steps=hold,
            hold_time=js[0]["hold_time"],
            **rs.transition_statistics(js),
        )
        for (ratio, hold), js in sorted(groups.items())
    ]


def step_limits(config: Config) -> dict:
    """dt and the explicit stability limit `rodsde.max_stable_step` (tau0) per L_p/L, at
    the twirling state at omega_c. In quick mode the limit is the estimate
    2 / (4 mu_r C), the fastest (twist) rate; the full run evaluates it."""
    out = {}
    for ratio in sorted({j.persistence_ratio for j in config.jobs}):
        params = _params(config.n_bonds, ratio)
        rod = rs.Rod.from_reduced(params, thermal=True)
        refine = refine_for(config, ratio)
        dt = DT_OMEGA / params.omega_c / refine
        if config.compute_omega_c:
            limit, how = rs.max_stable_step(rod, rs.twirling_state(rod)), "max_stable_step"
        else:
            limit, how = 1.0 / (2 * params.rotational_mobility * params.twist_modulus), "estimate"
        if config.explicit and dt > limit:
            raise ValueError(
                f"refine = {refine} gives dt = {dt:.3g} tau0 at "
                f"L_p/L = {ratio:g}, above the explicit stability limit {limit:.3g} tau0."
            )
        out[f"{ratio:g}"] = dict(
            dt=dt,
            refine=refine,
            kick=math.sqrt(2 * dt),
            max_stable_step=limit,
            dt_over_limit=dt / limit,
            how=how,
        )
    return out


def model_omega_c_ratio(config: Config) -> float:
    """The bead model's T = 0 critical frequency over eq. (6) for N (independent of
    L_p/L, which only sets the time scale)."""
    if config.compute_omega_c:
        rod = rs.Rod.from_reduced(_params(config.n_bonds, 1000.0))
        return float(rs.critical_frequency(rod).omega_c / _params(config.n_bonds, 1000.0).omega_c)
    return MODEL_OMEGA_C_RATIO[config.n_bonds]


def run(quick: bool, out: str, protocol: str | None = None, config: Config | None = None) -> dict:
    """Run the study (`protocol`: "quick", "default" or "paper"; `quick` picks
    "quick"), write the JSON and PNG to `out`, return the JSON's content."""
    config = config or preset(protocol or ("quick" if quick else "default"))
    wall = time.perf_counter()
    limits = step_limits(config)  # refuses an unstable explicit step before running
    jobs = run_all(config)
    wall_runs = time.perf_counter() - wall
    result = dict(
        protocol=protocol or ("quick" if quick else "default"),
        n_bonds=config.n_bonds,
        dt_omega_c=DT_OMEGA,
        step_ratio=STEP,
        fold_extension=rs.FOLD_EXTENSION,
        solver=type(scheme(config)[0]).__name__,
        config=dict((k, v) for k, v in dataclasses.asdict(config).items() if k != "jobs"),
        model_omega_c_ratio=model_omega_c_ratio(config),
        step_limits=limits,
        statistics=statistics(jobs),
        jobs=jobs,
        wall_time_runs_s=wall_runs,
    )
    return _common.finish(out, "fig1f_transition_frequency", compact(result), plot, wall)


def washed_out(row: dict) -> bool:
    """A stiffness without a sharp transition: some seeds never folded, or the folded
    rods mostly unfolded again (`statistics` row)."""
    return row["censored"] > 0 or (row["unfolded_after_mean"] or 0.0) > 0.5


def plot(result: dict, path: str):
    """(f-1) omega*/omega_c against L_p/L, seed means with standard errors (seeds grey);
    washed-out stiffnesses (`washed_out`) as triangles: folds that unfolded again, and
    the end of the ramp for seeds that never folded. (f-2), (f-3) chi(t), smoothed, and
    omega(t)/omega_c at `series_ratio`, one seed per hold (chi averaged over an eighth of a
    hold); dotted lines mark the fold."""
    fig = _common.pyplot().figure(figsize=(10, 4.2), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.1, 1])
    ax = fig.add_subplot(grid[:, 0])
    stats = result["statistics"]
    holds = sorted({s["hold_steps"] for s in stats})
    for hold, marker in zip(holds, "osD^"):
        rows = [s for s in stats if s["hold_steps"] == hold and not washed_out(s)]
        if not rows:
            continue
        x = np.array([s["persistence_ratio"] for s in rows]) * (1.08 if hold != holds[0] else 1)
        y = [s["omega_star_ratio_mean"] for s in rows]
        e = [s["omega_star_ratio_sem"] or 0.0 for s in rows]
        hold_omega_c = hold * result["dt_omega_c"]  # the hold in units of 1/omega_c
        label = f"hold {hold} steps ({hold_omega_c:.0f}/$\\omega_c$)"
        ax.errorbar(x, y, e, fmt=marker + "-", capsize=3, mfc="none", label=label)
        for s, xi in zip(rows, x):
            values = s["omega_star_ratio_values"]
            ax.plot([xi] * len(values), values, ".", color="0.6", ms=3)
    levels = result["config"]["levels"]
    for row in filter(washed_out, stats):
        jobs = [
            j
            for j in result["jobs"]
            if j["persistence_ratio"] == row["persistence_ratio"]
            and j["hold_steps"] == row["hold_steps"]
        ]
        x = row["persistence_ratio"]
        folds = [j["omega_star_ratio"] for j in jobs if j["omega_star_ratio"] is not None]
        ends = [j["start_ratio"] + result["step_ratio"] * (levels - 1) for j in jobs]
        ends = [e for e, j in zip(ends, jobs) if j["omega_star_ratio"] is None]
        n = len(jobs)
        label = f"$L_p/L$ = {x:g}: fold, unfolded again ({len(folds)} of {n} seeds)"
        ax.plot([x] * len(folds), folds, "v", color="0.4", mfc="none", label=label)
        label = f"$L_p/L$ = {x:g}: no fold up to here ({len(ends)} of {n})"
        ax.plot([x] * len(ends), ends, "^", color="0.4", label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label=r"eq. (6)")
    ax.axhline(
        result["model_omega_c_ratio"], color="k", lw=0.8, ls="--", label=r"bead model, $T = 0$"
    )
    ax.set(
        xscale="log",
        xlabel=r"$L_p/L$",
        ylabel=r"$\omega^*/\omega_c$",
        title=f"(f-1) N = {result['n_bonds']}",
    )
    ax.legend(fontsize=7)
    ax_chi, ax_om = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    top = 0.0
    for j in (result["jobs"][i] for i in shown_series(result)):
        s = j["series"]
        t = np.asarray(s["t"])
        # smoothed over an eighth of a hold
        window = max(1, int(round(len(t) * j["hold_time"] / (8 * max(t[-1], 1e-300)))))
        chi = rs.running_mean(np.asarray(s["chi"]), window)
        label = f"seed {j['seed']}, hold {j['hold_steps']}"
        ax_chi.plot(t, chi, lw=0.8, label=label)
        ax_om.plot(t, s["omega_ratio"], lw=1.0, label=label)
        top = max(top, float(np.max(chi[t > j["hold_time"]], initial=0.0)))
        if j["fold_time"] is not None:
            for a in (ax_chi, ax_om):
                a.axvline(j["fold_time"], color=a.lines[-1].get_color(), lw=0.6, ls=":")
    # the first hold starts from the straight rod; its transient is left out of the scale
    ax_chi.set_ylim(-0.5 * top, 1.2 * top)
    ax_chi.set(
        ylabel=r"$\chi$ (rad/$\tau_0$)",
        title=f"(f-2, f-3) $L_p/L$ = {result['config']['series_ratio']:g}",
    )
    ax_om.set(xlabel=r"$t$ ($\tau_0$)", ylabel=r"$\omega/\omega_c$")
    ax_chi.legend(fontsize=7)
    _common.save(fig, path)


def shown_series(result: dict) -> list[int]:
    """Indices of the jobs drawn in (f-2), (f-3): the first seed of each hold at
    `series_ratio`."""
    shown, holds = [], set()
    for i, j in enumerate(result["jobs"]):
        if j["persistence_ratio"] == result["config"]["series_ratio"]:
            if j["hold_steps"] not in holds:
                holds.add(j["hold_steps"])
                shown.append(i)
    return shown


def compact(result: dict, every: int = 20, every_shown: int = 2, digits: int = 5) -> dict:
    """The result with the time series thinned (every `every`-th frame, every
    `every_shown`-th for the jobs drawn in (f-2), (f-3)) and rounded to `digits`
    significant digits, to keep the JSON small."""
    out = dict(result, jobs=[])
    shown = shown_series(result)
    for i, j in enumerate(result["jobs"]):
        k = every_shown if i in shown else every
        series = {
            key: [float(f"{v:.{digits}g}") for v in values[::k]]
            for key, values in j["series"].items()
        }
        out["jobs"].append(dict(j, series=series, series_every_frames=k))
    return out


def main(argv=None):
    parser = _common.parser(__doc__)
    parser.add_argument(
        "--paper-protocol", action="store_true", help="the paper's 1e7-step holds (long)"
    )
    parser.add_argument(
        "--max-kick",
        type=float,
        default=0.0,
        help="largest thermal displacement of a bead per step (a); smaller steps where "
        "needed, e.g. 0.1 (off by default: the documented run uses dt = 0.8/omega_c)",
    )
    args = parser.parse_args(argv)
    if args.max_kick < 0 or not math.isfinite(args.max_kick):
        parser.error(f"--max-kick must be finite and >= 0, got {args.max_kick}")
    protocol = "paper" if args.paper_protocol else ("quick" if args.quick else "default")
    config = dataclasses.replace(preset(protocol), max_kick=args.max_kick)
    result = run(args.quick, args.out, protocol, config)
    print(json.dumps(result["statistics"], indent=1))


if __name__ == "__main__":
    main()
