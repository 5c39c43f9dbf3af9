"""Thin wrappers over `diffrax.diffeqsolve` for zero-temperature and thermal runs.

Times in tau0 = a^2 / (mu0 k_BT). Every solve takes the rod as a dynamic argument, so a
sweep over omega, L_p/L or the external force reuses one compilation.
"""

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._axial import turn_about_axis
from ._brownian import StepBrownianPath
from ._esdirk import ChordKvaerno5
from ._exported import disk_cached
from ._first_step import FirstStep
from ._jacobian import drift_with_stiff_jacobian
from ._rod import Rod
from ._saves import TimedSaves, wrap_angle
from ._solvers import GeometricEulerMaruyama
from ._stiff_operator import StiffOperator
from ._terms import AbstractStiffTerm, RodDrift, RodNoise, StepTimeDrift, StepTimeNoise


__all__ = [
    "Solution",
    "solve_deterministic",
    "solve_thermal",
    "max_stable_step",
    "spectral_radius",
]


class Solution(eqx.Module):
    """A solved stretch of trajectory.

    - `ts`: save times (tau0), shape `(times,)`.
    - `ys`: states at `ts`, shape `(times, state)`.
    - `result`: a `diffrax.RESULTS` code (success, max_steps reached, ...).
    - `end_azimuth`: azimuth of the free end about the x axis at `ts` (rad), accumulated
      step by step inside the integration, so it does not alias however far apart the
      saves are; starts from `atan2(z, y)` of the initial free end. Its time derivative
      is the crankshaft frequency chi.
    - `num_steps`, `num_accepted_steps`, `num_rejected_steps`: solver statistics.
    - `mean_step`: the mean accepted step (tau0; the fixed step of a thermal solve), to
      start the next chunk with.
    """

    ts: Float[Array, " times"]
    ys: Float[Array, "times state"]
    end_azimuth: Float[Array, " times"]
    result: dfx.RESULTS
    num_steps: Array
    num_accepted_steps: Array
    num_rejected_steps: Array
    mean_step: Float[Array, ""]


def _implicit_drift(t, y, args):
    rod, frame_rotation = args
    return drift_with_stiff_jacobian(t, y, rod, frame_rotation)


class _FrameDrift(AbstractStiffTerm):
    """The zero-temperature drift, args `(rod, frame_rotation)`, seen from a frame
    turning at `frame_rotation` about x (rad/tau0), with control dt; its stiff Jacobian
    is also offered as an operator, for `ChordKvaerno5(linear_solver="gmres")`."""

    def vf(self, t, y, args):
        return _implicit_drift(t, y, args)

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return control * vf

    def stiff_operator(self, t, y, args):
        rod, frame_rotation = args
        return StiffOperator.at(rod, t, y, frame_rotation=frame_rotation)


def _rotate_about_x(rod: Rod, ys, angles):
    """States `ys` (times, state) with the positions turned by `angles` about x."""
    return jax.vmap(lambda y, angle: turn_about_axis(rod, y, angle))(ys, angles)


def _end_azimuth(rod: Rod):
    """Azimuth of the free end, atan2(z, y), as a `SubSaveAt` function."""
    k = 3 * (rod.n_beads - 1)
    return lambda t, y, args: jnp.arctan2(y[k + 2], y[k + 1])


def _solution(sol, mean_step, end_azimuth):
    stats = sol.stats
    return Solution(
        ts=sol.ts,
        ys=sol.ys,
        end_azimuth=end_azimuth,
        result=sol.result,
        num_steps=stats["num_steps"],
        num_accepted_steps=stats["num_accepted_steps"],
        num_rejected_steps=stats["num_rejected_steps"],
        mean_step=mean_step,
    )


def turning_frame_refusal(rod: Rod) -> str | None:
    """Why `rod` cannot be solved in a frame turning about x, or None if it can: its
    dynamics must be invariant under rotations about x, which intrinsic curvature and a
    reference frame tied to the lab (`LabFrame`) break."""
    curved = not isinstance(rod.intrinsic_strain, jax.core.Tracer) and bool(
        np.any(np.asarray(rod.intrinsic_strain)[:2] != 0)
    )
    if curved:
        return (
            "frame_rotation must be 0 for a rod with intrinsic curvature "
            "(intrinsic_strain[:2] != 0): its dynamics is not invariant under "
            "rotations about x."
        )
    if not rod.frame.turns_about_x:
        return (
            f"frame_rotation must be 0 for a rod with {type(rod.frame).__name__}: its "
            "twist angles are not invariant under rotations about x (use TransportFrame)."
        )
    return None


# Largest thermal displacement of a free bead per step, sqrt(2 mu0 k_BT dt) (a), at which
# a kept Jacobian was stable in every sample of `benchmarks/kept_jacobian_stability.py`.
MAX_KEPT_JACOBIAN_DISPLACEMENT = 0.15


