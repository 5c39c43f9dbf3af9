"""Throughput benchmark of rodsde's thermal integrator.

Case: N = 30 bonds, L_p/L = 1e3, omega/omega_c = 1.2, Rotne-Prager hydrodynamics,
clamped base, k_BT = 1; state y0 = twirling twist profile on a circular arc of bending
angle 0.3 rad; thermal step dt = 0.5 x `rodsde.max_stable_step(rod, y0)` (tau0).

All times are wall-clock seconds from `time.perf_counter`, the best of `--repeats` runs,
with compilation excluded (every jitted function is called once with the same static
arguments before it is timed). Numbers reported:

- `drift_evals_per_s` (1/s): evaluations of `rod.drift(t, y)` per second, inside one
  jitted `lax.fori_loop`, so Python dispatch is excluded. Each iteration feeds
  1e-30 x sum(drift) back into the state, so every output element is live and XLA
  cannot drop any work.
- `diffrax_steps_per_s` (1/s): fixed thermal steps per second of one trajectory through
  `rodsde.solve_thermal` (Diffrax, `GeometricEulerMaruyama`, one save at the end).
- `diffrax_batch_steps_per_s` (1/s): trajectory-steps per second (batch x steps / time)
  of `solve_thermal` under `eqx.filter_vmap` over a batch of keys (64 by default).
- `scan_steps_per_s` (1/s): the same step written as a bare `jax.lax.scan` over
  `GeometricEulerMaruyama.step`, noise dW = sqrt(dt) normal(fold_in(key, k)),
  no Diffrax; one trajectory, same number of steps.
- `diffrax_over_scan` (dimensionless): diffrax time / scan time for the same number of
  steps, i.e. Diffrax's overhead on this step (target <= 1.5). The two are timed
  alternately, so a change of machine load affects both alike.
- `numpy_steps_per_s` (1/s): one Euler-Maruyama step of the same model written in plain
  NumPy (Rotne-Prager matrix, Schur complement for the two clamped beads, Cholesky noise
  factor, Ito drift, stretch/bend/twist forces and torques, geometric twist update), one
  trajectory, noise drawn with NumPy's generator inside the timed loop. Its forces (at
  y0 and at a randomly perturbed, stretched state) and one whole step (same dW) are
  checked against `rod.forces` and `GeometricEulerMaruyama.step` in the same run
  (`numpy_check_relative_errors`, max |difference| / max |reference|); if the forces
  disagree by more than 1e-8, the benchmark uses a jitted `rod.forces` instead and says
  so in the table and in `numpy_forces`.
- `default_run_wall_s` (s): wall time of the default `rodsde run --out DIR --quiet`
  (zero temperature, t_end = 10 tau0) as a subprocess, compilation included; only with
  `--with-default-run` (takes several minutes), otherwise null.

Also recorded: `best_times_s` (s, the timed calls themselves), `first_call_s` (s, the
compiling first calls, compilation plus one run) and `diffrax_batch_calls_per_s`.
Results and machine information (platform, CPU count, load average, package versions,
git commit) go to a JSON file (`--out`, default benchmarks/results.json); a short table
is printed.

Usage: python benchmarks/benchmark.py [--steps 1000] [--batch 64] [--with-default-run]
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from numpy_model import np_forces, numpy_step, NumpyModel

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


N_BONDS = 30
PERSISTENCE = 1e3
OMEGA_RATIO = 1.2
ARC_ANGLE = 0.3  # rad
DT_SAFETY = 0.5
FORCE_TOLERANCE = 1e-8  # relative agreement required of the NumPy forces


# ---------------------------------------------------------------------------------------
# timing helpers


def best_time(fn, repeats: int):
    """Smallest wall time (s) of `repeats` calls of `fn` (which must block until done),
    and the last call's result."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), result


def best_times_interleaved(fns, repeats: int):
    """`best_time` for several functions, called in turn within every repeat."""
    times = [[] for _ in fns]
    results = [None] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            results[i] = fn()
            times[i].append(time.perf_counter() - start)
    return [(min(ts), res) for ts, res in zip(times, results)]


