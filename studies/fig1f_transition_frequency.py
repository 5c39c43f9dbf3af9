"""Fig. 1(f): the transition frequency omega* against L_p/L under a stepwise ramp.

Thermal rods (k_BT = 1, clamped base, Rotne-Prager, C/A = 2) start in the twirling state
at omega_0 below the transition; omega is raised by omega_c/100 (eq. 6) every hold of
`hold_steps` steps. omega* is the drive of the level during which the rod first folds
over: the free end's extension (x_end - x_base)/L, averaged over `fold_window` saved
frames, drops below `rodsde.FOLD_EXTENSION`. Each (L_p/L, seed) ramp is a point of a
sweep (`rodsde.ThermalRamp`, a store per hold; the holds' sweeps run together on one
cluster, `rodsde.run_sweeps`, the longest holds first); a batch of `slots` ramps
shares one vmapped integrator (`LinearlyImplicitEulerMaruyama`, dt = DT_OMEGA /
omega_c) on a worker, a slot whose rod has folded (and run `after_steps` more) taking
the next ramp (`rodsde.run_ramps`). Units: a, tau0, 1/tau0, k_BT.

    python studies/fig1f_transition_frequency.py                    # N = 30, 4 stiffnesses
    python studies/fig1f_transition_frequency.py --quick            # N = 10 (tests)
    python studies/fig1f_transition_frequency.py --paper-protocol --slots 1 \
        --scheduler tcp://HOST:8786

Writes fig1f_transition_frequency.png and .json to --out.
"""

import dataclasses
import json
import time

import _common
import numpy as np

import rodsde as rs


DT_OMEGA = 0.8  # step dt = DT_OMEGA / omega_c (eq. 6)
STEP = 0.01  # omega raised by STEP * omega_c per hold, as in the paper
# Bead-model omega_c (linear stability at T = 0) over eq. (6), from
# studies/omega_c_convergence.py; used when `compute_omega_c` is off (quick mode).
MODEL_OMEGA_C_RATIO = {10: 1.0925, 15: 1.0423, 20: 1.0220, 30: 1.0048}


@dataclasses.dataclass(frozen=True)
class Config:
    """A study: the ramps and how they are integrated (steps of dt = DT_OMEGA/omega_c);
    the defaults are the documented run's.

    - `jobs`: the ramps (`rodsde.Ramp`s of `n_bonds` bonds and `levels` levels).
    - `chunk_steps`: steps per compiled call; holds are whole numbers of chunks.
    - `save_every`: steps between saved frames.
    - `slots`: ramps sent to a worker together and integrated side by side there (the
      vmapped batch).
    - `levels`: length of every ramp; a job that has not folded by then is censored.
    - `after_steps`: steps run after the fold is detected (for the time series).
    - `compute_omega_c`: compute the bead model's T = 0 omega_c (else the table).
    - `series_ratio`: the L_p/L whose chi(t), omega(t) go in panels (f-2), (f-3).
    - `fold_window`: saved frames over which the extension is smoothed for the fold test.
    - `explicit` (`GeometricEulerMaruyama` instead of `LinearlyImplicitEulerMaruyama`),
      `refine` (steps of dt / refine, for comparing schemes and steps) and
      `max_displacement` (a; refine raised where a step would move a free bead further,
      the bias of large thermal displacements): as in `rodsde.ThermalRamp`.
    """

    jobs: tuple[rs.Ramp, ...]
    n_bonds: int = 30
    chunk_steps: int = 500
    save_every: int = 10
    slots: int = 8
    levels: int = 40
    after_steps: int = 2000
    compute_omega_c: bool = True
    series_ratio: float = 10.0
    fold_window: int = 20
    explicit: bool = False
    refine: int = 1
    max_displacement: float = 0.0


def _jobs(n, levels, ratios_starts, seeds, hold_steps, first_seed=0):
    """Seeds `first_seed` ... + seeds - 1 for every (L_p/L, omega_0/omega_c) pair."""
    return tuple(
        rs.Ramp.linear(n, r, start, STEP, levels, hold_steps, seed=s, dt_omega=DT_OMEGA)
        for r, start in ratios_starts
        for s in range(first_seed, first_seed + seeds)
    )


def preset(name: str) -> Config:
    """`quick` (tests), `default` (the documented run) or `paper` (the paper's holds)."""
    if name == "quick":
        # N = 10: the slow bending time 1/chi_c is 63/omega_c, six times shorter than
        # at N = 30 (380/omega_c), so the holds are six times shorter in steps.
        # A stiff control (L_p/L = 1e3, two seeds) shows that the lowering is thermal.
        jobs = _jobs(10, 40, [(10.0, 0.88)], 4, 300) + _jobs(10, 40, [(1000.0, 1.12)], 2, 300)
        return Config(
            jobs, 10, chunk_steps=100, save_every=5, slots=6, after_steps=100,
            compute_omega_c=False,
        )  # fmt: skip
    if name == "default":
        # Four seeds at L_p/L = 10, where the two holds are compared, three elsewhere.
        return Config(
            _jobs(30, 40, [(10.0, 0.84)], 4, 2000)
            + _jobs(30, 40, [(3.0, 0.50), (100.0, 0.95), (1000.0, 1.04)], 3, 2000)
            + _jobs(30, 40, [(10.0, 0.84)], 4, 4000, first_seed=100)
        )
    if name == "paper":
        # 1e7 steps per hold at the paper's step, 1e-3/(L_p/L) tau0: 1e4/(L_p/L) tau0 =
        # 8900/omega_c, i.e. 11125 steps of dt = 0.8/omega_c.
        ratios = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1000.0]
        jobs = _jobs(30, 80, [(r, 0.50) for r in ratios], 16, 11125)
        jobs += _jobs(30, 80, [(10.0, 0.70)], 16, 3 * 11125, first_seed=100)
        return Config(
            jobs, chunk_steps=445, save_every=5, slots=32, levels=80, after_steps=11125,
            fold_window=40,
        )  # fmt: skip
    raise ValueError(f"unknown preset {name!r}")


