"""Benchmark: XLA:CPU compiler settings, cold commands end to end.

Each command runs in a fresh process with an empty compilation cache, so it compiles
everything it runs, with each of the settings in turn, alternating from one repeat to
the next so that a drift of the machine's speed falls on all alike:

- `default`: XLA's defaults;
- `level1`: `--xla_backend_optimization_level=1` (LLVM's level 1 instead of 2);
- `tests`: the test suite's settings, level 1 and `--xla_cpu_use_fusion_emitters=false`.

Reported per command and setting: the wall seconds of each repeat, the load average
before and after it, and each setting's mean over `default`'s.

    python benchmarks/compile_level.py [--repeats 2] [--skip-run] [--settings default,tests]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
LEVELS = {
    "default": "",
    "level1": "--xla_backend_optimization_level=1",
    "tests": "--xla_backend_optimization_level=1 --xla_cpu_use_fusion_emitters=false",
}


def commands(out: str, skip_run: bool) -> dict[str, list[str]]:
    cmds = {
        "critical": ["critical", "--bonds", "30", "--json"],
        "thermal_run": ["run", "--thermal", "--t-end", "2", "--out", f"{out}/thermal", "--quiet"],
    }
    if not skip_run:
        cmds["default_run"] = ["run", "--out", f"{out}/run", "--quiet"]
    return cmds


def timed(args: list[str], flags: str) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = flags
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env["RODSDE_COMPILATION_CACHE"] = cache
        args = [a.replace("{out}", out) for a in args]
        load = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "rodsde", *args], env=env, capture_output=True, text=True
        )
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{args} failed: {proc.stderr.strip()[-500:]}")
    return dict(wall_s=wall, load_before=load, load_after=os.getloadavg()[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--skip-run", action="store_true", help="leave out the default run")
    parser.add_argument("--settings", default=",".join(LEVELS), help="which, comma-separated")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "compile_level.json"))
    args = parser.parse_args(argv)
    settings = args.settings.split(",")
    if "default" not in settings or not set(settings) <= set(LEVELS):
        parser.error(f"--settings must include default and be among {', '.join(LEVELS)}")
    results = {}
    for name, cmd in commands("{out}", args.skip_run).items():
        results[name] = {"command": "rodsde " + " ".join(cmd), **{k: [] for k in settings}}
        for repeat in range(args.repeats):
            order = settings if repeat % 2 == 0 else settings[::-1]
            for level in order:
                r = timed(cmd, LEVELS[level])
                results[name][level].append(r)
                print(f"{name:12s} {level:8s} {r['wall_s']:7.1f} s  load {r['load_before']:.1f}")
        mean = {k: sum(r["wall_s"] for r in results[name][k]) / args.repeats for k in settings}
        for k in settings[1:]:
            results[name][f"{k}_over_default"] = mean[k] / mean["default"]
            print(f"{name:12s} {k} / default = {mean[k] / mean['default']:.2f}")
    results["cpu_count"] = os.cpu_count()
    results["date"] = time.strftime("%Y-%m-%d %H:%M")
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
