"""What every study script shares: its command line, its figure backend, how it runs
its sweeps and its outputs.

Each study writes `<name>.json` (with provenance, `rodsde.save_json`) and `<name>.png` to
its `--out` folder; the runs of a study are sweeps (`rodsde.run_sweep`) stored in
`<out>/<sweep>.zarr` (or in the folder `--store`), continued where they stopped when the
study is run again.
"""

import argparse
import contextlib
import dataclasses
import os
import time
from collections.abc import Callable

import jax

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


OUT = os.path.join("docs", "studies", "data")


@dataclasses.dataclass(frozen=True)
class Execution:
    """Where a study's sweeps run (`rodsde.run_sweep`): `workers` local worker processes
    (default one per core), or the Dask `scheduler` at that address, or with `threads`
    local worker threads of this process (the default of `--quick`); `store`, the folder
    of the sweeps' zarr stores (default the study's `--out`)."""

    workers: int | None = None
    scheduler: str | None = None
    store: str | None = None
    threads: bool = False


def parser(doc: str, paper: bool = False, sweep: bool = False) -> argparse.ArgumentParser:
    """An argument parser described by the first line of `doc`, with `--quick` (the small
    test version), `--out` (the output folder), with `sweep` the sweep's `--workers`,
    `--scheduler`, `--store` and `--threads` (`execution`) and, with `paper`,
    `--paper-protocol`."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small, fast version (tests)")
    p.add_argument("--out", default=OUT, help=f"output folder (default {OUT})")
    if sweep:
        _sweep_options(p)
    if paper:
        p.add_argument(
            "--paper-protocol", action="store_true", help="the paper's 1e7-step holds (long)"
        )
    return p


def _sweep_options(p):
    p.add_argument(
        "--workers", type=int, help="local worker processes (default: one per usable core)"
    )
    p.add_argument("--scheduler", help="address of a running Dask scheduler to use instead")
    p.add_argument("--store", help="folder of the sweeps' zarr stores (default: --out)")
    p.add_argument(
        "--threads", action="store_true", help="workers as threads of this process (--quick)"
    )


def execution(args: argparse.Namespace) -> Execution:
    """The `Execution` the command line asks for."""
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {args.workers}")
    return Execution(args.workers, args.scheduler, args.store, args.threads)


def sweep(spec, out: str, name: str, quick: bool, how: Execution | None = None, **kwargs):
    """Run `spec` (a `rodsde.SweepSpec`) as `how` says into the store `<name>.zarr` in
    `how.store` or `out` and return the dataset (`rodsde.run_sweep`); the quick version
    runs on one worker thread unless `how` names workers or a scheduler. Worker
    processes keep their compiled programs in `rodsde.compilation_cache_dir()`, as the
    `rodsde` commands do. Points that failed are computed again; one that fails again
    raises, naming its error."""
    return sweeps([spec], out, [name], quick, how, **kwargs)[0]


def sweeps(specs, out: str, names, quick: bool, how: Execution | None = None, **kwargs):
    """`sweep` for several specs run together on one cluster (`rodsde.run_sweeps`), the
    first listed scheduled first; returns their datasets."""
    how = how or Execution()
    local = how.workers is None and how.scheduler is None
    threads = how.threads or (quick and local)
    folder = how.store or out
    os.makedirs(folder, exist_ok=True)
    datasets = rs.run_sweeps(
        specs,
        [os.path.join(folder, f"{name}.zarr") for name in names],
        workers=1 if threads and how.workers is None else how.workers,
        scheduler=how.scheduler,
        retry_failed=True,
        processes=not threads,
        compilation_cache=True,  # each worker's rs.compilation_cache_dir()
        progress=_progress,
        **kwargs,
    )
    for name, ds in zip(names, datasets):
        failed = ds.error.values[ds.status.values == 2]
        if len(failed):
            raise RuntimeError(f"{len(failed)} points of {name} failed, the first: {failed[0]}")
    return datasets


def _progress(p):
    print(f"  {p.sweep} [{p.done + p.failed}/{p.total}] {p.labels}: {p.outcome} "
          f"({p.wall_s:.1f} s)", flush=True)  # fmt: skip


def protocol(args: argparse.Namespace) -> str:
    """The preset the command line asks for: "paper", "quick" or "default"."""
    if getattr(args, "paper_protocol", False):
        return "paper"
    return "quick" if args.quick else "default"


def main(doc: str, run: Callable[..., dict], argv=None, sweep: bool = False) -> dict:
    """The command line of a study without options of its own: `run(quick, out)`, with
    `sweep` `run(quick, out, execution(args))`."""
    args = parser(doc, sweep=sweep).parse_args(argv)
    return run(args.quick, args.out, *([execution(args)] if sweep else []))


def pyplot():
    """`matplotlib.pyplot` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def finish(
    out: str,
    name: str,
    result: dict,
    plot: Callable[[dict, str], object] | None = None,
    wall_start: float | None = None,
) -> dict:
    """Add `wall_time_s` (s since `wall_start`, a `time.perf_counter()` reading) if
    missing, write `out/<name>.json` and, with `plot(result, path)`, `out/<name>.png`.
    Returns `result`."""
    if wall_start is not None:
        result.setdefault("wall_time_s", time.perf_counter() - wall_start)
    os.makedirs(out, exist_ok=True)
    rs.save_json(os.path.join(out, f"{name}.json"), result)
    if plot is not None:
        plot(result, os.path.join(out, f"{name}.png"))
    return result


def thin(series: dict, every: int, digits: int = 5) -> dict:
    """Every `every`-th value of each list in `series`, rounded to `digits` significant
    digits (to keep a JSON file small)."""
    return {k: [float(f"{v:.{digits}g}") for v in values[::every]] for k, values in series.items()}


def save(fig, path: str, dpi: int = 130):
    """Write `fig` to `path` and close it."""
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)


@contextlib.contextmanager
def timer(timings: dict, name: str):
    """Record the wall time (s) of the block as `timings[name + "_s"]`."""
    tick = time.perf_counter()
    yield
    timings[f"{name}_s"] = time.perf_counter() - tick
