"""Benchmark: the sweep layer (`rodsde.run_sweep`) on local Dask clusters.

1. Strong scaling. The same sweep, a Fig. 1(g)-like sub-grid (N = 30, L_p/L = 1e3,
   omega/omega_c in {0.9, 1.12} x alpha in {0.4, 0.8, 1.25, 1.8, 2.5}: 10
   `rodsde.RunToStop` points with the study's stopping rule, t_max = 400 / chi_c, chunks
   of 5 / chi_c, rtol = atol = 1e-5), on a `LocalCluster` of 1 and then 2 worker
   processes, each into a fresh store. All runs share one persistent compilation cache,
   filled first by a warm-up sweep (its time is the compile time), so that both runs
   load the integrators instead of compiling them. Efficiency = T(1) / (2 T(2)), for the
   whole `run_sweep` call (cluster start included) and for the points alone (from the
   first submission to the last write).
2. Overhead per point: on the 1-worker run, points run one after the other, so the time
   between two writes minus the second point's run time on its worker (`wall_s`) is
   what the sweep layer adds per point (scheduling and transfer), as a fraction of the
   point's run time; the client's store write, which overlaps the worker's next point,
   is reported beside it.
3. The paper's Fig. 1(f) protocol (`studies/fig1f_transition_frequency.py
   --paper-protocol`: 8 stiffnesses x 16 seeds of 80 levels of 11 125 steps, and 16
   seeds at L_p/L = 10 with holds three times longer, N = 30) on 64 workers, estimated
   from two measured `rodsde.ThermalRamp` sweeps at N = 30 (3 ramps of 2 and of 6
   levels, batch 2: a task of two vmapped members and one of one): the cost per
   member-step from the difference of their run times, and the compile time.

Wall times are `time.perf_counter` seconds; the load average before and after each part
is recorded (other work on a shared machine slows everything). Results go to
benchmarks/sweep.json.

Usage: python benchmarks/sweep.py [--parts ramp scaling full] [--cache DIR]
       [--out benchmarks/sweep.json]
"""

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent
OMEGAS, ALPHAS = [0.9, 1.12], [0.4, 0.8, 1.25, 1.8, 2.5]
N_BONDS, PERSISTENCE = 30, 1e3
# The paper's Fig. 1(f): (ramps, levels, steps per hold) for each hold.
PAPER = [(128, 80, 11125), (16, 80, 3 * 11125)]


def fig1g_spec(omegas, alphas, t_max=400.0, name="scaling") -> rs.SweepSpec:
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, PERSISTENCE, 1.0)
    chi_c = float(rs.critical_frequency(rs.Rod.from_reduced(params)).chi_c)
    grid = rs.Grid(
        axes=dict(omega_ratio=omegas, alpha=alphas),
        fixed=dict(bonds=N_BONDS, persistence=PERSISTENCE, shape="twirling_arc"),
    )
    stop = rs.RunToStop(t_max / chi_c, 5.0 / chi_c, rtol=1e-5, atol=1e-5)
    return rs.SweepSpec(grid, stop, name=name)


def timed_sweep(spec, store, workers, cache) -> dict:
    reports = []
    tick = time.perf_counter()
    ds = rs.run_sweep(spec, store, workers=workers, compilation_cache=cache,
                      progress=reports.append)  # fmt: skip
    wall = time.perf_counter() - tick
    assert (ds.status == 1).all(), ds.error.values
    return dict(
        workers=workers,
        wall_s=wall,
        points_s=reports[-1].elapsed,
        point_wall_s=ds.wall_s.values.ravel().tolist(),
        point_compile_s=ds.compile_s.values.ravel().tolist(),
        write_s=[r.write_s for r in reports],
        elapsed_s=[r.elapsed for r in reports],
        report_wall_s=[r.wall_s for r in reports],
        states=ds.state.values.ravel().tolist() if "state" in ds else None,
        steps=ds.steps.values.ravel().tolist(),
        load_after=os.getloadavg(),
    )