def ramp_protocol(config: Config, hold_steps: int) -> rs.ThermalRamp:
    """The ramps of `config` with holds of `hold_steps` steps, as a sweep protocol."""
    return rs.ThermalRamp(
        hold_steps, config.chunk_steps, config.save_every, step=STEP, count=config.levels,
        dt_omega=DT_OMEGA, stop_on_fold=True, fold_window=config.fold_window,
        after_steps=config.after_steps, scheme="explicit" if config.explicit else "implicit",
        refine=config.refine, max_displacement=config.max_displacement, slots=config.slots,
    )  # fmt: skip


def refine_for(config: Config, ratio: float) -> int:
    """`config.refine`, raised for L_p/L = `ratio` as `config.max_displacement` requires."""
    ramp = rs.Ramp(config.n_bonds, ratio, (1.0,), config.chunk_steps, dt_omega=DT_OMEGA)
    return ramp_protocol(config, config.chunk_steps).substeps(ramp)


def run_jobs(config: Config, out: str, quick: bool, how: _common.Execution | None = None) -> list:
    """Integrate every ramp of `config`, one sweep per hold, all on one cluster (the
    longest holds first), each ramp until `after_steps` after its fold or the end of
    its ramp: omega*, the per-level steady means and the time series of each job
    (`rodsde.RampRun.summary`), in the order of `config.jobs`."""
    holds = sorted({j.hold_steps for j in config.jobs}, reverse=True)
    jobs, specs = {}, []
    for hold in holds:
        jobs[hold] = [j for j in config.jobs if j.hold_steps == hold]
        columns = zip(*((j.persistence_ratio, j.omega_ratios[0], j.seed) for j in jobs[hold]))
        points = dict(zip(("persistence", "omega_ratio", "seed"), map(list, columns)))
        fixed = dict(bonds=config.n_bonds, temperature=1.0, shape="twirling")
        grid = rs.Grid(points=points, fixed=fixed)
        name = f"fig1f_transition_frequency_hold{hold}"
        specs.append(rs.SweepSpec(grid, ramp_protocol(config, hold), name=name, batch=config.slots))
    datasets = _common.sweeps(specs, out, [s.name for s in specs], quick, how)
    done = {}
    for hold, spec, ds in zip(holds, specs, datasets):
        for job, r in zip(jobs[hold], spec.protocol.ramp_runs(ds, spec.grid)):
            done[job] = dict(r.summary(series=True), refine=r.substeps)
    return [done[j] for j in config.jobs]


def step_limits(config: Config) -> dict:
    """dt and the explicit stability limit (tau0) per L_p/L at the twirling state at
    omega_c (`rodsde.step_report`): `rodsde.max_stable_step`, or in quick mode its
    estimate from the twist mode, `rodsde.twist_step_limit`. An explicit step above the
    limit is refused."""
    out = {}
    for ratio in sorted({j.persistence_ratio for j in config.jobs}):
        params = rs.ReducedParameters.from_omega_ratio(config.n_bonds, ratio, 1.0)
        refine = refine_for(config, ratio)
        dt = DT_OMEGA / params.omega_c_theory / refine
        rod = rs.Rod.from_reduced(params, thermal=True)
        estimate = not config.compute_omega_c
        report = rs.step_report(rod, dt, estimate=estimate, explicit=config.explicit)
        out[f"{ratio:g}"] = dict(report, refine=refine)
    return out


def model_omega_c_ratio(config: Config) -> float:
    """The bead model's T = 0 critical frequency over eq. (6) for N (independent of
    L_p/L, which only sets the time scale)."""
    if config.compute_omega_c:
        params = rs.ReducedParameters.from_omega_ratio(config.n_bonds, 1000.0, 1.0)
        return rs.critical_frequency(rs.Rod.from_reduced(params)).ratio
    return MODEL_OMEGA_C_RATIO[config.n_bonds]