def jacobian_interval(rod: Rod, jacobian_every: int | None = None, dt: float | None = None) -> int:
    """Steps the implicit scheme keeps its Jacobian for on `rod`: `jacobian_every`, or 1
    (a Jacobian every step) where it is `None`. More than 1 is refused for a rod whose
    dynamics is not invariant under rotations about x (`LabFrame`, intrinsic curvature;
    see `turning_frame_refusal`), where the kept Jacobian cannot be turned exactly, and,
    for a thermal rod stepped by `dt` (tau0), where a free bead moves by more than
    `MAX_KEPT_JACOBIAN_DISPLACEMENT` a per step: there a Jacobian only a few steps old
    amplifies errors that a fresh one damps (docs/solvers.md)."""
    if jacobian_every is None:
        return 1
    if jacobian_every > 1 and (why := turning_frame_refusal(rod)) is not None:
        raise ValueError(
            f"jacobian_every must be 1 for this rod, got {jacobian_every}: "
            + why.replace("frame_rotation must be 0 for", "it is")
        )
    temperature = float(rod.temperature)
    if jacobian_every > 1 and dt is not None and temperature > 0:
        moved = math.sqrt(2 * temperature * float(dt))
        if moved > MAX_KEPT_JACOBIAN_DISPLACEMENT:
            largest = MAX_KEPT_JACOBIAN_DISPLACEMENT**2 / (2 * temperature)
            raise ValueError(
                f"jacobian_every must be 1 at this step, got {jacobian_every}: a free bead "
                f"moves by {moved:.3g} a per step (dt = {float(dt):.3g} tau0), and a kept "
                f"Jacobian is stable up to {MAX_KEPT_JACOBIAN_DISPLACEMENT:g} a "
                f"(dt <= {largest:.3g} tau0)."
            )
    return jacobian_every


def default_ode_solver(
    rtol: Float[ArrayLike, ""] = 1e-6, atol: Float[ArrayLike, ""] = 1e-6, linear_solver: str = "lu"
) -> dfx.AbstractSolver:
    """`ChordKvaerno5` at the step tolerances `rtol`, `atol`: Kvaerno5's L-stable ESDIRK
    tableau (order 5) with one (cheap, stiff) Jacobian and one LU per step, taken again
    within a step only where the chord iteration converges slowly (`linear_solver`:
    `"lu"`, or `"gmres"` for the matrix-free stage solves of long rods).

    Diffrax's `Kvaerno5` with a Newton root finder (a Jacobian and an LU at every
    iteration, tolerances 1e-2 in f-space) is as accurate; on the default run it takes
    the same steps at twice the cost per step, and on the loose-tolerance Fig. 1(g)
    runs about 0.7x the steps at about the same total cost (`benchmarks/commands.py`,
    `benchmarks/root_finders.py`, `benchmarks/chord_steps.py`); pass
    `solver=dfx.Kvaerno5(root_finder=optx.Newton(rtol=1e-2, atol=1e-2, kappa=1e-2))`
    for it. Diffrax's `VeryChord` (one Jacobian per step, its convergence measured in
    f-space) meets the drift's round-off in bent states and its steps collapse.
    """
    return ChordKvaerno5(rtol=rtol, atol=atol, linear_solver=linear_solver)