def full_spec() -> rs.SweepSpec:
    """The study's whole (omega, alpha) grid at N = 30, as `studies/fig1g_stability_diagram.py`
    runs it."""
    sys.path.insert(0, str(ROOT / "studies"))
    import fig1g_stability_diagram as fig1g

    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, PERSISTENCE, 1.0)
    chi_c = float(rs.critical_frequency(rs.Rod.from_reduced(params)).chi_c)
    return fig1g.spec(N_BONDS, PERSISTENCE, fig1g.OMEGA_RATIOS, fig1g.ALPHAS, chi_c, 400.0)


def scaling(spec, tmp, label, cache) -> dict:
    """`spec` on 1 and then 2 workers, each into a fresh store."""
    runs = []
    for w in (1, 2):
        load = os.getloadavg()
        runs.append(timed_sweep(spec, os.path.join(tmp, f"{label}-w{w}.zarr"), w, cache))
        runs[-1]["load_before"] = load
    one, two = runs
    grid = {k: list(v) for k, v in spec.grid.axes.items()}
    return dict(
        grid=dict(grid, bonds=N_BONDS),
        points=len(one["steps"]),
        runs=runs,
        efficiency=one["wall_s"] / (2 * two["wall_s"]),
        efficiency_points=one["points_s"] / (2 * two["points_s"]),
        same_states=one["states"] == two["states"],
    )


def overhead(run: dict) -> dict:
    """Per point after the first, on one worker: the time between two writes less the
    later point's run time on the worker."""
    elapsed, wall = np.array(run["elapsed_s"]), np.array(run["report_wall_s"])
    gaps = np.diff(elapsed) - wall[1:]
    return dict(
        per_point_s=float(np.mean(gaps)),
        per_point_max_s=float(np.max(gaps)),
        write_s_mean=float(np.mean(run["write_s"])),
        point_run_s_mean=float(np.mean(wall[1:])),
        fraction=float(np.mean(gaps) / np.mean(wall[1:])),
    )


