"""Benchmark: the default `rodsde run` (N = 30, L_p/L = 1e3, omega = 1.2 omega_c, T = 0,
10 tau0), run twice in fresh processes with an empty persistent compilation cache: the
first compiles its programs, the second loads them. Reports each run's wall time, its
first chunk (compilation or loading, tracing, the first tau0), and the Kvaerno5 cost per
step over the other chunks (from the run's own chunk log), beside the LAPACK floor (a
Cholesky of the 93 x 93 Rotne-Prager matrix plus one product) timed in the same run.

    python benchmarks/commands.py [--out benchmarks/commands.json]
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
from engine import lapack_floor_us

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


CHUNK = re.compile(r"^chunk (\d+)/\d+ .*\[(\d+) steps, ([0-9.]+) s")


def one_run(cache: str, out: str) -> dict:
    env = dict(os.environ, RODSDE_COMPILATION_CACHE=cache)
    load = os.getloadavg()[0]
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "rodsde", "run", "--out", out],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - start
    chunks = [CHUNK.match(line) for line in proc.stdout.splitlines()]
    chunks = [(int(m[2]), float(m[3])) for m in chunks if m]
    later_steps = sum(s for s, _ in chunks[1:])
    later_s = sum(w for _, w in chunks[1:])
    return dict(
        wall_s=wall,
        first_chunk_s=chunks[0][1],
        chunk_steps=[s for s, _ in chunks],
        chunk_s=[w for _, w in chunks],
        later_ms_per_step=1e3 * later_s / later_steps,
        load_before=load,
        load_after=os.getloadavg()[0],
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).with_name("commands.json")))
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "jax-cache")
        rod = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(30, 1e3, 1.2))
        mu = np.asarray(rs.rotne_prager(rod.unpack(rs.straight(rod))[0]))
        floor = lapack_floor_us(mu)
        runs = [one_run(cache, os.path.join(tmp, f"run{i}")) for i in range(2)]
        floor_after = lapack_floor_us(mu)
    result = dict(
        command="rodsde run (defaults)",
        cold=runs[0],
        warm=runs[1],
        floor_lapack_us=[floor, floor_after],
        kvaerno5_step_over_floor=[
            1e3 * r["later_ms_per_step"] / min(floor, floor_after) for r in runs
        ],
        cpu_count=os.cpu_count(),
        versions=rs.provenance()["versions"],
    )
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    for name in ("cold", "warm"):
        r = result[name]
        print(
            f"{name}: {r['wall_s']:.1f} s (first chunk {r['first_chunk_s']:.1f} s), "
            f"Kvaerno5 {r['later_ms_per_step']:.1f} ms per step, load {r['load_before']:.2f}"
        )
    print(f"floor {floor:.1f} / {floor_after:.1f} us")


if __name__ == "__main__":
    main()