def solve_deterministic(
    rod: Rod,
    y0: Float[Array, " state"],
    ts: Float[Array, " times"],
    *,
    rtol: Float[ArrayLike, ""] = 1e-6,
    atol: Float[ArrayLike, ""] = 1e-6,
    dt0: Float[ArrayLike, ""] | None = None,
    max_steps: int = 200_000,
    solver: dfx.AbstractSolver | None = None,
    frame_rotation: Float[ArrayLike, ""] = 0.0,
) -> Solution:
    """Integrate the zero-temperature dynamics from `ts[0]` to `ts[-1]`, saving at `ts`.

    Uses an adaptive implicit solver (`default_ode_solver`) with a PID controller; the
    stiff stretch/twist/bend modes (rates up to ~1e6 for L_p/L = 1e3) cost nothing once
    they have relaxed, so the step follows the slow whirling dynamics. Its stages are
    solved with the cheap stiff Jacobian (`rodsde.stiff_jacobian`), 4-5x faster per
    step than the full one at the same steps.

    **Arguments:**

    - `rod`: the model (its `temperature` is ignored).
    - `y0`: initial state at `ts[0]`.
    - `ts`: save times (tau0), increasing, at least two.
    - `rtol`, `atol`: step tolerances (relative; absolute in a and rad).
    - `dt0`: first step (tau0); chosen automatically if `None`.
    - `max_steps`: limit on steps; reaching it sets `result` rather than raising.
    - `frame_rotation`: integrate in a frame turning at this rate about the x axis
      (rad/tau0), aligned with the lab at `ts[0]`; the saved states are in the lab.
      At the crankshaft frequency chi an overwhirling rod is nearly at rest in that
      frame, and the solver's steps grow by an order of magnitude. Rods without
      intrinsic curvature, with a `TransportFrame`, only (the dynamics must be invariant
      under rotations about x).
    """
    rotation = jnp.asarray(frame_rotation, dtype=float)
    if not isinstance(rotation, jax.core.Tracer):
        if rotation.shape != () or not np.isfinite(float(rotation)):
            raise ValueError(
                f"frame_rotation must be a finite scalar (rad/tau0), got {frame_rotation!r}."
            )
        refusal = turning_frame_refusal(rod)
        if float(rotation) != 0 and refusal is not None:
            raise ValueError(refusal)
    times = jnp.asarray(ts, dtype=float)
    if not isinstance(times, jax.core.Tracer):
        host = np.asarray(times)
        if host.ndim != 1 or host.size < 2 or not np.all(np.isfinite(host)):
            raise ValueError(
                f"ts must be at least two finite save times (tau0), got shape {host.shape}."
            )
        if np.any(np.diff(host) < 0) or host[-1] <= host[0]:
            raise ValueError("ts must be increasing (tau0), with ts[-1] > ts[0].")
    if dt0 is not None:
        dt0 = jnp.asarray(dt0, dtype=float)
        if not isinstance(dt0, jax.core.Tracer):
            if dt0.shape != () or not (np.isfinite(float(dt0)) and float(dt0) > 0):
                raise ValueError(f"dt0 must be a finite scalar > 0 (tau0), got {dt0!r}.")
    tolerances = []
    for name, given in (("rtol", rtol), ("atol", atol)):
        value = jnp.asarray(given, dtype=float)
        if not isinstance(value, jax.core.Tracer):
            if value.shape != () or not (np.isfinite(float(value)) and float(value) > 0):
                raise ValueError(f"{name} must be a finite scalar > 0, got {given!r}.")
        tolerances.append(value)
    # Numbers become arrays, so that new values (tolerances included) reuse the
    # compiled solve.
    return _solve_deterministic_cached(
        rod,
        jnp.asarray(y0, dtype=float),
        times,
        *tolerances,
        dt0,
        max_steps,
        solver,
        rotation,
    )


@eqx.filter_jit
def _solve_deterministic(rod, y0, ts, rtol, atol, dt0, max_steps, solver, frame_rotation):
    azimuth = _end_azimuth(rod)
    solver = default_ode_solver(rtol, atol) if solver is None else solver
    controller = dfx.PIDController(rtol=rtol, atol=atol, pcoeff=0.3, icoeff=0.4)
    # Saves and the first step are held by the solver and the controller, not given to
    # `diffeqsolve`: it checks those at run time, in host callbacks that keep the
    # program out of the persistent compilation cache.
    sol = dfx.diffeqsolve(
        _FrameDrift(),
        TimedSaves(solver, ts, lambda y: azimuth(None, y, None)),
        t0=ts[0],
        t1=ts[-1],
        dt0=None,
        y0=y0,
        args=(rod, frame_rotation),
        saveat=dfx.SaveAt(t1=True, solver_state=True),
        stepsize_controller=controller if dt0 is None else FirstStep(controller, dt0),
        max_steps=max_steps,
        throw=False,
    )
    saved = sol.solver_state[1]
    # diffrax does not report the final step size; estimate it from the step count.
    span = ts[-1] - ts[0]
    mean_step = span / jnp.maximum(sol.stats["num_accepted_steps"], 1)
    # The solver's states are in the turning frame: the end azimuth is accumulated there,
    # where it changes slowly; then the frame's own turn is added.
    reached = jnp.arange(ts.shape[0]) < saved.index
    save_ts = jnp.where(reached, ts, jnp.inf)
    turn = frame_rotation * (ts - ts[0])
    end_azimuth = saved.angle + turn
    ys = _rotate_about_x(rod, saved.ys, turn)
    sol = eqx.tree_at(lambda s: (s.ts, s.ys), sol, (save_ts, ys))
    return _solution(sol, mean_step, end_azimuth)


def _solution_structure(*args, **kwargs):
    """The tree structure of a `Solution`, without tracing a solve."""
    one, zero = jnp.zeros(1), jnp.zeros(())
    dummy = Solution(one, one[None], one, dfx.RESULTS.successful, zero, zero, zero, zero)
    return jax.tree.structure(dummy)


# A later process loads the solve's program instead of tracing it again (where a folder
# for it is enabled, as the command line and the sweep workers do).
_solve_deterministic_cached = disk_cached(_solve_deterministic, _solution_structure)


