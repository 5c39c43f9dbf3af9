"""Pseudo-arclength continuation of steady states in one parameter, with the stability
of every point and the detection and refinement of folds and Hopf points on the way.

A branch is a curve u(s) = (z, [chi], [V], p) of solutions of H(u) = 0 (the steady-state
equations of `_relative_equilibrium`), parametrised by its arclength s in scaled
variables (positions in a, angles in rad, chi by the drive, p by its starting value).
Each step predicts along the unit tangent, u_pred = u_k + ds t_k, and corrects by
Newton's method on H(u) = 0 with t_k . (u - u_pred) = 0, so it passes folds, where p
turns back. The tangent solves dH/du t = 0, oriented by the previous one. The step
grows after easy corrections and shrinks after hard or failed ones.

Between two points the branch is searched for a change in its stability: a sign change
of the tangent's p component (a fold: a real eigenvalue through 0) or a change of the
number of unstable eigenvalues (a real one: a branch point; a complex pair: a Hopf
point, or on a whirling branch a torus bifurcation to modulated whirling). Each is
refined by Brent's method on the arclength between the two points, on the tangent's p
component or on the real part of the crossing eigenvalue.
"""

import dataclasses
import math

import numpy as np
import scipy.optimize
from jaxtyping import ArrayLike, Float

from ._branch_parameters import AbstractParameter, DriveFrequency
from ._relative_equilibrium import _Problem, metric, newton, point_observables
from ._rod import Rod


__all__ = ["Branch", "BifurcationPoint", "continuation"]

_KEEP = 8  # leading eigenvalues stored per point


@dataclasses.dataclass(frozen=True)
class BifurcationPoint:
    """A point where a branch changes stability.

    - `kind`: `"fold"` (a real eigenvalue through 0 where the parameter turns back),
      `"hopf"` (a complex pair through the imaginary axis on a branch of fixed points),
      `"torus"` (the same on a whirling branch, in the co-rotating frame) or
      `"branch_point"` (a real eigenvalue through 0 without a fold).
    - `branch`: name of the branch; `index`: it lies between points `index` and
      `index + 1` of the branch.
    - `parameter`: its parameter value; `chi`: crankshaft frequency there (0 on a
      branch of fixed points; rad/tau0).
    - `eigenvalue`: the crossing eigenvalue at the refined point (1/tau0), Im >= 0.
    - `velocity`, `base_torque`, `end_radius`, `extension`: as in `Branch`.
    - `y`: the state there, shape `(state,)`.
    - `refined`: whether Brent's method converged (else the bracket's midpoint).
    - `bracket`: the parameter values of the two branch points around it.
    """

    kind: str
    branch: str
    index: int
    parameter: float
    chi: float
    eigenvalue: complex
    velocity: float
    base_torque: float
    end_radius: float
    extension: float
    y: np.ndarray
    refined: bool
    bracket: tuple[float, float]

    def as_dict(self) -> dict:
        """The point without its state, for JSON."""
        return dict(
            kind=self.kind,
            branch=self.branch,
            index=self.index,
            parameter=self.parameter,
            chi=self.chi,
            eigenvalue_real=self.eigenvalue.real,
            eigenvalue_imag=self.eigenvalue.imag,
            velocity=self.velocity,
            base_torque=self.base_torque,
            end_radius=self.end_radius,
            extension=self.extension,
            refined=self.refined,
            bracket=list(self.bracket),
        )


