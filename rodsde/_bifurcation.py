"""The bifurcation diagram of the driven rod: the twirling branch, its Hopf point, and
the branch of whirling states that leaves it, through the fold of the overwhirled
state.

At the Hopf point the twirling state loses stability to a pair lambda = +-i chi_c whose
mode v is a rotating wave: the symmetry generator acts on it as G v = i s v (s = +-1),
so the periodic orbit of the Hopf theorem is y_h + eps Re(v e^{i chi_c t}), the state
y_h + eps Re(v) turned about x at the rate s chi_c. In the frame turning at s chi_c it
is a fixed point, and the branch of such relative equilibria is found by branch
switching: Newton's method on F(y, chi) = 0 with z_end = 0 and the amplitude fixed,
y_end = R, from y_h + R Re(v / v_yend), chi = s chi_c, for two small R; then
pseudo-arclength continuation along their secant. The branch's direction is
omega(R) = omega_h + c2 (R/L)^2 + ...: c2 < 0 means it leaves towards lower omega and,
since the twirling state is unstable above omega_h, that the bifurcation is subcritical.
With alpha = d Re lambda / d omega at the Hopf point, the first Lyapunov coefficient of
the amplitude equation dr/dt = alpha (omega - omega_h) r + l1 r^3 (r = R/L) is
l1 = -alpha c2: positive for a subcritical bifurcation.
"""

import dataclasses
import math
import time

import numpy as np

from ._branch_parameters import AbstractParameter, DriveFrequency
from ._continuation import BifurcationPoint, Branch, continuation, continue_from
from ._relative_equilibrium import _Problem, newton
from ._rod import Rod
from ._shapes import twirling_state
from ._units import critical_frequency_theory


__all__ = ["HopfDirection", "hopf_branch", "BifurcationDiagram", "bifurcation_diagram"]


@dataclasses.dataclass(frozen=True)
class HopfDirection:
    """The Hopf point of the twirling branch and the direction of the branch of
    whirling states that leaves it.

    - `parameter`: its parameter value (omega_c for the drive frequency).
    - `chi`: the crossing pair's imaginary part, the whirl frequency at onset (rad/tau0).
    - `rotation_sign`: s, the sense of the whirl about +x (the branch's chi = s chi_c).
    - `growth_derivative`: alpha = d Re lambda / dp across the Hopf point.
    - `c2`: p - p_h = c2 (R/L)^2 + ... on the emanating branch (from its first two
      points, at R/L = `amplitudes`).
    - `lyapunov`: l1 = -alpha c2 (1/tau0), the cubic coefficient of the amplitude
      equation in r = R/L. `subcritical`: l1 > 0 (the branch leaves towards the
      stable side of the twirling state, where it is unstable).
    """

    parameter: float
    chi: float
    rotation_sign: int
    growth_derivative: float
    c2: float
    lyapunov: float
    amplitudes: tuple[float, float]

    @property
    def subcritical(self) -> bool:
        return bool(self.lyapunov > 0)

    def as_dict(self) -> dict:
        return dict(
            parameter=self.parameter,
            chi=self.chi,
            rotation_sign=self.rotation_sign,
            growth_derivative=self.growth_derivative,
            c2=self.c2,
            lyapunov=self.lyapunov,
            amplitudes=list(self.amplitudes),
            subcritical=self.subcritical,
        )


def _hopf_mode(problem: _Problem, u_h, template):
    _, _, jac = problem.equations(u_h, template)
    ev, vec = np.linalg.eig(jac)
    scale = max(float(np.max(np.abs(ev))), 1.0)
    upper = np.flatnonzero(ev.imag > 1e-10 * scale)
    k = upper[np.argmin(np.abs(ev[upper].real))]
    return ev[k], vec[:, k]