def solve_thermal(
    rod: Rod,
    y0: Float[ArrayLike, " state"],
    t0: Float[ArrayLike, ""],
    n_steps: int,
    dt: Float[ArrayLike, ""],
    key: PRNGKeyArray | None,
    *,
    save_every: int = 1,
    solver: dfx.AbstractSolver | None = None,
    path: dfx.AbstractBrownianPath | None = None,
) -> Solution:
    """`n_steps` fixed steps of size `dt` from `t0`, saving every `save_every` steps.

    The terms are `MultiTerm(RodDrift(rod), RodNoise(rod, path))`. By default the path
    is `StepBrownianPath((rod.noise_size,), key, dt)`: the noise of step k (counted
    from t = 0) depends only on `key` and k, so consecutive calls continue the same
    realisation. A `path` given (a Brownian motion of shape `(rod.noise_size,)`, e.g.
    a `diffrax.VirtualBrownianTree` covering the run) is used instead, and `key` is
    ignored. `n_steps` and `save_every` are static; `n_steps` must be a multiple of
    `save_every`.
    """
    # Arrays, not numbers: a new t0 or dt reuses the compiled solve.
    y0, t0, dt = (jnp.asarray(x, dtype=float) for x in (y0, t0, dt))
    return _solve_thermal_cached(
        rod, y0, t0, n_steps, dt, key, save_every=save_every, solver=solver, path=path
    )


@eqx.filter_jit
def _solve_thermal(rod, y0, t0, n_steps, dt, key, *, save_every, solver, path):
    if n_steps % save_every != 0:
        raise ValueError(f"n_steps ({n_steps}) must be a multiple of save_every ({save_every}).")
    solver = GeometricEulerMaruyama() if solver is None else solver
    if path is None:
        if key is None:
            raise ValueError("solve_thermal needs a key, or a Brownian path.")
        path = StepBrownianPath((rod.noise_size,), key, dt)
    t0, dt = jnp.asarray(t0, dtype=float), jnp.asarray(dt, dtype=float)
    # Solved in units of the step (t = t0 + dt s, s = 0 ... n_steps): concrete times
    # leave Diffrax no run-time checks to insert, so the program is cacheable on disk.
    terms = dfx.MultiTerm(
        StepTimeDrift(RodDrift(rod), t0, dt), StepTimeNoise(RodNoise(rod, path), t0, dt)
    )
    azimuth = _end_azimuth(rod)
    sol = dfx.diffeqsolve(
        terms,
        solver,
        t0=0.0,
        t1=float(n_steps),
        dt0=1.0,
        y0=y0,
        saveat=dfx.SaveAt(
            subs=[dfx.SubSaveAt(steps=save_every), dfx.SubSaveAt(steps=True, fn=azimuth)]
        ),
        stepsize_controller=dfx.ConstantStepSize(),
        adjoint=dfx.DirectAdjoint(),
        max_steps=n_steps,
        throw=False,
    )
    n_save = n_steps // save_every
    (save_ts, _), (save_ys, step_az) = sol.ts, sol.ys
    # Every step's increment of the end azimuth is small (the thermal displacement is a
    # fraction of a bond), so the accumulated angle keeps every turn the end made.
    az0 = azimuth(None, y0, None)
    previous = jnp.concatenate([az0[None], step_az[:-1]])
    unwrapped = az0 + jnp.cumsum(wrap_angle(step_az - previous))
    end_azimuth = unwrapped[save_every - 1 :: save_every][:n_save]
    save_ts = t0 + dt * save_ts[:n_save]
    sol = eqx.tree_at(lambda s: (s.ts, s.ys), sol, (save_ts, save_ys[:n_save]))
    return _solution(sol, dt, end_azimuth)


_solve_thermal_cached = disk_cached(_solve_thermal, _solution_structure)


@eqx.filter_jit
def spectral_radius(rod: Rod, y: Float[Array, " state"], iterations: int = 200) -> Float[Array, ""]:
    """Spectral radius of the drift Jacobian at `y` (1/tau0), by power iteration.

    This is the rate of the fastest (stretch/twist/bend) mode that an explicit scheme
    must resolve."""
    _, jvp = jax.linearize(lambda z: rod.drift(0.0, z), y)
    v = jax.random.normal(jax.random.PRNGKey(0), y.shape)

    def body(_, carry):
        v, _ = carry
        w = jvp(v)
        norm = jnp.linalg.norm(w)
        return w / norm, norm

    _, rate = jax.lax.fori_loop(0, iterations, body, (v / jnp.linalg.norm(v), 0.0))
    return rate


def max_stable_step(rod: Rod, y: Float[Array, " state"]) -> float:
    """Largest step (tau0) that explicit Euler-Maruyama can take stably at `y`:
    2 / (spectral radius of the drift Jacobian), since the stiff modes are real and
    decaying and Euler is stable for |1 + lambda dt| <= 1."""
    return float(2.0 / spectral_radius(rod, y))