@dataclasses.dataclass(frozen=True)
class Branch:
    """A continued branch of steady states (NumPy arrays over its points, in order).

    - `name`, `parameter` (the parameter's name), `rotating` (whirling states in a
      co-rotating frame, or fixed points).
    - `values`: the parameter at each point, shape `(points,)`.
    - `chi` (rad/tau0), `velocity` (V_par, a/tau0), `base_torque` (M, k_BT),
      `end_radius` (R, a), `extension` ((x_end - x_base)/L): shape `(points,)`.
    - `ys`: the states, shape `(points, state)`.
    - `eigenvalues`: the leading eigenvalues (symmetry zeros removed) by decreasing
      real part, shape `(points, 8)`, complex.
    - `stable`: whether every eigenvalue has Re < 0, shape `(points,)`.
    - `arclength`: s at each point (scaled units). `stop`: why the branch ended.
    - `bifurcations`: the `BifurcationPoint`s found on it.
    - `newton_iterations`: Jacobians evaluated for the branch, refinements included.
    """

    name: str
    parameter: str
    rotating: bool
    values: np.ndarray
    chi: np.ndarray
    velocity: np.ndarray
    base_torque: np.ndarray
    end_radius: np.ndarray
    extension: np.ndarray
    ys: np.ndarray
    eigenvalues: np.ndarray
    stable: np.ndarray
    arclength: np.ndarray
    stop: str
    bifurcations: tuple[BifurcationPoint, ...]
    newton_iterations: int

    def __len__(self) -> int:
        return len(self.values)

    def folds(self) -> list[BifurcationPoint]:
        return [b for b in self.bifurcations if b.kind == "fold"]

    def hopf_points(self) -> list[BifurcationPoint]:
        return [b for b in self.bifurcations if b.kind == "hopf"]


@dataclasses.dataclass
class _Point:
    u: np.ndarray  # unknowns
    t: np.ndarray  # unit tangent, scaled
    ev: np.ndarray  # spectrum (decreasing Re)
    s: float  # arclength


def _unstable(ev, tol) -> tuple[int, int]:
    """Unstable (real, complex) eigenvalue counts."""
    bad = ev.real > tol
    real = np.abs(ev.imag) <= tol
    return int(np.sum(bad & real)), int(np.sum(bad & ~real))


