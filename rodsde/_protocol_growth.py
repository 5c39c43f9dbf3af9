"""The growth of the linear instability as a sweep protocol: at each point a
zero-temperature run from a small arc, its exponential phase against the leading
eigenvalue Gamma + i chi of the linearised dynamics at the same drive.

Times in tau0, rates in 1/tau0.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np

from ._analysis import exponential_rate, growth_window
from ._drive import change_drive
from ._observables import observables
from ._protocol import _count, _deterministic, _positive, AbstractProtocol, Output
from ._solve import solve_deterministic
from ._stability import growth_rate


__all__ = ["GrowthRun"]


@dataclasses.dataclass(frozen=True)
class GrowthRun(AbstractProtocol):
    """A zero-temperature run in the lab frame (`rodsde.solve_deterministic`) from the
    point's initial state (e.g. `shape="twirling_arc"` with a small `alpha`) for
    `duration` / Gamma_linear, where Gamma_linear + i chi_linear is the leading
    eigenvalue at the point's drive (`rodsde.growth_rate`; it must be unstable there).

    - `low`, `high`: the window of R/L of the fit; `t_min`: its start, in units of
      1 / Gamma_linear (after the initial arc's fast transient).
    - `saves`: frames saved; `rtol`, `atol`: the solver's tolerances.

    Outputs: `gamma` (1/tau0), the slope of log R in the window
    (`rodsde.exponential_rate`), `chi` (rad/tau0), the median crankshaft frequency
    there, `gamma_linear`, `chi_linear`, `fit_points` (frames in the window) and
    `steps`.
    """

    duration: float = 4.5
    t_min: float = 0.3
    low: float = 0.01
    high: float = 0.1
    saves: int = 80
    rtol: float = 1e-7
    atol: float = 1e-7
    kind = "growth"

    def __post_init__(self):
        for name in ("duration", "t_min", "low", "high", "rtol", "atol"):
            _positive(name, getattr(self, name))
        _count("saves", self.saves, 2)
        if not self.low < self.high:
            raise ValueError(f"low ({self.low!r}) must be below high ({self.high!r}).")
        if not self.t_min < self.duration:
            raise ValueError(f"t_min ({self.t_min!r}) must be below duration ({self.duration!r}).")

    def outputs(self):
        return dict(
            gamma=Output((), "f8", "1/tau0", "growth rate of R in the exponential phase"),
            chi=Output((), "f8", "rad/tau0", "median crankshaft frequency there"),
            gamma_linear=Output((), "f8", "1/tau0", "growth rate of the leading mode"),
            chi_linear=Output((), "f8", "rad/tau0", "frequency of the leading mode"),
            fit_points=Output((), "i8", "1", "frames in the window of the fit"),
            steps=Output((), "i8", "1", "solver steps"),
        )

    def extra_dims(self):
        return {}

    def check_point(self, point):
        _deterministic("growth", point)

    def run(self, points):
        return [self._one(p) for p in points]

    def _one(self, point) -> dict:
        rod = point.rod()
        omega = float(point.reduced().omega)
        gamma_linear, chi_linear = (float(x) for x in growth_rate(rod, omega))
        if not gamma_linear > 0:
            raise ValueError(f"the twirling state is stable here (Gamma = {gamma_linear:.4g}).")
        rod, y0 = change_drive(rod, point.initial_state(rod), 0.0, omega)
        t_end, t_min = self.duration / gamma_linear, self.t_min / gamma_linear
        ts = jnp.linspace(0.0, t_end, self.saves)
        sol = solve_deterministic(rod, y0, ts, rtol=self.rtol, atol=self.atol)
        obs = observables(rod, sol.ts, sol.ys, sol.end_azimuth)
        t, radius = np.asarray(sol.ts), obs.end_radius / rod.n_bonds
        gamma, frames = exponential_rate(t, radius, self.low, self.high, t_min=t_min)
        window = growth_window(t, radius, self.low, self.high, t_min=t_min)
        return dict(
            gamma=float(gamma),
            chi=float(np.median(obs.chi[window])),
            gamma_linear=gamma_linear,
            chi_linear=chi_linear,
            fit_points=int(frames),
            steps=int(sol.num_steps),
        )
