"""Relative equilibria: steady whirling states as fixed points in a rotating frame.

The dynamics of a rod without intrinsic curvature is equivariant under rotations about
the x axis: turning the positions by an angle phi about x (the co-rotating twist angles
psi unchanged) turns the drift by phi. With the transport reference frame, whose first
normal is transported from a fixed y^ along the fixed base bond x^, the reference
normals turn with the rod and every psi_k is unchanged by the turn; so a state that
whirls rigidly at the crankshaft frequency chi is, in these variables, a fixed point of

    F(y, chi) = f(y) - chi G y = 0,    G y = x^ cross r (on the positions, 0 on psi),

the drift seen from a frame turning at chi (`solve_deterministic(frame_rotation=chi)`).
No coordinate grows in time there: psi_k = theta_k - omega t is constant for every bond
(the material frames all spin at omega in the lab), and the driven psi_1 is fixed by
the clamp. The circle of turned copies of a solution is removed by the phase condition
z_end = 0 (the free end in the x-y plane, y_end > 0), and chi is the extra unknown. A
base that slides along x (`base="axial"`) adds the translation symmetry: the frame also
moves at the propulsion velocity V_par, an unknown fixed by x_base = 0.

The stability of a relative equilibrium is the spectrum of dF/dy on the free
coordinates, less the zero eigenvalue of each symmetry (eigenvector G y, resp. the
uniform shift along x); its real parts are the Floquet exponents of the whirling orbit.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._branch_parameters import AbstractParameter, DriveFrequency
from ._frames import TransportFrame
from ._rod import Rod
from ._solve import solve_deterministic
from ._validate import is_number


__all__ = ["RelativeEquilibrium", "relative_equilibrium", "co_rotating_spectrum"]


def _check_rod(rod: Rod):
    if rod.base not in ("clamped", "axial"):
        raise ValueError(
            f"base must be 'clamped' or 'axial' for steady states, got {rod.base!r} (a free "
            "base adds rigid-body modes)."
        )
    if not isinstance(rod.frame, TransportFrame):
        raise ValueError(
            "frame must be TransportFrame(): only its twist angles are unchanged by a "
            "rotation about x, which makes a whirling state a fixed point."
        )
    if np.any(np.asarray(rod.intrinsic_strain)[:2] != 0):
        raise ValueError(
            "intrinsic_strain[:2] must be 0: a rod with intrinsic curvature is not "
            "symmetric under rotations about x."
        )


@eqx.filter_jit
def _linearise(rod: Rod, parameter: AbstractParameter, y, idx, p):
    """Lab-frame drift on the free coordinates `idx` at state `y` and parameter `p`,
    its Jacobian in those coordinates and its derivative in `p`."""

    def drift(z, value):
        return parameter.set(rod, value).drift(0.0, y.at[idx].set(z))[idx]

    z = y[idx]
    out = drift(z, p)
    jac, dp = jax.jacfwd(drift, argnums=(0, 1))(z, p)
    return out, jac, dp


class _Problem:
    """The steady-state equations of one rod in one parameter, on the host.

    Unknowns u = (z, [chi], [V], p): z the free coordinates (free positions, psi_2 ...
    psi_N), chi the frame's rotation rate (if `rotating`), V its velocity along x (if
    the base slides), p the parameter. Equations: F(z) = 0 on the free coordinates, then
    the phase conditions (z_end = 0; x_base = 0)."""

    def __init__(self, rod: Rod, parameter: AbstractParameter, rotating: bool):
        _check_rod(rod)
        self.rod, self.parameter, self.rotating = rod, parameter, rotating
        self.sliding = rod.base == "axial"
        self.idx = rod.layout.free_state
        where = {int(k): i for i, k in enumerate(self.idx)}
        n = self.n = len(self.idx)
        # G on the free coordinates: (x, y, z) -> (0, -z, y) for every bead whose y, z
        # are free (the held ones sit on the axis).
        self.gen = np.zeros((n, n))
        for bead in range(rod.n_beads):
            iy, iz = 3 * bead + 1, 3 * bead + 2
            if iy in where and iz in where:
                self.gen[where[iy], where[iz]] = -1.0
                self.gen[where[iz], where[iy]] = 1.0
        self.shift = np.zeros(n)  # uniform translation along x
        if self.sliding:
            self.shift[[where[3 * b] for b in range(rod.n_beads)]] = 1.0
        self.z_end = where[3 * rod.n_beads - 1]
        self.y_end = where[3 * rod.n_beads - 2]
        self.x_base = where.get(0)
        self.n_frame = int(rotating) + int(self.sliding)
        self.size = n + self.n_frame + 1
        self.calls = 0
        p0 = abs(float(parameter.value(rod)))
        # Frequency scale of chi and V: the drive.
        self.rate = max(abs(float(rod.drive(0.0))), 1e-12)
        self.p_scale = max(p0, 1e-12)

    # ---- packing ------------------------------------------------------------------

    def pack(self, y, chi, velocity, p) -> np.ndarray:
        frame = ([chi] if self.rotating else []) + ([velocity] if self.sliding else [])
        return np.concatenate([np.asarray(y)[self.idx], frame, [p]])

    def split(self, u):
        z, rest = u[: self.n], list(u[self.n :])
        chi = rest.pop(0) if self.rotating else 0.0
        velocity = rest.pop(0) if self.sliding else 0.0
        return z, chi, velocity, rest[0]

    def state(self, u, template) -> np.ndarray:
        y = np.array(template, dtype=float)
        y[self.idx] = u[: self.n]
        return y

    def rod_at(self, p) -> Rod:
        return self.parameter.set(self.rod, jnp.asarray(p, dtype=float))

    # ---- equations ----------------------------------------------------------------

    def equations(self, u, template):
        """H(u) (n + frame rows) and its Jacobian dH/du (rows x (n + frame + 1)); also
        the co-moving Jacobian dF/dz."""
        z, chi, velocity, p = self.split(u)
        y = self.state(u, template)
        self.calls += 1
        out, jac, dp = (
            np.asarray(a)
            for a in _linearise(
                self.rod, self.parameter, jnp.asarray(y), self.idx, jnp.asarray(p, dtype=float)
            )
        )
        jac_frame = jac - chi * self.gen
        columns = [jac_frame]
        residual = out - chi * (self.gen @ z) - velocity * self.shift
        if self.rotating:
            columns.append(-(self.gen @ z)[:, None])
        if self.sliding:
            columns.append(-self.shift[:, None])
        columns.append(dp[:, None])
        rows = [np.concatenate(columns, axis=1)]
        values = [residual]
        if self.rotating:
            row = np.zeros((1, self.size))
            row[0, self.z_end] = 1.0
            rows.append(row)
            values.append([z[self.z_end]])
        if self.sliding:
            row = np.zeros((1, self.size))
            row[0, self.x_base] = 1.0
            rows.append(row)
            values.append([z[self.x_base]])
        return np.concatenate(values), np.concatenate(rows), jac_frame

    def spectrum(self, u, jac_frame) -> np.ndarray:
        """Eigenvalues of dF/dz less one per symmetry, by decreasing real part.

        Each symmetry mode g (G z for the rotation, the uniform shift for a sliding
        base) is an exact null vector of dF/dz. Brauer's deflation J - sigma g e^T / g_e
        moves its zero to -sigma and leaves every other eigenvalue where it is, so the
        symmetry zero is told apart from an eigenvalue that crosses zero at a fold."""
        z = u[: self.n]
        jac = np.array(jac_frame)
        sigma = 3.0 * float(np.max(np.sum(np.abs(jac), axis=1))) + 1.0
        moved = 0
        if self.rotating and abs(z[self.y_end]) > 0:
            # (G z) at z_end is y_end
            jac -= sigma * np.outer(self.gen @ z, np.eye(self.n)[self.z_end]) / z[self.y_end]
            moved += 1
        if self.sliding:
            jac -= sigma * np.outer(self.shift, np.eye(self.n)[self.x_base])
            moved += 1
        ev = np.linalg.eigvals(jac)
        if moved:
            ev = np.delete(ev, np.argsort(np.abs(ev + sigma))[:moved])
        return ev[np.argsort(-ev.real)]

    def canonical(self, u, template):
        """The same state turned about x so that the free end lies in the x-y plane with
        y_end >= 0 (an exact symmetry; nothing else changes)."""
        if not self.rotating:
            return u
        rod = self.rod
        y = self.state(u, template)
        r = y[: 3 * rod.n_beads].reshape(-1, 3)
        phi = -np.arctan2(r[-1, 2], r[-1, 1])
        c, s = np.cos(phi), np.sin(phi)
        r = np.stack([r[:, 0], c * r[:, 1] - s * r[:, 2], s * r[:, 1] + c * r[:, 2]], -1)
        y[: 3 * rod.n_beads] = r.ravel()
        out = u.copy()
        out[: self.n] = y[self.idx]
        return out


def newton(problem: _Problem, u0, template, extra, *, tol=1e-10, max_iterations=12):
    """Newton's method on H(u) = 0 completed by `extra(u) -> (value, row)` (one more
    equation, e.g. a fixed parameter or the arclength condition).

    Returns (u, converged, iterations, (dH/du, dF/dz)). Converged when the step falls
    below `tol` relative to the size of each unknown (`scales`). The Jacobians returned
    are those of the last iteration, a step of relative size < `tol` before `u`: close
    enough for the tangent and the spectrum, and one evaluation cheaper."""
    u = np.array(u0, dtype=float)
    scale = scales(problem)
    last = np.inf
    for it in range(1, max_iterations + 1):
        h, dh, jac_frame = problem.equations(u, template)
        value, row = extra(u)
        a = np.concatenate([dh, row[None]])
        b = np.concatenate([h, [value]])
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            return u, False, it, None
        try:
            du = np.linalg.solve(a, -b)
        except np.linalg.LinAlgError:
            return u, False, it, None
        u = u + du
        step = float(np.max(np.abs(du) / scale))
        if step < tol:
            return u, True, it, (dh, jac_frame)
        if step > 4 * last and it > 2:  # diverging
            return u, False, it, None
        last = step
    return u, False, max_iterations, None


def metric(problem: _Problem) -> np.ndarray:
    """Scale of each unknown in the arclength of a branch: positions by L sqrt(n) and
    angles by sqrt(n) (so that a unit step is a root-mean-square change of one contour
    length or one radian), chi by the drive frequency, V by omega a, p by its starting
    value."""
    scale = scales(problem)
    n3 = 3 * problem.rod.n_beads
    positions = problem.idx < n3
    scale[: problem.n] = np.sqrt(problem.n) * np.where(positions, problem.rod.n_bonds, 1.0)
    return scale


def scales(problem: _Problem) -> np.ndarray:
    """Size of each unknown for step tests and the arclength metric: positions 1 a,
    angles 1 rad, chi by the drive frequency, V by omega a (per bond), p by its value
    at the start."""
    scale = np.ones(problem.size)
    rate = problem.rate
    k = problem.n
    if problem.rotating:
        scale[k] = rate
        k += 1
    if problem.sliding:
        scale[k] = rate / problem.rod.n_bonds
        k += 1
    scale[k] = problem.p_scale
    return scale


@dataclasses.dataclass(frozen=True)
class RelativeEquilibrium:
    """A steady state that whirls rigidly about x: `relative_equilibrium`'s result.

    - `y`: the state at t = 0 in the lab (positions and psi), shape `(state,)`, turned so
      that the free end lies in the x-y half plane y > 0.
    - `chi`: crankshaft frequency (rad/tau0); the state at time t is `y` turned by chi t.
    - `velocity`: V_par, the velocity along x of a sliding base (a/tau0), 0 if clamped.
    - `base_torque`: M (k_BT). `end_radius`: R (a). `extension`: (x_end - x_base)/L.
    - `eigenvalues`: spectrum of the co-rotating Jacobian less the symmetry zeros,
      by decreasing real part (1/tau0), shape `(free - symmetries,)`.
    - `residual`: max |F| at the solution (1/tau0 in a or rad). `iterations`: Newton's.
    """

    y: np.ndarray
    chi: float
    velocity: float
    base_torque: float
    end_radius: float
    extension: float
    eigenvalues: np.ndarray
    residual: float
    iterations: int

    @property
    def stable(self) -> bool:
        """Whether every eigenvalue has a negative real part."""
        return bool(self.eigenvalues[0].real < 0)


@eqx.filter_jit
def _observables(rod: Rod, y):
    r, _ = rod.unpack(y)
    return (
        rod.base_torque(0.0, y),
        jnp.hypot(r[-1, 1], r[-1, 2]),
        (r[-1, 0] - r[0, 0]) / rod.n_bonds,
    )


def point_observables(rod: Rod, y) -> dict:
    """M (k_BT), R (a) and the extension of a lab-frame state at t = 0."""
    torque, radius, extension = _observables(rod, jnp.asarray(y, dtype=float))
    return dict(base_torque=float(torque), end_radius=float(radius), extension=float(extension))


def relative_equilibrium(
    rod: Rod,
    y0: Float[ArrayLike, " state"],
    chi0: float,
    *,
    velocity0: float = 0.0,
    tol: float = 1e-10,
    max_iterations: int = 12,
    relax_time: float = 0.0,
) -> RelativeEquilibrium:
    """Solve F(y, chi) = f(y) - chi x^ cross r = 0 with z_end = 0 for the state and
    the crankshaft frequency together, by Newton's method with the full Jacobian
    (`jax.jacfwd` of the drift on the free coordinates), at the rod's own parameters.

    **Arguments:**

    - `rod`: clamped or axial base, `TransportFrame`, no intrinsic curvature, constant
      drive.
    - `y0`: a nearby state, shape `(state,)`, e.g. the end of a time-stepped run; it is
      first turned about x into the phase condition's half plane.
    - `chi0`: a guess of chi (rad/tau0), e.g. `rodsde.crankshaft_frequency(rod, t, y0)`.
    - `velocity0`: a guess of V_par for an axial base (a/tau0).
    - `tol`, `max_iterations`: Newton's stopping test on the step (relative to the
      size of each unknown) and its limit.
    - `relax_time` (tau0): first integrate `y0` for this long in the frame turning at
      `chi0` (`rodsde.solve_deterministic`), so that the stiff stretch and twist modes
      of a state made elsewhere relax before Newton; a few 1/omega_c is enough. From
      another N's state resampled (`rodsde.resample_state`), Newton fails without it
      for steps of N = 10 to 20 and 30 to 60, and converges with 10/omega_c.

    **Returns:** a `RelativeEquilibrium`; raises `RuntimeError` if Newton fails.
    """
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (rod.state_size,):
        raise ValueError(f"y0 must have shape ({rod.state_size},), got {y0.shape}.")
    if not np.isfinite(chi0):
        raise ValueError(f"chi0 must be finite (rad/tau0), got {chi0!r}.")
    if not (is_number(relax_time) and relax_time >= 0):
        raise ValueError(f"relax_time must be finite and >= 0 (tau0), got {relax_time!r}.")
    parameter = DriveFrequency()
    problem = _Problem(rod, parameter, rotating=True)  # checks the rod
    if relax_time > 0:
        ts = jnp.array([0.0, float(relax_time)])
        sol = solve_deterministic(rod, jnp.asarray(y0), ts, frame_rotation=chi0)
        y0 = np.asarray(sol.ys[-1])
    p0 = float(parameter.value(rod))
    u = problem.canonical(problem.pack(y0, chi0, velocity0, p0), y0)
    fixed = np.zeros(problem.size)
    fixed[-1] = 1.0
    u, ok, its, _ = newton(
        problem, u, y0, lambda u: (u[-1] - p0, fixed), tol=tol, max_iterations=max_iterations
    )
    if not ok:
        raise RuntimeError(f"Newton did not converge in {its} iterations from this state.")
    return _result(problem, u, y0, its)


def _result(problem, u, template, iterations) -> RelativeEquilibrium:
    u = problem.canonical(u, template)
    h, _, jac_frame = problem.equations(u, template)
    _, chi, velocity, p = problem.split(u)
    y = problem.state(u, template)
    return RelativeEquilibrium(
        y=y,
        chi=float(chi),
        velocity=float(velocity),
        **point_observables(problem.rod_at(p), y),
        eigenvalues=problem.spectrum(u, jac_frame),
        residual=float(np.max(np.abs(h[: problem.n]))),
        iterations=iterations,
    )


def co_rotating_spectrum(
    rod: Rod, y: Float[ArrayLike, " state"], chi: float, velocity: float = 0.0
) -> np.ndarray:
    """Eigenvalues (1/tau0) of the drift's Jacobian in the frame turning at `chi` about x
    (and moving at `velocity` along x for an axial base), on the free coordinates, less
    the zero eigenvalue of each symmetry, by decreasing real part."""
    problem = _Problem(rod, DriveFrequency(), rotating=chi != 0)
    y = np.asarray(y, dtype=float)
    u = problem.pack(y, chi, velocity, float(DriveFrequency().value(rod)))
    _, _, jac_frame = problem.equations(u, y)
    return problem.spectrum(u, jac_frame)