class _Continuer:
    def __init__(self, problem: _Problem, template, *, name, bounds, min_radius, tol, stop_on=()):
        self.problem, self.template, self.name = problem, template, name
        self.stop_on = tuple(stop_on)
        self.scale = metric(problem)
        self.bounds = bounds
        self.min_radius = min_radius
        self.tol = tol
        self.offset = 0  # index of the run's first point on the branch

    def tangent(self, dh, previous):
        a = dh * self.scale  # d H / d(u / scale)
        m = np.concatenate([a, previous[None]])
        rhs = np.zeros(len(m))
        rhs[-1] = 1.0
        t = np.linalg.solve(m, rhs)
        return t / np.linalg.norm(t)

    def correct(self, point: _Point, ds):
        """Newton from the predictor at arclength `ds` along the tangent of `point`."""
        v0 = point.u / self.scale
        pred = v0 + ds * point.t
        row = point.t / self.scale

        def extra(u):
            return float(point.t @ (u / self.scale - pred)), row

        u, ok, its, jac = newton(
            self.problem, pred * self.scale, self.template, extra, tol=self.tol
        )
        return u, ok, its, jac

    def make_point(self, u, jacobians, previous_t, s):
        """A point at the solution `u` with the Jacobians (dH/du, dF/dz) there."""
        dh, jac = jacobians
        u = self.problem.canonical(u, self.template)
        t = self.tangent(dh, previous_t)
        if previous_t @ t < 0:
            t = -t
        ev = self.problem.spectrum(u, jac)
        return _Point(u=u, t=t, ev=ev, s=s)

    def eig_tol(self, ev):
        return 1e-12 * max(float(np.max(np.abs(ev))), 1.0)

    def outside(self, u) -> str | None:
        p = self.problem.split(u)[3]
        lo, hi = self.bounds
        if not lo <= p <= hi:
            return "bounds"
        if self.min_radius is not None and self.problem.rotating:
            y = self.problem.state(u, self.template)
            r = y[3 * self.problem.rod.n_beads - 3 : 3 * self.problem.rod.n_beads]
            if math.hypot(r[1], r[2]) / self.problem.rod.n_bonds < self.min_radius:
                return "small amplitude"
        return None

    def run(self, first: _Point, ds, ds_min, ds_max, max_points, detect):
        points = [first]
        events = []
        stop = "max_points"
        while len(points) < max_points:
            here = points[-1]
            u, ok, its, jac = self.correct(here, ds)
            if ok:
                new = self.make_point(u, jac, here.t, here.s + ds)
                # Refuse a step whose tangent turned sharply: it may have jumped branches,
                # and the curve between the points would be drawn too coarsely.
                if here.t @ new.t < 0.95:
                    ok = False
            if not ok:
                ds *= 0.5
                if ds < ds_min:
                    stop = "step collapsed"
                    break
                continue
            points.append(new)
            if detect:
                found = self.detect(here, new, self.offset + len(points) - 2, ds)
                events.extend(found)
                ends = [e.kind for e in found if e.kind in self.stop_on]
                if ends:
                    stop = ends[0]
                    break
            reason = self.outside(new.u)
            if reason:
                stop = reason
                break
            ds = min(ds * (1.5 if its <= 4 else 1.0 if its <= 6 else 0.6), ds_max)
        return points, events, stop

    # ---- detection ----------------------------------------------------------------

    def detect(self, a: _Point, b: _Point, index, ds):
        found = []
        k = self.problem.size - 1  # the parameter's component
        tol = self.eig_tol(b.ev)
        (ra, ca), (rb, cb) = _unstable(a.ev, tol), _unstable(b.ev, tol)
        if np.sign(a.t[k]) != np.sign(b.t[k]):
            found.append(self.refine("fold", a, b, index, ds, lambda p: p.t[k]))
        elif ra != rb:
            found.append(self.refine("branch_point", a, b, index, ds, _real_crossing))
        if ca != cb:
            kind = "torus" if self.problem.rotating else "hopf"
            found.append(self.refine(kind, a, b, index, ds, _complex_crossing))
        return found

    def refine(self, kind, a: _Point, b: _Point, index, ds, test):
        fa, fb = test(a), test(b)
        cache = {}

        def at(s):
            if s not in cache:
                u, ok, _, jac = self.correct(a, s)
                if not ok:
                    raise RuntimeError("corrector failed during refinement")
                cache[s] = self.make_point(u, jac, a.t, a.s + s)
            return cache[s]

        refined = False
        s_star = 0.5 * ds
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            try:
                s_star = scipy.optimize.brentq(
                    lambda s: test(at(s)), 0.0, ds, xtol=1e-9 * max(ds, 1e-3), maxiter=60
                )
                refined = True
            except (RuntimeError, ValueError):
                pass
        try:
            point = at(s_star)
        except RuntimeError:  # the corrector failed inside the step: report its end
            point, refined = b, False
        return self.bifurcation(kind, point, index, a, b, refined)

    def bifurcation(self, kind, point: _Point, index, a, b, refined):
        problem = self.problem
        _, chi, velocity, p = problem.split(point.u)
        y = problem.state(point.u, self.template)
        ev = point.ev
        if kind in ("fold", "branch_point"):
            real = ev[np.abs(ev.imag) <= self.eig_tol(ev)]
            lam = complex(real[np.argmin(np.abs(real))]) if len(real) else complex(np.nan)
        else:
            pair = ev[ev.imag > self.eig_tol(ev)]
            lam = complex(pair[np.argmin(np.abs(pair.real))]) if len(pair) else complex(np.nan)
        pa, pb = problem.split(a.u)[3], problem.split(b.u)[3]
        return BifurcationPoint(
            kind=kind,
            branch=self.name,
            index=index,
            parameter=float(p),
            chi=float(chi),
            eigenvalue=lam,
            velocity=float(velocity),
            **point_observables(problem.rod_at(p), y),
            y=y,
            refined=refined,
            bracket=(float(pa), float(pb)),
        )