def _fixed_point_at(problem: _Problem, u, template, p):
    fixed = np.zeros(problem.size)
    fixed[-1] = 1.0
    u = np.array(u)
    u[-1] = p
    u, ok, _, jacobians = newton(problem, u, template, lambda v: (v[-1] - p, fixed))
    if not ok:
        raise RuntimeError("twirling state not found next to the Hopf point.")
    ev = problem.spectrum(u, jacobians[1])
    pair = ev[np.abs(ev.imag) > 1e-10 * max(float(np.max(np.abs(ev))), 1.0)]
    return float(pair.real[np.argmax(pair.real)])


def hopf_branch(
    rod: Rod,
    hopf: BifurcationPoint,
    *,
    parameter: AbstractParameter | None = None,
    bounds: tuple[float, float],
    amplitude: float = 0.005,
    step: float = 0.01,
    max_step: float = 0.05,
    max_points: int = 200,
    name: str = "whirling",
) -> tuple[Branch, HopfDirection]:
    """Switch from the twirling branch at its Hopf point `hopf` onto the branch of
    whirling states (relative equilibria) that emanates from it, and follow it.

    **Arguments:**

    - `rod`: the rod of the twirling branch (its parameter value is ignored).
    - `hopf`: the `BifurcationPoint` of kind `"hopf"` found on the twirling branch.
    - `parameter`: that branch's `AbstractParameter` (default `DriveFrequency()`).
    - `bounds`: (lo, hi) of the parameter; the branch ends outside.
    - `amplitude`: R/L of the first point (the second at twice it), > 0 and < 0.1.
    - `step`, `max_step`, `max_points`: as in `continuation`.

    **Returns:** the `Branch` (starting at R/L = `amplitude`) and the `HopfDirection`.
    """
    parameter = DriveFrequency() if parameter is None else parameter
    if hopf.kind != "hopf":
        raise ValueError(f"hopf must be a BifurcationPoint of kind 'hopf', got {hopf.kind!r}.")
    if not (math.isfinite(amplitude) and 0 < amplitude < 0.1):
        raise ValueError(f"amplitude (R/L) must be in (0, 0.1), got {amplitude!r}.")
    template = np.asarray(hopf.y, dtype=float)
    p_h = hopf.parameter
    fixed_problem = _Problem(rod, parameter, rotating=False)
    u_h = fixed_problem.pack(template, 0.0, 0.0, p_h)
    lam, v = _hopf_mode(fixed_problem, u_h, template)
    gv = fixed_problem.gen @ v
    sign = 1 if np.real(np.vdot(v, gv) / (1j * np.vdot(v, v))) > 0 else -1
    q = np.real(v / v[fixed_problem.y_end])

    problem = _Problem(rod, parameter, rotating=True)
    n = problem.n
    along = np.zeros(problem.size)
    along[problem.y_end] = 1.0
    length = rod.n_bonds
    points, radii = [], (amplitude, 2 * amplitude)
    for r in radii:
        u = problem.pack(template, sign * lam.imag, 0.0, p_h)
        u[:n] = u_h[:n] + r * length * q
        u, ok, its, _ = newton(
            problem, u, template, lambda w, r=r: (w[problem.y_end] - r * length, along)
        )
        if not ok:
            raise RuntimeError(f"branch switching failed at R/L = {r:g} ({its} iterations).")
        points.append(u)
    d1, d2 = (problem.split(u)[3] - p_h for u in points)
    r1, r2 = (r**2 for r in radii)
    c2 = (d1 * r2**2 - d2 * r1**2) / (r1 * r2**2 - r2 * r1**2)
    delta = 1e-4 * abs(p_h)
    alpha = (
        _fixed_point_at(fixed_problem, u_h, template, p_h + delta)
        - _fixed_point_at(fixed_problem, u_h, template, p_h - delta)
    ) / (2 * delta)
    direction = HopfDirection(
        parameter=float(p_h),
        chi=float(lam.imag),
        rotation_sign=sign,
        growth_derivative=float(alpha),
        c2=float(c2),
        lyapunov=float(-alpha * c2),
        amplitudes=radii,
    )
    branch = continue_from(
        problem,
        template,
        points,
        name=name,
        bounds=bounds,
        step=step,
        max_step=max_step,
        max_points=max_points,
        min_radius=None,
    )
    return branch, direction


