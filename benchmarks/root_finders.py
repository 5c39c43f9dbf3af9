"""Benchmark: the root finder of Kvaerno5's implicit stages on Fig. 1(g) runs.

Four points of the Fig. 1(g) grid (N = 30, L_p/L = 1e3; omega / omega_c of eq. 6 and
the initial arc alpha as in the study) are followed to their final state with
`rodsde.follow` (chunks of 5 / chi_c, rtol = atol = 1e-5, the frame turning once bent),
once with each root finder, one finder after the other in one process:

- `chord`: `optimistix.Chord`, the Jacobian once per stage;
- `newton`: `optimistix.Newton`, the Jacobian at every iteration (the default);
- `verychord`: Diffrax's `VeryChord`, one Jacobian per step;
- `step-chord`: `rodsde.ChordKvaerno5`, the same tableau with one Jacobian per step and
  its chord iteration measured in y-space against the step's error scale.

The first three at the same loose tolerances (1e-2 of the error scale), all with the
cheap stiff Jacobian. Reported per point: the outcome, solver steps, wall seconds after the first
chunk (which compiles), and the load average before and after each finder.

    python benchmarks/root_finders.py [--finders chord,newton,verychord,step-chord]
"""

import argparse
import json
import os
import time
from pathlib import Path

import diffrax as dfx
import jax
import optimistix as optx

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


ROOT = Path(__file__).resolve().parent.parent
POINTS = [(1.0, 1.5), (0.95, 0.4), (1.04, 0.25), (0.90, 2.5)]  # (omega / omega_c, alpha)
TOLERANCES = dict(rtol=1e-2, atol=1e-2, kappa=1e-2)
STEP = dict(rtol=1e-5, atol=1e-5)
SOLVERS = {
    "chord": lambda: dfx.Kvaerno5(root_finder=optx.Chord(**TOLERANCES)),
    "newton": lambda: dfx.Kvaerno5(root_finder=optx.Newton(**TOLERANCES)),
    "verychord": lambda: dfx.Kvaerno5(root_finder=dfx.VeryChord(**TOLERANCES)),
    "step-chord": lambda: rs.ChordKvaerno5(**STEP),
}


def run_point(solver, n, persistence, ratio, alpha, chi_c):
    params = rs.ReducedParameters.from_omega_ratio(n, persistence, ratio)
    rod = rs.Rod.from_reduced(params)
    y0 = rs.twirling_state(rod, rs.arc(rod, alpha))
    stop = rs.StopRule(straightened=0.01, folded_chunks=2)
    start = time.perf_counter()
    steps, first = 0, None
    for chunk in rs.follow(
        rod, y0, duration=400 / chi_c, chunk_time=5 / chi_c, stop=stop, **STEP,
        solver=solver,
    ):  # fmt: skip
        steps += chunk.num_steps
        if first is None:
            first = time.perf_counter() - start
    wall = time.perf_counter() - start
    return dict(
        omega_ratio=ratio, alpha=alpha, outcome=chunk.stop, steps=steps, first_chunk_s=first,
        after_first_chunk_s=wall - first,
    )  # fmt: skip


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--finders", default="chord,newton,verychord,step-chord")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "root_finders.json"))
    args = parser.parse_args(argv)
    n, persistence = 30, 1e3
    critical = rs.critical_frequency(
        rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(n, persistence, 1.0))
    )
    result = dict(n_bonds=n, persistence_ratio=persistence, chi_c=critical.chi_c, finders={})
    for name in args.finders.split(","):
        solver = SOLVERS[name]()
        load = os.getloadavg()
        points = [run_point(solver, n, persistence, r, a, critical.chi_c) for r, a in POINTS]
        result["finders"][name] = dict(
            points=points,
            steps=sum(p["steps"] for p in points),
            after_first_chunk_s=sum(p["after_first_chunk_s"] for p in points),
            load_average_1_5_15min=dict(before=list(load), after=list(os.getloadavg())),
        )
        print(name, json.dumps(result["finders"][name]), flush=True)
    rs.save_json(args.out, result)


if __name__ == "__main__":
    main()