def _real_crossing(point: _Point) -> float:
    ev = point.ev
    tol = 1e-12 * max(float(np.max(np.abs(ev))), 1.0)
    real = ev[np.abs(ev.imag) <= tol].real
    return float(real[np.argmin(np.abs(real))]) if len(real) else np.nan


def _complex_crossing(point: _Point) -> float:
    ev = point.ev
    tol = 1e-12 * max(float(np.max(np.abs(ev))), 1.0)
    pair = ev[np.abs(ev.imag) > tol].real
    return float(pair[np.argmin(np.abs(pair))]) if len(pair) else np.nan


def _branch(continuer: _Continuer, points, events, stop, rotating, parameter) -> Branch:
    problem = continuer.problem
    rows = []
    for pt in points:
        _, chi, velocity, p = problem.split(pt.u)
        y = problem.state(pt.u, continuer.template)
        rows.append((p, chi, velocity, point_observables(problem.rod_at(p), y), y))
    ev = np.full((len(points), _KEEP), np.nan + 0j)
    for i, pt in enumerate(points):
        ev[i, : min(_KEEP, len(pt.ev))] = pt.ev[:_KEEP]
    tol = [continuer.eig_tol(pt.ev) for pt in points]
    return Branch(
        name=continuer.name,
        parameter=parameter.name,
        rotating=rotating,
        values=np.array([r[0] for r in rows]),
        chi=np.array([r[1] for r in rows]),
        velocity=np.array([r[2] for r in rows]),
        base_torque=np.array([r[3]["base_torque"] for r in rows]),
        end_radius=np.array([r[3]["end_radius"] for r in rows]),
        extension=np.array([r[3]["extension"] for r in rows]),
        ys=np.stack([r[4] for r in rows]),
        eigenvalues=ev,
        stable=np.array([pt.ev[0].real < t for pt, t in zip(points, tol)]),
        arclength=np.array([pt.s for pt in points]),
        stop=stop,
        bifurcations=tuple(events),
        newton_iterations=problem.calls,
    )


def _check_bounds(bounds):
    lo, hi = (float(b) for b in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"bounds must be two finite numbers lo < hi, got {bounds!r}.")
    return lo, hi