@dataclasses.dataclass(frozen=True)
class BifurcationDiagram:
    """`bifurcation_diagram`'s result.

    - `twirling`, `whirling`: the two `Branch`es.
    - `hopf`: the `HopfDirection` at the twirling branch's Hopf point.
    - `parameter`: the parameter's name. `reference`: its unit in figures (eq. (6)
      omega_c for the drive frequency, else 1).
    - `wall_time_s`: the computation's wall time (s), compilation included.
    """

    twirling: Branch
    whirling: Branch
    hopf: HopfDirection
    parameter: str
    reference: float
    wall_time_s: float

    @property
    def bifurcations(self) -> list[BifurcationPoint]:
        return list(self.twirling.bifurcations) + list(self.whirling.bifurcations)

    @property
    def branches(self) -> tuple[Branch, Branch]:
        return self.twirling, self.whirling


def bifurcation_diagram(
    rod: Rod,
    *,
    parameter: AbstractParameter | None = None,
    bounds: tuple[float, float] | None = None,
    amplitude: float = 0.005,
    step: float = 0.01,
    max_step: float = 0.05,
    max_points: int = 200,
) -> BifurcationDiagram:
    """The zero-temperature bifurcation diagram of `rod` in `parameter`: the twirling
    branch across `bounds` with its Hopf point, and the whirling branch switched onto
    there and followed until it leaves `bounds` (through the fold of the overwhirled
    state, where it has one).

    **Arguments:**

    - `rod`: clamped or axial base, `TransportFrame`, no intrinsic curvature, constant
      drive.
    - `parameter`: default `DriveFrequency()`.
    - `bounds`: (lo, hi) in the parameter's units; default (0.5, 1.3) times eq. (6)'s
      omega_c for the drive frequency (required for other parameters).
    - `amplitude`, `step`, `max_step`, `max_points`: as in `hopf_branch` and
      `continuation`.

    **Returns:** a `BifurcationDiagram`; `RuntimeError` if the twirling branch has no
    Hopf point within `bounds`.
    """
    wall = time.perf_counter()
    parameter = DriveFrequency() if parameter is None else parameter
    reference = 1.0
    if isinstance(parameter, DriveFrequency):
        reference = critical_frequency_theory(
            rod.n_bonds, float(rod.bend_modulus) / rod.n_bonds, float(rod.rotational_mobility)
        )
        if bounds is None:
            bounds = (0.5 * reference, 1.3 * reference)
    if bounds is None:
        raise ValueError(f"bounds are required for the parameter {parameter.name!r}.")
    lo, hi = bounds
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"bounds must be two finite numbers lo < hi, got {bounds!r}.")
    start = parameter.set(rod, lo)
    # The twirling state changes only by its twist profile: longer steps suffice.
    twirling = continuation(
        start,
        twirling_state(start),
        parameter=parameter,
        bounds=(lo, hi),
        direction=1,
        step=4 * step,
        max_step=4 * max_step,
        max_points=max_points,
        name="twirling",
    )
    hopfs = twirling.hopf_points()
    if not hopfs:
        raise RuntimeError(
            f"the twirling branch has no Hopf point for {parameter.name} in [{lo:g}, {hi:g}]."
        )
    whirling, direction = hopf_branch(
        rod,
        hopfs[0],
        parameter=parameter,
        bounds=(lo, hi),
        amplitude=amplitude,
        step=step,
        max_step=max_step,
        max_points=max_points,
    )
    return BifurcationDiagram(
        twirling=twirling,
        whirling=whirling,
        hopf=direction,
        parameter=parameter.name,
        reference=reference,
        wall_time_s=time.perf_counter() - wall,
    )