def first_call_time(fn) -> float:
    """Wall time (s) of one call, here the compiling one."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


# ---------------------------------------------------------------------------------------
# JAX benchmarks


@eqx.filter_jit
def drift_loop(rod, y0, t, n_evals: int):
    """`n_evals` dependent drift evaluations in one compiled loop."""

    def body(_, y):
        return y + 1e-30 * jnp.sum(rod.drift(t, y))

    return jax.lax.fori_loop(0, n_evals, body, y0)


@eqx.filter_jit
def diffrax_batch(rod, y0, t0, n_steps: int, dt, keys):
    """`solve_thermal` for every key of `keys` (one trajectory each)."""

    def one(key):
        return rs.solve_thermal(rod, y0, t0, n_steps, dt, key, save_every=n_steps)

    return eqx.filter_vmap(one)(keys)


@eqx.filter_jit
def scan_steps(rod, y0, t0, n_steps: int, dt, key):
    """`n_steps` thermal steps as a bare `lax.scan`; returns the final state."""

    terms = geometric_terms(rod, key, dt)

    def body(y, k):
        ta = t0 + k * dt
        return geometric_step(terms, ta, ta + dt, y), None

    y, _ = jax.lax.scan(body, y0, jnp.arange(n_steps))
    return y


def geometric_terms(rod, key, dt):
    """The terms `solve_thermal` integrates, with noise keyed on the step index."""
    path = rs.StepBrownianPath((rod.noise_size,), key, dt)
    return dfx.MultiTerm(rs.RodDrift(rod), rs.RodNoise(rod, path))


def geometric_step(terms, t0, t1, y):
    """One step of `GeometricEulerMaruyama` on `terms` (the solver's own `step`)."""
    y1, *_ = rs.GeometricEulerMaruyama().step(terms, t0, t1, y, None, None, False)
    return y1


@eqx.filter_jit
def jax_forces(rod, r, theta):
    """Jitted `rod.forces`, the reference for the NumPy forces."""
    return rod.forces(r, theta)


def relative_error(a, b) -> float:
    """max |a - b| / max |b|."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def check_numpy(rod, model, y0, dt, key):
    """Compare the NumPy forces with `rod.forces` (at y0 and at a perturbed, stretched
    state) and one NumPy step with `GeometricEulerMaruyama.step` (same dW). Returns relative
    errors of forces, torques and the step's increment y1 - y0."""
    n3 = 3 * rod.n_beads
    k1, k2, k3 = jr.split(key, 3)
    r0, psi0 = rod.unpack(y0)
    r_pert = r0 + 0.02 * jr.normal(k1, r0.shape)
    r_pert = r_pert.at[:2].set(r0[:2])
    th_pert = psi0 + 0.3 * jr.normal(k2, psi0.shape)
    err_f, err_m = 0.0, 0.0
    for r, th in ((r0, psi0), (r_pert, th_pert)):
        f_ref, m_ref = jax_forces(rod, r, th)
        f_np, m_np = np_forces(model, np.asarray(r), np.asarray(th))
        err_f = max(err_f, relative_error(f_np, f_ref))
        err_m = max(err_m, relative_error(m_np, m_ref))

    t0 = 0.1 * dt
    terms = geometric_terms(rod, k3, jnp.asarray(dt))
    dw = np.asarray(terms.terms[1].contr(t0, t0 + dt))
    y_jax = eqx.filter_jit(geometric_step)(terms, t0, t0 + dt, y0)
    y_np = numpy_step(model, t0, t0 + dt, np.asarray(y0), dw)
    err_step = relative_error(y_np - np.asarray(y0), np.asarray(y_jax) - np.asarray(y0))
    err_step_r = relative_error(y_np[:n3] - y0[:n3], np.asarray(y_jax)[:n3] - y0[:n3])
    return dict(forces=err_f, torques=err_m, step=err_step, step_positions=err_step_r)


# ---------------------------------------------------------------------------------------
# default run


def default_run() -> float:
    """Wall time (s) of `rodsde run --out TMP --quiet` as a subprocess (run once)."""
    exe = Path(sys.executable).with_name("rodsde")
    cmd = [str(exe)] if exe.exists() else [shutil.which("rodsde") or "rodsde"]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([*cmd, "run", "--out", tmp, "--quiet"], check=True)
        return time.perf_counter() - start


# ---------------------------------------------------------------------------------------
# machine information and output


def machine_info() -> dict:
    import diffrax
    import jaxlib

    info = dict(
        platform=platform.platform(),
        machine=platform.machine(),
        processor=platform.processor() or None,
        python=platform.python_version(),
        cpu_count=os.cpu_count(),
        cpus_available=len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        jax=jax.__version__,
        jaxlib=jaxlib.__version__,
        jax_backend=jax.default_backend(),
        jax_devices=[str(d) for d in jax.devices()],
        equinox=eqx.__version__,
        diffrax=diffrax.__version__,
        numpy=np.__version__,
        rodsde=rs.__version__,
        x64=bool(jax.config.jax_enable_x64),
        load_average_1_5_15min=list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    )
    try:
        root = Path(__file__).resolve().parent.parent
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True
        )
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
        )
        if commit.returncode == 0:
            info["git_commit"] = commit.stdout.strip()
            info["git_dirty"] = bool(dirty.stdout.strip())
    except OSError:
        pass
    return info


