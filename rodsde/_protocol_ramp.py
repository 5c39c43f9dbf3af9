"""The thermal ramp as a sweep protocol: at each point a `rodsde.Ramp` (a thermal rod
started twirling and driven through stepwise levels of omega), points of equal shape run
side by side as one vmapped ensemble (`rodsde.run_ramps`).

Times in tau0, frequencies in rad/tau0, torques in k_BT.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from ._analysis import level_means
from ._ensemble import FoldStop, MemberRun
from ._observables import Observables, rate
from ._parameters import RunParameters
from ._protocol import _count, _positive, AbstractProtocol, Output
from ._ramp import Ramp, RampRun, run_ramps
from ._run import displacement_substeps
from ._solve import jacobian_interval
from ._solvers import check_thermal_scheme, thermal_solver


__all__ = ["ThermalRamp"]

# The saved frames kept in the store: enough to rebuild what the ramp analysis reads.
_SERIES = {
    "time": ("tau0", "time of the saved frame"),
    "omega": ("rad/tau0", "drive frequency"),
    "end_azimuth": ("rad", "azimuth of the free end about x, accumulated"),
    "end_radius": ("a", "distance of the free end from the x axis"),
    "base_torque": ("k_BT", "torque on the driven bond"),
    "extension": ("1", "(x_end - x_base)/L"),
}
_LEVEL = {
    "chi": ("rad/tau0", "mean crankshaft frequency, second half of the hold"),
    "base_torque": ("k_BT", "mean torque on the driven bond, second half of the hold"),
    "end_radius_over_length": ("1", "mean R/L, second half of the hold"),
    "extension": ("1", "mean extension, second half of the hold"),
}
# What a Ramp fixes (`rodsde.Ramp`): a point must agree.
_RAMP_POINT = dict(
    temperature=1.0, base="clamped", mobility="rotne_prager", twist_ratio=2.0, shape="twirling"
)


@dataclasses.dataclass(frozen=True)
class ThermalRamp(AbstractProtocol):
    """A thermal rod (k_BT = 1, clamped, Rotne-Prager, C/A = 2: the point must say so,
    with `shape="twirling"`) started in its twirling state and driven through stepwise
    levels of omega, each held `hold_steps` steps of dt = `dt_omega`/omega_c (eq. 6 of
    the point), its noise keyed on the point's `seed` (`rodsde.Ramp`,
    `rodsde.run_ramps`). Points of equal shape run as one vmapped ensemble (`batch`).

    - `levels`: the levels' omega/omega_c; if empty, `count` levels from the point's
      `omega_ratio` up in steps of `step` (`rodsde.Ramp.linear`).
    - `chunk_steps`, `save_every`: steps per compiled chunk and between saved frames.
    - `stop_on_fold`: end a member `after_steps` steps after it folds, the extension
      averaged over `fold_window` frames (`rodsde.FoldStop`).
    - `scheme`: `"implicit"` (`LinearlyImplicitEulerMaruyama`) or `"explicit"`
      (`GeometricEulerMaruyama`); `refine`: steps of dt / `refine` (every step count
      multiplied by it); `max_displacement` (a, if > 0): `refine` raised where a step
      would move a free bead further (`rodsde.displacement_substeps`);
      `jacobian_every`: steps the implicit scheme keeps its Jacobian for (`None`: 1;
      `rodsde.jacobian_interval`).
    - `slots`: members integrated side by side in one task (default: the batch).

    Outputs: the first fold (`rodsde.ramp_transition`; with `stop_on_fold`)
    `omega_star_ratio`, `folded_at_start`, `fold_time` (tau0), `unfolded_after` (NaN
    where none); `failed`, `steps`, `substeps`; along `level`, `level_omega_ratio` and
    the means over the second half of each hold of `chi`, `base_torque`,
    `end_radius_over_length` and `extension` (NaN where the run ended before); along
    `frame`, the saved `series_time`, `series_omega`, `series_end_azimuth`,
    `series_end_radius`, `series_base_torque` and `series_extension` (NaN after the
    end). `ramp_runs` reads them back as `rodsde.RampRun`s.
    """

    hold_steps: int
    chunk_steps: int
    save_every: int
    levels: Sequence[float] = ()
    step: float = 0.0
    count: int = 0
    dt_omega: float = 0.8
    stop_on_fold: bool = False
    fold_window: int = 20
    after_steps: int = 0
    scheme: str = "implicit"
    jacobian_every: int | None = None
    refine: int = 1
    max_displacement: float = 0.0
    slots: int | None = None
    kind = "ramp"
    batchable = True

    def __post_init__(self):
        object.__setattr__(self, "levels", tuple(float(v) for v in self.levels))
        for name in ("hold_steps", "chunk_steps", "save_every", "fold_window", "refine"):
            _count(name, getattr(self, name))
        _count("after_steps", self.after_steps, 0)
        _positive("dt_omega", self.dt_omega)
        if self.hold_steps % self.chunk_steps or self.chunk_steps % self.save_every:
            raise ValueError(
                f"chunk_steps ({self.chunk_steps}) must divide hold_steps ({self.hold_steps}) "
                f"and be a multiple of save_every ({self.save_every})."
            )
        if bool(self.levels) == (self.count > 0):
            raise ValueError("give either levels or count (levels from the point's omega_ratio).")
        if self.count:
            _count("count", self.count)
            if not math.isfinite(self.step):
                raise ValueError(f"step must be finite, got {self.step!r}.")
        check_thermal_scheme(self.scheme, self.jacobian_every)
        if not (math.isfinite(self.max_displacement) and self.max_displacement >= 0):
            raise ValueError(
                f"max_displacement must be finite and >= 0, got {self.max_displacement!r}."
            )
        if self.slots is not None:
            _count("slots", self.slots)

    @property
    def n_levels(self) -> int:
        return len(self.levels) or self.count

    @property
    def frames(self) -> int:
        return self.n_levels * self.hold_steps // self.save_every

    def ramp(self, point: RunParameters) -> Ramp:
        """The `rodsde.Ramp` run at `point`."""
        n, ratio, seed = point.bonds, point.persistence, point.seed
        if self.levels:
            return Ramp(n, ratio, self.levels, self.hold_steps, seed=seed, dt_omega=self.dt_omega)
        return Ramp.linear(n, ratio, point.omega_ratio, self.step, self.count, self.hold_steps,
                           seed=seed, dt_omega=self.dt_omega)  # fmt: skip

    def substeps(self, ramp: Ramp) -> int:
        """The steps per step unit of `ramp`: `refine`, raised as `max_displacement` asks."""
        if self.max_displacement <= 0:
            return self.refine
        return max(self.refine, displacement_substeps(ramp.dt, self.max_displacement))

    def fold_stop(self) -> FoldStop | None:
        return FoldStop(self.fold_window, self.after_steps) if self.stop_on_fold else None

    def outputs(self):
        out = dict(
            omega_star_ratio=Output(
                (), "f8", "1", "omega of the level of the first fold / omega_c"
            ),
            folded_at_start=Output((), "bool", "1", "folded during the first hold"),
            fold_time=Output((), "f8", "tau0", "time of the first fold"),
            unfolded_after=Output((), "f8", "1", "fraction of frames after the fold unfolded"),
            failed=Output((), "bool", "1", "a non-finite state ended the run"),
            steps=Output((), "i8", "1", "steps taken (of dt / substeps)"),
            substeps=Output((), "i8", "1", "steps per step unit dt_omega / omega_c"),
            level_omega_ratio=Output(("level",), "f8", "1", "omega / omega_c of the level"),
        )
        out.update({k: Output(("level",), "f8", *v) for k, v in _LEVEL.items()})
        out.update({f"series_{k}": Output(("frame",), "f8", *v) for k, v in _SERIES.items()})
        return out

    def extra_dims(self):
        return {"level": self.n_levels, "frame": self.frames}

    def check_point(self, point):
        for name, value in _RAMP_POINT.items():
            if getattr(point, name) != value:
                raise ValueError(
                    f"the ramp protocol runs a rodsde.Ramp: {name} must be {value!r}, "
                    f"got {getattr(point, name)!r}."
                )
        if self.scheme == "implicit" and self.jacobian_every not in (None, 1):
            self.jacobian_every_at([self.ramp(point)])

    def jacobian_every_at(self, ramps: Sequence[Ramp]) -> int:
        """`rodsde.jacobian_interval` for `ramps` integrated together, at their largest
        step."""
        dt = max(r.dt / self.substeps(r) for r in ramps)
        return jacobian_interval(ramps[0].rod(), self.jacobian_every, dt)

    def run(self, points):
        ramps = [self.ramp(p) for p in points]
        runs = run_ramps(
            ramps,
            chunk_steps=self.chunk_steps,
            save_every=self.save_every,
            substeps=[self.substeps(r) for r in ramps],
            stop=self.fold_stop(),
            solver=thermal_solver(self.scheme, self.jacobian_every_at(ramps)),
            slots=self.slots,
        )
        return [self._reduce(r) for r in runs]

    def _reduce(self, r: RampRun) -> dict:
        obs, ramp = r.run.observables, r.ramp
        nan = dict(omega_star_ratio=None, folded_at_start=False, fold_time=None)
        transition = r.transition() if r.stop is not None else dict(nan, unfolded_after=None)
        out = {k: (math.nan if v is None else v) for k, v in transition.items()}
        out.update(failed=bool(r.run.failed), steps=int(r.run.steps), substeps=int(r.substeps))
        out["level_omega_ratio"] = np.asarray(ramp.omega_ratios, dtype=float)
        level = dict(
            chi=obs.chi,
            base_torque=obs.base_torque,
            end_radius_over_length=obs.end_radius / ramp.n_bonds,
            extension=obs.extension,
        )
        for k, v in level.items():
            out[k] = level_means(obs.time, v, ramp.hold, self.n_levels)
        for k in _SERIES:
            padded = np.full(self.frames, np.nan)
            values = getattr(obs, k)
            padded[: len(values)] = values
            out[f"series_{k}"] = padded
        return out

    def ramp_runs(self, ds: xr.Dataset, grid) -> list[RampRun]:
        """The points of a sweep of this protocol over `grid` (its `rodsde.Grid`), read
        back from its dataset `ds` as `rodsde.RampRun`s, in the grid's C order. Their
        observables are those the store keeps (`time`, `omega`, `end_azimuth`, `chi` from
        it, `end_radius`, `base_torque`, `extension`); the others are NaN."""
        out = []
        for index in grid.indices():
            at = ds.isel(dict(zip(grid.dims, index)))
            ramp = self.ramp(grid.point(index))
            series = {k: at[f"series_{k}"].values for k in _SERIES}
            keep = np.isfinite(series["time"])
            series = {k: v[keep] for k, v in series.items()}
            t = series["time"]
            blank = np.full(len(t), np.nan)
            obs = Observables(
                chi=rate(t, series["end_azimuth"]),
                chi_instantaneous=blank,
                base_velocity=blank,
                energy_stretch=blank,
                energy_bend=blank,
                energy_twist=blank,
                twist_density=np.full((len(t), ramp.n_bonds - 1), np.nan),
                **series,
            )
            m = int(at.substeps)
            stop = self.fold_stop()
            stop = stop and dataclasses.replace(stop, after_steps=stop.after_steps * m)
            fold = None if stop is None else stop.fold_frame(series["extension"])
            run = MemberRun(obs, None, int(at.steps), fold, bool(at.failed))
            out.append(RampRun(ramp, run, m, stop))
        return out