def run(quick: bool, out: str, protocol=None, config=None, how=None) -> dict:
    """Run the study (`protocol`: "quick", "default" or "paper"; `quick` picks
    "quick"; `how`: a `_common.Execution`), write the JSON and PNG to `out`, return the
    JSON's content."""
    config = config or preset(protocol or ("quick" if quick else "default"))
    wall = time.perf_counter()
    limits = step_limits(config)  # refuses an unstable explicit step before running
    jobs = run_jobs(config, out, quick, how)
    wall_runs = time.perf_counter() - wall
    result = dict(
        protocol=protocol or ("quick" if quick else "default"),
        n_bonds=config.n_bonds,
        dt_omega_c=DT_OMEGA,
        step_ratio=STEP,
        fold_extension=rs.FOLD_EXTENSION,
        solver="GeometricEulerMaruyama" if config.explicit else "LinearlyImplicitEulerMaruyama",
        config=dict((k, v) for k, v in dataclasses.asdict(config).items() if k != "jobs"),
        model_omega_c_ratio=model_omega_c_ratio(config),
        step_limits=limits,
        statistics=rs.ramp_statistics(jobs),
        jobs=jobs,
        wall_time_runs_s=wall_runs,
    )
    shown = shown_series(result)
    for i, j in enumerate(jobs):  # thinned and rounded, to keep the JSON small
        every = 2 if i in shown else 20
        j.update(series=_common.thin(j["series"], every), series_every_frames=every)
    return _common.finish(out, "fig1f_transition_frequency", result, plot, wall)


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
        label = f"hold {hold} steps ({hold * result['dt_omega_c']:.0f}/$\\omega_c$)"
        ax.errorbar(x, y, e, fmt=marker + "-", capsize=3, mfc="none", label=label)
        for s, xi in zip(rows, x):
            values = s["omega_star_ratio_values"]
            ax.plot([xi] * len(values), values, ".", color="0.6", ms=3)
    last = result["step_ratio"] * (result["config"]["levels"] - 1)  # the ramp's end
    for row in filter(washed_out, stats):
        x, key = row["persistence_ratio"], (row["persistence_ratio"], row["hold_steps"])
        jobs = [j for j in result["jobs"] if (j["persistence_ratio"], j["hold_steps"]) == key]
        folds = [j["omega_star_ratio"] for j in jobs if j["omega_star_ratio"] is not None]
        ends = [j["start_ratio"] + last for j in jobs if j["omega_star_ratio"] is None]
        label = f"$L_p/L$ = {x:g}: fold, unfolded again ({len(folds)} of {len(jobs)} seeds)"
        ax.plot([x] * len(folds), folds, "v", color="0.4", mfc="none", label=label)
        label = f"$L_p/L$ = {x:g}: no fold up to here ({len(ends)} of {len(jobs)})"
        ax.plot([x] * len(ends), ends, "^", color="0.4", label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label=r"eq. (6)")
    ax.axhline(
        result["model_omega_c_ratio"], color="k", lw=0.8, ls="--", label=r"bead model, $T = 0$"
    )
    ax.set(xscale="log", xlabel=r"$L_p/L$", ylabel=r"$\omega^*/\omega_c$")
    ax.set_title(f"(f-1) N = {result['n_bonds']}")
    ax.legend(fontsize=7)
    ax_chi, ax_om = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    top = 0.0
    for j in (result["jobs"][i] for i in shown_series(result)):
        s, t = j["series"], np.asarray(j["series"]["t"])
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
    ax_chi.set_ylabel(r"$\chi$ (rad/$\tau_0$)")
    ax_chi.set_title(f"(f-2, f-3) $L_p/L$ = {result['config']['series_ratio']:g}")
    ax_om.set(xlabel=r"$t$ ($\tau_0$)", ylabel=r"$\omega/\omega_c$")
    ax_chi.legend(fontsize=7)
    _common.save(fig, path)


def shown_series(result: dict) -> list[int]:
    """Indices of the jobs drawn in (f-2), (f-3): the first seed of each hold at
    `series_ratio`."""
    first = {}
    for i, j in enumerate(result["jobs"]):
        if j["persistence_ratio"] == result["config"]["series_ratio"]:
            first.setdefault(j["hold_steps"], i)
    return list(first.values())


def main(argv=None):
    parser = _common.parser(__doc__, paper=True, sweep=True)
    parser.add_argument("--max-displacement", type=float, default=0.0,
                        help="largest thermal displacement of a bead per step (a); smaller "
                        "steps where needed, e.g. 0.1 (default off: dt = 0.8/omega_c)")  # fmt: skip
    parser.add_argument("--slots", type=int, default=None,
                        help="ramps integrated together on a worker (the vmapped batch; "
                        "default the preset's, 32 with --paper-protocol; on a cluster with "
                        "about as many workers as ramps, 1)")  # fmt: skip
    args = parser.parse_args(argv)
    protocol = _common.protocol(args)
    if args.slots is not None and args.slots < 1:
        parser.error(f"--slots must be an integer >= 1, got {args.slots}")
    try:
        config = dataclasses.replace(preset(protocol), max_displacement=args.max_displacement)
        if args.slots is not None:
            config = dataclasses.replace(config, slots=args.slots)
        refine_for(config, 1.0)  # checks it
    except ValueError as err:
        parser.error(str(err))
    result = run(args.quick, args.out, protocol, config, _common.execution(args))
    print(json.dumps(result["statistics"], indent=1))


if __name__ == "__main__":
    main()