def print_table(rows):
    """rows: (label, value, unit, note)."""
    cells = [
        (label, "null" if v is None else f"{v:,.4g}", unit, note) for label, v, unit, note in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(3)]
    for label, value, unit, note in cells:
        print(f"{label:<{widths[0]}}  {value:>{widths[1]}}  {unit:<{widths[2]}}  {note}".rstrip())


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description="Throughput benchmark of rodsde's thermal integrator "
        f"(N = {N_BONDS}, L_p/L = {PERSISTENCE:g}, omega/omega_c = {OMEGA_RATIO}).",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=1000,
        help="thermal steps of the single-trajectory Diffrax and lax.scan timings (default 1000)",
    )
    p.add_argument(
        "--batch",
        type=int,
        default=64,
        help="trajectories of the vmapped Diffrax timing (default 64)",
    )
    p.add_argument(
        "--batch-steps",
        type=int,
        default=50,
        help="thermal steps of the vmapped Diffrax timing (default 50)",
    )
    p.add_argument(
        "--drift-evals",
        type=int,
        default=2000,
        help="drift evaluations per timed loop (default 2000)",
    )
    p.add_argument(
        "--numpy-steps", type=int, default=500, help="NumPy steps per timing (default 500)"
    )
    p.add_argument(
        "--repeats", type=int, default=3, help="timed repeats; the best is reported (default 3)"
    )
    p.add_argument(
        "--with-default-run",
        action="store_true",
        help="also time the default `rodsde run` (several minutes)",
    )
    p.add_argument(
        "--out",
        default=str(Path(__file__).resolve().parent / "results.json"),
        help="JSON results file (default benchmarks/results.json)",
    )
    args = p.parse_args(argv)
    for name in ("steps", "batch", "batch_steps", "drift_evals", "numpy_steps", "repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    return args


# ---------------------------------------------------------------------------------------


def main(argv=None) -> int:
    args = parse_args(argv)
    wall_start = time.perf_counter()
    params = rs.ReducedParameters.from_omega_ratio(N_BONDS, PERSISTENCE, OMEGA_RATIO)
    rod = rs.Rod.from_reduced(params, thermal=True)
    y0 = rs.twirling_state(rod, rs.arc(rod, ARC_ANGLE))
    t0 = jnp.asarray(0.0)
    limit = rs.max_stable_step(rod, y0)
    dt = DT_SAFETY * limit
    dt_arr = jnp.asarray(dt)
    key = jr.PRNGKey(0)
    reps = args.repeats
    compile_s = {}
    print(f"dt = {dt:.4g} tau0 (stability limit {limit:.4g} tau0); timing ...", flush=True)

    # 1. drift evaluations in a compiled loop
    def run_drift():
        return drift_loop(rod, y0, t0, args.drift_evals).block_until_ready()

    compile_s["drift_loop"] = first_call_time(run_drift)
    t_drift, _ = best_time(run_drift, reps)

    # 2 and 3. Diffrax and the bare lax.scan, one trajectory each, timed alternately so
    # that their ratio is not skewed by a change of machine load between them.
    def run_diffrax():
        sol = rs.solve_thermal(rod, y0, t0, args.steps, dt_arr, key, save_every=args.steps)
        jax.block_until_ready(sol.ys)
        return sol

    def run_scan():
        return scan_steps(rod, y0, t0, args.steps, dt_arr, key).block_until_ready()

    compile_s["diffrax"] = first_call_time(run_diffrax)
    compile_s["scan"] = first_call_time(run_scan)
    (t_diffrax, sol), (t_scan, y_scan) = best_times_interleaved([run_diffrax, run_scan], reps)
    diffrax_ok = bool(np.all(np.isfinite(np.asarray(sol.ys)))) and int(sol.num_steps) == args.steps
    scan_ok = bool(np.all(np.isfinite(np.asarray(y_scan))))

    # 2b. Diffrax on a vmapped batch of keys
    keys = jr.split(jr.PRNGKey(1), args.batch)

    def run_batch():
        sols = diffrax_batch(rod, y0, t0, args.batch_steps, dt_arr, keys)
        jax.block_until_ready(sols.ys)
        return sols

    compile_s["diffrax_batch"] = first_call_time(run_batch)
    t_batch, sols = best_time(run_batch, reps)
    batch_ok = bool(np.all(np.isfinite(np.asarray(sols.ys))))

    # 4. NumPy, checked against rodsde first
    model = NumpyModel.from_rod(rod)
    errors = check_numpy(rod, model, y0, dt, jr.PRNGKey(2))
    own_forces = errors["forces"] <= FORCE_TOLERANCE and errors["torques"] <= FORCE_TOLERANCE
    if own_forces:
        forces, forces_source = None, "numpy (hand-written, verified against rod.forces)"
    else:

        def forces(r, th):
            f, m = jax_forces(rod, jnp.asarray(r), jnp.asarray(th))
            return np.array(f), np.array(m)

        forces_source = "jitted rod.forces via np.asarray (NumPy forces failed the check)"
        forces(np.asarray(y0[: 3 * rod.n_beads]).reshape(-1, 3), np.asarray(y0[3 * rod.n_beads :]))
    rng = np.random.default_rng(0)
    y0_np = np.asarray(y0)

    def run_numpy():
        y = y0_np
        for k in range(args.numpy_steps):
            dw = np.sqrt(dt) * rng.standard_normal(rod.noise_size)
            y = numpy_step(model, k * dt, (k + 1) * dt, y, dw, forces)
        return y

    run_numpy()  # warm caches
    t_numpy, y_numpy = best_time(run_numpy, reps)
    numpy_ok = bool(np.all(np.isfinite(y_numpy)))

    # 5. the linearly implicit scheme at its automatic step: simulated time per second
    implicit_step = rs.choose_thermal_step(rod, y0, "implicit")
    dt_implicit = jnp.asarray(implicit_step.dt)
    implicit_steps = max(1, args.steps // 10)

    def run_implicit():
        sol = rs.solve_thermal(
            rod,
            y0,
            t0,
            implicit_steps,
            dt_implicit,
            key,
            save_every=implicit_steps,
            solver=rs.LinearlyImplicitEulerMaruyama(),
        )
        jax.block_until_ready(sol.ys)
        return sol

    compile_s["implicit"] = first_call_time(run_implicit)
    t_implicit, sol_implicit = best_time(run_implicit, reps)
    implicit_ok = bool(np.all(np.isfinite(np.asarray(sol_implicit.ys))))
    tau_per_s_explicit = args.steps * dt / t_diffrax
    tau_per_s_implicit = implicit_steps * implicit_step.dt / t_implicit

    # 6. default run
    t_default = default_run() if args.with_default_run else None

    results = dict(
        case=dict(
            n_bonds=N_BONDS,
            persistence_ratio=PERSISTENCE,
            omega_ratio=OMEGA_RATIO,
            initial_state=f"twirling_state(arc({ARC_ANGLE}))",
            thermal=True,
            dt=dt,
            dt_stability_limit=limit,
            state_size=rod.state_size,
            noise_size=rod.noise_size,
        ),
        settings=dict(
            steps=args.steps,
            batch=args.batch,
            batch_steps=args.batch_steps,
            drift_evals=args.drift_evals,
            numpy_steps=args.numpy_steps,
            repeats=args.repeats,
            timing="best of repeats, time.perf_counter, compile excluded",
        ),
        drift_evals_per_s=args.drift_evals / t_drift,
        diffrax_steps_per_s=args.steps / t_diffrax,
        diffrax_batch_steps_per_s=args.batch * args.batch_steps / t_batch,
        diffrax_batch_calls_per_s=1 / t_batch,
        scan_steps_per_s=args.steps / t_scan,
        diffrax_over_scan=t_diffrax / t_scan,
        diffrax_over_scan_target=1.5,
        numpy_steps_per_s=args.numpy_steps / t_numpy,
        implicit=dict(
            dt=implicit_step.dt,
            dt_over_limit=implicit_step.dt_over_limit,
            rule=implicit_step.rule,
            steps_per_s=implicit_steps / t_implicit,
            simulated_tau0_per_s=tau_per_s_implicit,
            explicit_simulated_tau0_per_s=tau_per_s_explicit,
            speedup_simulated_time=tau_per_s_implicit / tau_per_s_explicit,
        ),
        numpy_forces=forces_source,
        numpy_check_relative_errors=errors,
        default_run_wall_s=t_default,
        best_times_s=dict(
            drift=t_drift, diffrax=t_diffrax, diffrax_batch=t_batch, scan=t_scan, numpy=t_numpy
        ),
        first_call_s=compile_s,
        finite_results=dict(
            diffrax=diffrax_ok,
            diffrax_batch=batch_ok,
            scan=scan_ok,
            numpy=numpy_ok,
            implicit=implicit_ok,
        ),
        benchmark_wall_s=time.perf_counter() - wall_start,
        machine=machine_info(),
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")

    ratio = results["diffrax_over_scan"]
    print_table(
        [
            (
                "drift evaluations",
                results["drift_evals_per_s"],
                "1/s",
                f"jitted fori_loop of {args.drift_evals}",
            ),
            (
                "diffrax steps, 1 trajectory",
                results["diffrax_steps_per_s"],
                "1/s",
                f"{args.steps} steps",
            ),
            (
                f"diffrax steps, vmap x{args.batch}",
                results["diffrax_batch_steps_per_s"],
                "1/s",
                f"trajectory-steps; {args.batch_steps} steps per call",
            ),
            (
                "lax.scan steps, 1 trajectory",
                results["scan_steps_per_s"],
                "1/s",
                f"{args.steps} steps",
            ),
            (
                "diffrax / scan time",
                ratio,
                "-",
                "target <= 1.5" + ("" if ratio <= 1.5 else "  (above target)"),
            ),
            (
                "numpy steps",
                results["numpy_steps_per_s"],
                "1/s",
                f"forces: {'numpy' if own_forces else 'jitted rod.forces'}; step rel. err "
                f"{errors['step']:.1e}",
            ),
            (
                "implicit steps, 1 trajectory",
                results["implicit"]["steps_per_s"],
                "1/s",
                f"dt = {implicit_step.dt:.3g} ({implicit_step.dt_over_limit:.0f}x limit)",
            ),
            (
                "simulated time, implicit / explicit",
                results["implicit"]["speedup_simulated_time"],
                "-",
                f"{tau_per_s_implicit:.3g} vs {tau_per_s_explicit:.3g} tau0/s",
            ),
            (
                "default `rodsde run`",
                t_default,
                "s",
                "" if args.with_default_run else "not run (--with-default-run)",
            ),
        ]
    )
    print(
        f"numpy check: forces {errors['forces']:.1e}, torques {errors['torques']:.1e}, "
        f"step {errors['step']:.1e} (relative); wrote {out} "
        f"({results['benchmark_wall_s']:.0f} s)"
    )
    if not all(results["finite_results"].values()):
        print("warning: a benchmarked trajectory became non-finite", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