def _check_steps(step, max_step, max_points):
    for label, value in (("step", step), ("max_step", max_step)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{label} must be finite and > 0 (scaled arclength), got {value!r}.")
    if int(max_points) != max_points or max_points < 2:
        raise ValueError(f"max_points must be an integer >= 2, got {max_points!r}.")


def continuation(
    rod: Rod,
    y0: Float[ArrayLike, " state"],
    *,
    parameter: AbstractParameter | None = None,
    chi0: float | None = None,
    bounds: tuple[float, float],
    direction: int = 1,
    step: float = 0.01,
    max_step: float = 0.05,
    max_points: int = 200,
    min_radius: float | None = None,
    detect: bool = True,
    stop_on: tuple[str, ...] = (),
    name: str = "branch",
    tol: float = 1e-10,
) -> Branch:
    """Follow a branch of steady states of `rod` in `parameter` by pseudo-arclength
    continuation, from a state near it.

    **Arguments:**

    - `rod`: clamped or axial base, `TransportFrame`, no intrinsic curvature, constant
      drive; its parameter value is the start.
    - `y0`: a state near the branch, shape `(state,)`.
    - `parameter`: an `AbstractParameter` (default `DriveFrequency()`).
    - `chi0`: `None` for a branch of fixed points (twirling); a guess of the
      crankshaft frequency (rad/tau0) for whirling states (relative equilibria).
    - `bounds`: (lo, hi), the branch ends when the parameter leaves this interval.
    - `direction`: +1 or -1, the sign of the parameter's first change.
    - `step`, `max_step`: first and largest step in scaled arclength (a change of the
      parameter by `step` times its starting value, if the state does not change).
    - `max_points`: points at most. `min_radius`: a whirling branch ends where R/L
      falls below it (it has reached a Hopf point).
    - `detect`: look for folds, Hopf and branch points (and refine them).
    - `stop_on`: kinds of `BifurcationPoint` (`"fold"`, `"hopf"`, `"torus"`,
      `"branch_point"`) at which the branch ends, its `stop` then that kind: e.g.
      `("fold",)` to find where a branch turns back without following it further.
    - `name`: the branch's name in its `BifurcationPoint`s.
    - `tol`: Newton's stopping test on the scaled step.

    **Returns:** a `Branch`.
    """
    parameter = DriveFrequency() if parameter is None else parameter
    if not isinstance(parameter, AbstractParameter):
        raise ValueError(f"parameter must be an AbstractParameter, got {parameter!r}.")
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}.")
    bounds = _check_bounds(bounds)
    _check_steps(step, max_step, max_points)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (rod.state_size,):
        raise ValueError(f"y0 must have shape ({rod.state_size},), got {y0.shape}.")
    kinds = ("fold", "hopf", "torus", "branch_point")
    if isinstance(stop_on, str) or not all(k in kinds for k in stop_on):
        raise ValueError(f"stop_on must be a tuple of {', '.join(kinds)}, got {stop_on!r}.")
    if stop_on and not detect:
        raise ValueError("stop_on needs detect=True: bifurcations are found by detection.")
    rotating = chi0 is not None
    problem = _Problem(rod, parameter, rotating=rotating)
    p0 = float(parameter.value(rod))
    if not bounds[0] <= p0 <= bounds[1]:
        raise ValueError(f"{parameter.name} = {p0:g} of the rod must lie within bounds {bounds}.")
    continuer = _Continuer(
        problem, y0, name=name, bounds=bounds, min_radius=min_radius, tol=tol, stop_on=stop_on
    )
    u = problem.canonical(problem.pack(y0, chi0 or 0.0, 0.0, p0), y0)
    fixed = np.zeros(problem.size)
    fixed[-1] = 1.0
    u, ok, its, jac = newton(problem, u, y0, lambda u: (u[-1] - p0, fixed), tol=tol)
    if not ok:
        raise RuntimeError(f"Newton did not converge to a steady state from y0 ({its} iterations).")
    along = np.zeros(problem.size)
    along[-1] = direction
    first = continuer.make_point(u, jac, along, 0.0)
    points, events, stop = continuer.run(first, step, 1e-6 * step, max_step, max_points, detect)
    return _branch(continuer, points, events, stop, rotating, parameter)


def continue_from(
    problem: _Problem,
    template,
    points_u: list[np.ndarray],
    *,
    name: str,
    bounds,
    step: float,
    max_step: float,
    max_points: int,
    min_radius: float | None,
    detect: bool = True,
    tol: float = 1e-10,
) -> Branch:
    """Continue a branch from given solutions (at least two, in order; the first steps
    of a branch switch), oriented along their last secant."""
    continuer = _Continuer(
        problem, template, name=name, bounds=bounds, min_radius=min_radius, tol=tol
    )
    continuer.offset = len(points_u) - 1
    scale = continuer.scale
    secant = (points_u[-1] - points_u[-2]) / scale
    secant /= np.linalg.norm(secant)
    pts = []
    s = 0.0
    for i, u in enumerate(points_u):
        _, dh, jac = problem.equations(u, template)
        jac = (dh, jac)
        if i:
            s += float(np.linalg.norm((u - points_u[i - 1]) / scale))
        pts.append(continuer.make_point(u, jac, secant, s))
    more, events, stop = continuer.run(
        pts[-1], step, 1e-6 * step, max_step, max_points - len(pts) + 1, detect
    )
    return _branch(continuer, pts[:-1] + more, events, stop, True, problem.parameter)