def ramp_cost(tmp, cache, levels=(2, 6), hold=890) -> dict:
    """Two ThermalRamp sweeps at N = 30, 3 ramps each (batch 2: a task of two vmapped
    members and one of one), of `levels` levels of `hold` steps. The cost per
    member-step is the difference of their run times less compilation (tracing and
    start-up cancel) over the difference of their steps; the compile time is that of
    the first sweep's first task (the second loads it from the cache)."""
    grid = rs.Grid(
        points=dict(persistence=[10.0, 1000.0, 100.0], seed=[0, 1, 2]),
        fixed=dict(bonds=N_BONDS, temperature=1.0, shape="twirling", omega_ratio=0.5),
    )
    runs = []
    for count in levels:
        spec = rs.SweepSpec(grid, rs.ThermalRamp(hold, hold // 2, 5, step=0.01, count=count),
                            name=f"ramp-{count}", batch=2)  # fmt: skip
        runs.append(timed_sweep(spec, os.path.join(tmp, f"ramp{count}.zarr"), 1, cache))
    # wall_s and compile_s are a task's over its points: the first two share one task
    run_s = [np.array(r["point_wall_s"]) - np.array(r["point_compile_s"]) for r in runs]
    extra = (levels[1] - levels[0]) * hold
    per_step = (run_s[1] - run_s[0]) / extra
    return dict(
        runs=runs,
        levels=list(levels),
        hold_steps=hold,
        batch2_member_step_s=float(np.mean(per_step[:2])),
        batch1_member_step_s=float(per_step[2]),
        compile_s=float(2 * runs[0]["point_compile_s"][0]),
        first_task_s=float(2 * runs[0]["point_wall_s"][0]),
    )


def paper_estimate(cost: dict, workers: int = 64) -> dict:
    """Wall time of the paper's Fig. 1(f) on `workers` workers, each ramp as long as its
    whole ramp (an upper bound: a ramp stops one hold after its fold), every worker
    compiling once: one sweep per hold, the holds' sweeps one after the other
    (`sequential_s`) or together on one cluster, the longest first, each task going to
    the first free worker (`wall_s`, as `rodsde.run_sweeps` runs them); with batches of
    `ceil(ramps / workers)` ramps, and with batches of one (`batch1_s`)."""

    def tasks(batched: bool) -> list[list[float]]:
        out = []
        for ramps, levels, hold in PAPER:
            batch = math.ceil(ramps / workers) if batched else 1
            per_step = cost["batch2_member_step_s"] if batch >= 2 else cost["batch1_member_step_s"]
            out.append([batch * levels * hold * per_step] * math.ceil(ramps / batch))
        return out

    def together(sweeps) -> float:
        free = [cost["compile_s"]] * workers
        for duration in sorted((d for sweep in sweeps for d in sweep), reverse=True):
            k = int(np.argmin(free))
            free[k] += duration
        return max(free)

    def one_after_the_other(sweeps) -> float:
        return sum(together([sweep]) for sweep in sweeps)

    batched, single = tasks(True), tasks(False)
    out = [
        dict(ramps=ramps, hold_steps=hold, steps_per_ramp=levels * hold,
             batch=math.ceil(ramps / workers), tasks=len(t), wall_alone_s=together([t]))
        for (ramps, levels, hold), t in zip(PAPER, batched)
    ]  # fmt: skip
    wall = together(batched)
    return dict(
        workers=workers,
        sweeps=out,
        sequential_s=one_after_the_other(batched),
        wall_s=wall,
        wall_h=wall / 3600,
        batch1_s=together(single),
        batch1_h=together(single) / 3600,
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache", help="persistent compilation cache (default: a fresh one)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "sweep.json"))
    p.add_argument(
        "--parts", nargs="+", default=["ramp", "scaling"], choices=["ramp", "scaling", "full"]
    )
    args = p.parse_args(argv)
    previous = {}
    if set(args.parts) != {"ramp", "scaling", "full"} and os.path.exists(args.out):
        with open(args.out) as f:
            previous = json.load(f)  # the part not run is kept
    result = dict(
        previous,
        platform=platform.platform(),
        cpu_count=os.cpu_count(),
        load_before=os.getloadavg(),
        versions=rs.provenance()["versions"],
    )

    def save():
        result["load_after"] = os.getloadavg()
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)

    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or os.path.join(tmp, "jax-cache")
        tick = time.perf_counter()
        if "ramp" in args.parts:
            cost = ramp_cost(tmp, cache)
            result["fig1f_ramp_cost"] = cost
            result["fig1f_paper_estimate"] = paper_estimate(cost)
            result["load_ramp"] = os.getloadavg()
            save()
        if not {"scaling", "full"} & set(args.parts):
            return
        warm = fig1g_spec([1.12], [2.5], t_max=20.0, name="warm-up")
        result["warm_up"] = timed_sweep(warm, os.path.join(tmp, "warm.zarr"), 1, cache)
        result["warm_up"]["note"] = "compiles the integrators into the cache"
        save()
        if "scaling" in args.parts:
            result["scaling"] = scaling(fig1g_spec(OMEGAS, ALPHAS), tmp, "sub", cache)
            result["overhead"] = overhead(result["scaling"]["runs"][0])
            save()
        if "full" in args.parts:
            result["scaling_full"] = scaling(full_spec(), tmp, "full", cache)
            result["overhead_full"] = overhead(result["scaling_full"]["runs"][0])
        result["total_s"] = time.perf_counter() - tick
    save()
    for key, part in (("scaling", "scaling"), ("scaling_full", "full")):
        if part in args.parts:
            s = result[key]
            one, two = s["runs"]
            print(
                f"{part}: 1 worker {one['wall_s']:.0f} s, 2 workers {two['wall_s']:.0f} s, "
                f"efficiency {s['efficiency']:.2f} (points only {s['efficiency_points']:.2f})"
            )
    o = result.get("overhead")
    if o:
        print(f"overhead {o['per_point_s'] * 1e3:.0f} ms per point = {100 * o['fraction']:.2f} %")
    e = result.get("fig1f_paper_estimate")
    if e and "ramp" in args.parts:
        print(
            f"paper Fig. 1(f) on 64 workers ~ {e['wall_h']:.2f} h (the holds one after the "
            f"other {e['sequential_s'] / 3600:.2f} h; in batches of one {e['batch1_h']:.2f} h)"
        )
    print(f"load {result['load_after']}")


if __name__ == "__main__":
    main()
