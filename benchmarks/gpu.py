"""Batched thermal throughput on an accelerator (or the CPU): trajectory-steps per second.

Case: a clamped Rotne-Prager chain, L_p/L = 1e3, omega/omega_c = 1.2, k_BT = 1, from a
0.3 rad arc, explicit steps (`GeometricEulerMaruyama`) at half the stability limit via
`rodsde.solve_thermal`, vmapped over keys. For each N in `--sizes` (default 30, 300),
noise method in `--noise` (default cholesky and lanczos), batch in `--batches` (default
1, 64, 1024) and precision in `--dtypes` (default float64, float32), the best of
`--repeats` solves of `--steps` steps, compilation excluded, as trajectory-steps/s.

float32 runs in its own process, with `jax_enable_x64` off and `Rod(precision="float32")`.
Whether it is safe is measured, not assumed: the deterministic part of the same
`--steps` steps (k_BT = 0, one trajectory) in float32 and float64; `float32_drift_error`
is the largest difference of the end positions over the largest displacement (float32
and float64 draw different normals from one key, so the noisy runs do not compare).
float32 positions resolve the bond lengths only to ~1e-7 N a, which the stiff stretching
spring turns into velocity errors growing as N^2 (`tests/test_precision.py`), so float32
is unsafe for long rods whatever its speed.

Batch 1 runs one trajectory without vmap. Sizes whose dense matrices exceed the device
memory for a batch are skipped with the reason. Writes `--out` (default
`benchmarks/gpu.json`) with the device named.

    python benchmarks/gpu.py               # on a GPU: pip install "rodsde[cuda]" first
    python benchmarks/gpu.py --quick       # a minute on a CPU: N = 6, batches 1 and 8
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


PERSISTENCE, OMEGA_RATIO, ARC = 1e3, 1.2, 0.3


def _worker(args):
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import jax.random as jr
    import numpy as np

    import rodsde as rs

    jax.config.update("jax_enable_x64", args.dtype == "float64")  # before any array is made
    device = jax.devices()[0]
    rows = []
    for n_bonds in args.sizes:
        params = rs.ReducedParameters.from_omega_ratio(n_bonds, PERSISTENCE, OMEGA_RATIO)
        base_rod = rs.Rod.from_reduced(params, thermal=True, precision=args.dtype)
        y0 = rs.arc(base_rod, ARC)
        dt = 0.5 * rs.max_stable_step(base_rod, y0)
        if args.ends:
            # The deterministic part of the same steps (k_BT = 0): float32 and float64
            # draw different normals from one key, so only this part compares.
            cold = eqx.tree_at(lambda r: r.temperature, base_rod, jnp.asarray(0.0))
            sol = rs.solve_thermal(
                cold, y0, jnp.asarray(0.0), args.steps, jnp.asarray(dt), jr.PRNGKey(0),
                save_every=args.steps,
            )  # fmt: skip
            np.save(f"{args.ends}_{n_bonds}_drift.npy", np.stack([y0, sol.ys[-1]]))
        for noise_name in args.noise:
            noise = rs.CholeskyNoise() if noise_name == "cholesky" else rs.LanczosNoise()
            rod = eqx.tree_at(lambda r: r.noise, base_rod, noise)
            for batch in args.batches:
                row = dict(n_bonds=n_bonds, noise=noise_name, batch=batch, dt=dt)
                keys = jr.split(jr.PRNGKey(1), batch)
                n = args.steps

                @eqx.filter_jit
                def solve(keys, rod=rod, n=n, batch=batch):
                    def one(key):
                        sol = rs.solve_thermal(
                            rod, y0, jnp.asarray(0.0), n, jnp.asarray(dt), key, save_every=n
                        )
                        return sol.ys[-1]

                    return one(keys[0])[None] if batch == 1 else jax.vmap(one)(keys)

                try:
                    start = time.perf_counter()
                    ends = solve(keys).block_until_ready()
                    row["first_call_s"] = time.perf_counter() - start
                    times = []
                    for _ in range(args.repeats):
                        start = time.perf_counter()
                        solve(keys).block_until_ready()
                        times.append(time.perf_counter() - start)
                except Exception as err:  # out of device memory, mostly
                    row["skipped"] = f"{type(err).__name__}: {str(err).splitlines()[0][:200]}"
                    rows.append(row)
                    print(json.dumps(row), file=sys.stderr, flush=True)
                    continue
                row["trajectory_steps_per_s"] = batch * n / min(times)
                row["finite"] = bool(np.all(np.isfinite(np.asarray(ends))))
                row["state_dtype"] = str(ends.dtype)
                rows.append(row)
                if args.ends:
                    np.save(f"{args.ends}_{n_bonds}_{noise_name}_{batch}.npy", np.asarray(ends))
                print(json.dumps(row), file=sys.stderr, flush=True)
    return dict(
        dtype=args.dtype,
        platform=device.platform,
        device=getattr(device, "device_kind", str(device)),
        device_count=jax.device_count(),
        rows=rows,
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 300])
    p.add_argument("--noise", nargs="+", default=["cholesky", "lanczos"])
    p.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024])
    p.add_argument("--dtypes", nargs="+", default=["float64", "float32"])
    p.add_argument("--steps", type=int, default=200, help="steps per timed solve")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="N = 6, batches 1 and 8, 20 steps")
    p.add_argument("--out", default=str(Path(__file__).with_name("gpu.json")))
    p.add_argument("--dtype", help=argparse.SUPPRESS)  # worker process
    p.add_argument("--ends", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.dtype is not None:
        print(json.dumps(_worker(args)))
        return
    if args.quick:
        args.sizes, args.batches, args.steps, args.repeats = [6], [1, 8], 20, 2
    import tempfile

    import numpy as np

    load_start = os.getloadavg()
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for dtype in args.dtypes:
            cmd = [sys.executable, __file__, "--dtype", dtype, "--ends", f"{tmp}/{dtype}"]
            cmd += ["--sizes", *map(str, args.sizes), "--noise", *args.noise]
            cmd += ["--batches", *map(str, args.batches)]
            cmd += ["--steps", str(args.steps), "--repeats", str(args.repeats)]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            sys.stderr.write(proc.stderr)
            if proc.returncode != 0:
                raise SystemExit(f"the {dtype} run failed (exit {proc.returncode}).")
            runs[dtype] = json.loads(proc.stdout.strip().splitlines()[-1])
        # float32 against float64 on the deterministic displacement of the same steps
        if "float32" in runs and "float64" in runs:
            for row in runs["float32"]["rows"]:
                tag = f"{row['n_bonds']}_drift.npy"
                a, b = Path(f"{tmp}/float32_{tag}"), Path(f"{tmp}/float64_{tag}")
                if a.exists() and b.exists():
                    (_, end32), (start64, end64) = np.load(a), np.load(b)
                    n3 = 3 * (row["n_bonds"] + 1)
                    moved = np.max(np.abs(end64[:n3] - start64[:n3]))
                    err = np.max(np.abs(end32[:n3].astype(float) - end64[:n3]))
                    row["float32_drift_error"] = float(err / moved)
    import rodsde as rs

    device = runs[args.dtypes[0]]
    rs.save_json(
        args.out,
        dict(
            case=dict(
                persistence_ratio=PERSISTENCE,
                omega_ratio=OMEGA_RATIO,
                arc=ARC,
                base="clamped",
                solver="GeometricEulerMaruyama",
                dt="0.5 x rodsde.max_stable_step",
                steps=args.steps,
                quick=args.quick,
            ),
            platform=device["platform"],
            device=device["device"],
            clock="wall time (perf_counter), best of repeats, compilation excluded",
            runs=runs,
            load_average_start=load_start,
            load_average_end=os.getloadavg(),
            cpu_count=os.cpu_count(),
        ),
    )
    for dtype, run in runs.items():
        for row in run["rows"]:
            rate = row.get("trajectory_steps_per_s")
            shown = f"{rate:12.0f} trajectory-steps/s" if rate else row.get("skipped")
            extra = (
                f", float32 error {row['float32_drift_error']:.2g} of the displacement"
                if "float32_drift_error" in row
                else ""
            )
            print(
                f"{run['device']} {dtype} N = {row['n_bonds']:4d} {row['noise']:8s} "
                f"batch {row['batch']:5d}: {shown}{extra}"
            )


if __name__ == "__main__":
    main()
