"""What a sweep does at each point: a deterministic run to a stopping rule, a thermal
hold, or a ladder of steady levels carrying the state from one to the next.

Each protocol says which outputs it returns (name, extra dimensions, type, units) and
computes them for a `RunParameters`. Times are in tau0, or in 1/omega_c (eq. 6 of the
point) with `time_unit="omega_c"`, so that one protocol fits rods of any stiffness.
"""

import abc
import dataclasses
import math
from collections.abc import Sequence

import jax
import numpy as np

from ._ensemble import FoldStop, Member, run_ensemble
from ._follow import follow, StopRule
from ._parameters import check, RunParameters
from ._run import choose_thermal_step
from ._solve import jacobian_interval
from ._solvers import check_thermal_scheme, thermal_solver
from ._states import classify, FOLD_EXTENSION, OVERWHIRLING, TWIRLING
from ._steady import steady_point, SteadyRun
from ._validate import is_integer, is_number


__all__ = ["AbstractProtocol", "RunToStop", "ThermalHold", "Ladder", "Output", "TIME_UNITS"]

TIME_UNITS = ("tau0", "omega_c")


@dataclasses.dataclass(frozen=True)
class Output:
    """One output of a protocol at every point: its extra `dims` (after the grid's), its
    NumPy `dtype` (`"f8"`, `"i8"`, `"bool"` or `"str"`), `units` and `long_name`."""

    dims: tuple[str, ...]
    dtype: str
    units: str
    long_name: str


_SERIES = {
    "series_time": ("tau0", "time of the saved frame"),
    "series_end_radius_over_length": ("1", "R/L at the saved frame"),
    "series_extension": ("1", "(x_end - x_base)/L at the saved frame"),
    "series_chi": ("rad/tau0", "crankshaft frequency at the saved frame"),
    "series_base_torque": ("k_BT", "torque on the driven bond at the saved frame"),
}


def _positive(name, value):
    if not (is_number(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}.")


def _count(name, value, minimum=1):
    # Counts set array sizes and loop lengths, so a Python int (not 3.0) is required.
    if not (isinstance(value, int) and is_integer(value, minimum)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}.")


def _time_unit(value):
    if value not in TIME_UNITS:
        raise ValueError(f"time_unit must be one of {', '.join(TIME_UNITS)}, got {value!r}.")


class AbstractProtocol(abc.ABC):
    """What is done at each point of a sweep. Concrete protocols are frozen dataclasses."""

    kind: str  # its name in a spec file
    batchable: bool = False  # whether points of equal shape can run as one vmapped batch
    # Fields added after stores of the protocol were made: left out of the spec (and so of
    # its hash) while at their defaults, so that those stores are continued.
    added_fields: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        """The protocol's fields as a spec holds them (`rodsde.SweepSpec.to_dict`)."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        return {
            k: v
            for k, v in dataclasses.asdict(self).items()
            if not (k in self.added_fields and v == defaults[k])
        }

    @abc.abstractmethod
    def outputs(self) -> dict[str, Output]:
        """The outputs at each point, by name."""

    @abc.abstractmethod
    def extra_dims(self) -> dict[str, int]:
        """Sizes of the dimensions the outputs add to the grid's."""

    def extra_coords(self) -> dict[str, tuple[str, list]]:
        """Coordinates along the extra dimensions: name -> (dim, values)."""
        return {}

    def check_point(self, point: RunParameters) -> None:
        """Refuse a point this protocol cannot run (a `ValueError` naming why)."""

    @abc.abstractmethod
    def run(self, points: Sequence[RunParameters]) -> list[dict]:
        """The outputs at each of `points` (one dict of NumPy values per point, in order);
        raises if they cannot be computed."""


def _time_scale(unit: str, point: RunParameters) -> float:
    return 1.0 if unit == "tau0" else 1.0 / point.reduced().omega_c_theory


def _steady_settings(protocol) -> None:
    """The settings of a protocol that averages steady states (`rodsde.steady_point`):
    `chunk_time`, `chunks`, `max_chunks`, `tolerance`, `saves_per_chunk`, `time_unit`."""
    _positive("chunk_time", protocol.chunk_time)
    _count("chunks", protocol.chunks)
    if protocol.max_chunks is not None:
        _count("max_chunks", protocol.max_chunks, protocol.chunks)
    _positive("tolerance", protocol.tolerance)
    _count("saves_per_chunk", protocol.saves_per_chunk)
    _time_unit(protocol.time_unit)


def _deterministic(name: str, point: RunParameters) -> None:
    if point.temperature != 0:
        raise ValueError(
            f"the {name} protocol is deterministic: temperature must be 0, "
            f"got {point.temperature!r}."
        )


@dataclasses.dataclass(frozen=True)
class RunToStop(AbstractProtocol):
    """A zero-temperature run (`rodsde.follow`, turning with the rod once bent) until a
    stopping rule decides its fate, or `t_max`.

    - `t_max`, `chunk_time`: longest duration and chunk length, in `time_unit`
      (`"tau0"`, or `"omega_c"`: units of 1/omega_c of eq. (6) at the point).
    - `straightened`, `folded_chunks`, `steady`: the `rodsde.StopRule` (`None` drops a
      rule).
    - `saves_per_chunk`, `rtol`, `atol`: as in `rodsde.follow`.
    - `keep_series`: also return R/L, the extension, chi and M at every saved frame,
      along a dimension `frame` (NaN after the run stopped).

    Outputs: `state` (twirling if it straightened, overwhirling if it folded or settled,
    else `rodsde.classify` of the last frame), `decided`, `stop`, `t_end` (tau0),
    `end_radius_over_length`, `extension`, `base_torque` (last frame), `chi` (mean over
    the last chunk, rad/tau0), `fold_time` (first saved frame with the end behind the
    base, tau0; NaN if none), `steps`, `n_chunks`.
    """

    t_max: float
    chunk_time: float
    time_unit: str = "tau0"
    straightened: float | None = 0.01
    folded_chunks: int | None = 2
    steady: float | None = None
    saves_per_chunk: int = 1
    rtol: float = 1e-6
    atol: float = 1e-6
    keep_series: bool = False
    kind = "run"

    def __post_init__(self):
        _positive("t_max", self.t_max)
        _positive("chunk_time", self.chunk_time)
        _time_unit(self.time_unit)
        _count("saves_per_chunk", self.saves_per_chunk)
        _positive("rtol", self.rtol)
        _positive("atol", self.atol)
        self.stop_rule()  # checks the rule
        if self.chunk_time > self.t_max:
            raise ValueError(
                f"chunk_time ({self.chunk_time!r}) must not exceed t_max ({self.t_max!r})."
            )

    def stop_rule(self) -> StopRule:
        return StopRule(self.straightened, self.folded_chunks, self.steady)

    @property
    def frames(self) -> int:
        return max(1, round(self.t_max / self.chunk_time)) * self.saves_per_chunk + 1

    def outputs(self):
        out = dict(
            state=Output((), "str", "1", "twirling, overwhirling or transient"),
            decided=Output((), "bool", "1", "whether a stopping rule decided the state"),
            stop=Output((), "str", "1", "why the run ended (rodsde.Chunk.stop)"),
            t_end=Output((), "f8", "tau0", "time reached"),
            end_radius_over_length=Output((), "f8", "1", "R/L at the end"),
            extension=Output((), "f8", "1", "(x_end - x_base)/L at the end"),
            base_torque=Output((), "f8", "k_BT", "torque on the driven bond at the end"),
            chi=Output((), "f8", "rad/tau0", "crankshaft frequency, mean of the last chunk"),
            fold_time=Output((), "f8", "tau0", "first time the end was behind the base"),
            steps=Output((), "i8", "1", "solver steps"),
            n_chunks=Output((), "i8", "1", "chunks integrated"),
        )
        if self.keep_series:
            out.update({k: Output(("frame",), "f8", *v) for k, v in _SERIES.items()})
        return out

    def extra_dims(self):
        return {"frame": self.frames} if self.keep_series else {}

    def check_point(self, point):
        _deterministic("run", point)

    def run(self, points):
        return [self._one(p) for p in points]

    def _one(self, point: RunParameters) -> dict:
        rod = point.rod()
        scale = _time_scale(self.time_unit, point)
        steps, frames = 0, []
        for c in follow(
            rod,
            point.initial_state(rod),
            duration=self.t_max * scale,
            chunk_time=self.chunk_time * scale,
            saves_per_chunk=self.saves_per_chunk,
            stop=self.stop_rule(),
            rtol=self.rtol,
            atol=self.atol,
        ):
            if c.failed:
                raise RuntimeError(f"chunk {c.index} failed (solver result: {c.result}).")
            steps += c.num_steps
            obs = c.observables
            frames.append(
                np.stack(
                    [c.ts, obs.end_radius / rod.n_bonds, obs.extension, obs.chi, obs.base_torque]
                )
            )
        chi_last = float(np.mean(frames[-1][3]))
        frames = np.concatenate(frames, axis=1)
        t, radius, ext = frames[0], frames[1], frames[2]
        if c.stop == "straightened":
            state = TWIRLING
        elif c.stop in ("folded", "steady"):
            state = OVERWHIRLING
        else:
            state = classify(float(ext[-1]), float(radius[-1]))
        folded = np.flatnonzero(ext < FOLD_EXTENSION)
        out = dict(
            state=state,
            decided=c.stop in ("straightened", "folded", "steady"),
            stop=str(c.stop),
            t_end=float(t[-1]),
            end_radius_over_length=float(radius[-1]),
            extension=float(ext[-1]),
            base_torque=float(frames[4][-1]),
            chi=chi_last,
            fold_time=float(t[folded[0]]) if len(folded) else math.nan,
            steps=steps,
            n_chunks=c.index + 1,
        )
        if self.keep_series:
            padded = np.full((len(_SERIES), self.frames), np.nan)
            padded[:, : frames.shape[1]] = frames
            out.update(zip(_SERIES, padded))
        return out


@dataclasses.dataclass(frozen=True)
class ThermalHold(AbstractProtocol):
    """A thermal run held at the point's drive (`rodsde.run_ensemble`, the noise keyed on
    the point's `seed`); points of equal shape can run side by side as one vmapped batch.

    - `t_end`: duration, in `time_unit`; `saves` frames are saved, `chunks` compiled
      chunks (`saves` a multiple of `chunks`).
    - `dt`, `dt_safety`, `scheme`: the step (`None`: `rodsde.choose_thermal_step`),
      rounded down so that a whole number of steps falls between saves.
    - `jacobian_every`: steps the implicit scheme keeps its Jacobian for (`None`: 1;
      `rodsde.jacobian_interval`).
    - `stop_on_fold`: end a member once it folds (`rodsde.FoldStop`).
    - `keep_series`: also return the saved frames along `frame` (NaN after a stop).

    Outputs: the means over the second half of the saved frames of
    `end_radius_over_length`, `extension`, `chi` (rad/tau0) and `base_torque` (k_BT),
    `state` (`rodsde.classify` of the mean extension and R/L), `fold_time` (tau0, NaN if
    it did not fold), `dt` (tau0), `steps`, and `diverged` (a non-finite state ended it).
    """

    t_end: float
    saves: int = 100
    chunks: int = 10
    time_unit: str = "tau0"
    dt: float | None = None
    dt_safety: float = 0.5
    scheme: str = "implicit"
    jacobian_every: int | None = None
    stop_on_fold: bool = False
    keep_series: bool = False
    kind = "hold"
    batchable = True

    def __post_init__(self):
        _positive("t_end", self.t_end)
        _count("saves", self.saves)
        _count("chunks", self.chunks)
        _time_unit(self.time_unit)
        if self.saves % self.chunks:
            raise ValueError(f"saves ({self.saves}) must be a multiple of chunks ({self.chunks}).")
        if self.dt is not None:
            _positive("dt", self.dt)
        if not (isinstance(self.dt_safety, int | float) and 0 < self.dt_safety <= 1):
            raise ValueError(f"dt_safety must be in (0, 1], got {self.dt_safety!r}.")
        check_thermal_scheme(self.scheme, self.jacobian_every)

    def outputs(self):
        out = dict(
            state=Output((), "str", "1", "state of the mean extension and R/L"),
            end_radius_over_length=Output((), "f8", "1", "mean R/L, second half"),
            extension=Output((), "f8", "1", "mean extension, second half"),
            chi=Output((), "f8", "rad/tau0", "mean crankshaft frequency, second half"),
            base_torque=Output((), "f8", "k_BT", "mean torque on the driven bond"),
            fold_time=Output((), "f8", "tau0", "time the fold was detected (FoldStop)"),
            dt=Output((), "f8", "tau0", "thermal step"),
            steps=Output((), "i8", "1", "steps taken"),
            diverged=Output((), "bool", "1", "a non-finite state ended the run"),
        )
        if self.keep_series:
            out.update({k: Output(("frame",), "f8", *v) for k, v in _SERIES.items()})
        return out

    def extra_dims(self):
        return {"frame": self.saves} if self.keep_series else {}

    def check_point(self, point):
        if point.temperature <= 0:
            raise ValueError(
                f"the hold protocol is thermal: temperature must be > 0, got {point.temperature!r}."
            )
        if self.scheme == "implicit" and self.dt is not None:  # else checked once it is chosen
            jacobian_interval(point.rod(), self.jacobian_every, self.dt)

    def _member(self, point: RunParameters):
        rod = point.rod()
        y0 = point.initial_state(rod)
        t_end = self.t_end * _time_scale(self.time_unit, point)
        dt = choose_thermal_step(rod, y0, self.scheme, self.dt, self.dt_safety).dt
        save_every = max(1, math.ceil(t_end / (dt * self.saves)))
        steps = self.saves * save_every
        member = Member(rod, y0, jax.random.PRNGKey(point.seed), t_end / steps, steps)
        return member, save_every

    def run(self, points):
        built = [self._member(p) for p in points]
        # One vmapped ensemble per group of equal step counts.
        groups: dict[tuple[int, int], list[int]] = {}
        for i, (m, every) in enumerate(built):
            groups.setdefault((m.steps, every), []).append(i)
        out: list[dict] = [{}] * len(points)
        stop = FoldStop() if self.stop_on_fold else None
        for (steps, every), members in groups.items():
            runs = run_ensemble(
                [built[i][0] for i in members],
                chunk_steps=steps // self.chunks,
                save_every=every,
                solver=thermal_solver(
                    self.scheme,
                    jacobian_interval(
                        built[members[0]][0].rod,
                        self.jacobian_every,
                        max(built[i][0].dt for i in members),
                    ),
                ),
                stop=stop,
            )
            for i, r in zip(members, runs):
                out[i] = self._reduce(built[i][0], r)
        return out

    def _reduce(self, member, r) -> dict:
        obs, n = r.observables, member.rod.n_bonds
        series = np.stack([obs.time, obs.end_radius / n, obs.extension, obs.chi, obs.base_torque])
        half = series[:, series.shape[1] // 2 :]
        means = np.mean(half, axis=1) if half.shape[1] else np.full(5, np.nan)
        out = dict(
            state=classify(float(means[2]), float(means[1])),
            end_radius_over_length=float(means[1]),
            extension=float(means[2]),
            chi=float(means[3]),
            base_torque=float(means[4]),
            fold_time=math.nan if r.fold_frame is None else float(obs.time[r.fold_frame]),
            dt=float(member.dt),
            steps=int(r.steps),
            diverged=bool(r.failed),
        )
        if self.keep_series:
            padded = np.full((len(_SERIES), self.saves), np.nan)
            padded[:, : series.shape[1]] = series
            out.update(zip(_SERIES, padded))
        return out


LADDER_PARAMETERS = ("omega_ratio", "external_force")


@dataclasses.dataclass(frozen=True)
class Ladder(AbstractProtocol):
    """A zero-temperature ladder: from the point's initial state, set `param`
    (`"omega_ratio"` or `"external_force"`) to each of `levels` in turn, each from the
    end state of the level before, and average the steady state there
    (`rodsde.sweep`, `rodsde.steady_point`).

    - `chunk_time` (in `time_unit`), `chunks`, `max_chunks`, `tolerance`,
      `saves_per_chunk`: as in `rodsde.SteadyRun` and `rodsde.steady_point`.
    - `restart_alpha` (rad; `param="omega_ratio"` only): a level that would start from
      a twirling rod (the level before ended twirling, `rodsde.classify`) starts
      instead, at t = 0, from the arc of that angle with the twirling twist profile at
      its drive, since without noise a straight rod never leaves twirling; only on the
      first `restart_levels` levels (default: all).

    A ladder is one point, written when its last level ends; a sweep over `param` of
    `rodsde.Steady` points with `carry` (and `restart_twirling`) is the same continuation
    with every level stored as it ends.

    Outputs along a dimension `level` (with the coordinate `param`): `state`
    (`rodsde.classify` of the mean extension and R/L), `chi` (rad/tau0), `torque`
    (k_BT), `velocity` (a/tau0), `end_radius_over_length`, `extension`, `folded`,
    `settled`, `steps`.
    """

    levels: Sequence[float]
    chunk_time: float
    chunks: int
    param: str = "omega_ratio"
    time_unit: str = "tau0"
    max_chunks: int | None = None
    tolerance: float = 1e-4
    saves_per_chunk: int = 50
    restart_alpha: float | None = None
    restart_levels: int | None = None
    kind = "ladder"

    def __post_init__(self):
        object.__setattr__(self, "levels", tuple(self.levels))
        if not self.levels:
            raise ValueError("levels must not be empty.")
        if self.param not in LADDER_PARAMETERS:
            raise ValueError(
                f"param must be one of {', '.join(LADDER_PARAMETERS)}, got {self.param!r}."
            )
        object.__setattr__(self, "levels", tuple(check(self.param, v) for v in self.levels))
        _steady_settings(self)
        if self.restart_alpha is not None:
            check("alpha", self.restart_alpha)
            if self.param != "omega_ratio":
                raise ValueError("restart_alpha needs param = 'omega_ratio'.")
        if self.restart_levels is not None:
            _count("restart_levels", self.restart_levels, 0)

    def outputs(self):
        def level(dtype, units, name):
            return Output(("level",), dtype, units, name)

        return dict(
            state=level("str", "1", "state of the mean extension and R/L"),
            chi=level("f8", "rad/tau0", "mean crankshaft frequency"),
            torque=level("f8", "k_BT", "mean torque on the driven bond"),
            velocity=level("f8", "a/tau0", "mean base velocity"),
            end_radius_over_length=level("f8", "1", "mean R/L"),
            extension=level("f8", "1", "mean extension"),
            folded=level("bool", "1", "the free end behind the base over the last chunk"),
            settled=level("bool", "1", "the mean velocity settled within tolerance"),
            steps=level("i8", "1", "solver steps"),
        )

    def extra_dims(self):
        return {"level": len(self.levels)}

    def extra_coords(self):
        return {self.param: ("level", list(self.levels))}

    def check_point(self, point):
        _deterministic("ladder", point)

    def run(self, points):
        return [self._one(p) for p in points]

    def _one(self, point: RunParameters) -> dict:
        rod = point.rod()
        scale = _time_scale(self.time_unit, point)
        chunk_time = self.chunk_time * scale
        run = SteadyRun(rod, point.initial_state(rod), chunk_time, self.saves_per_chunk)
        if self.param == "omega_ratio":
            omega_c = point.reduced().omega_c_theory
            values, name = [r * omega_c for r in self.levels], "omega"
        else:
            values, name = list(self.levels), "force"
        restart = len(self.levels) if self.restart_levels is None else self.restart_levels
        levels = []
        for k, (ratio, value) in enumerate(zip(self.levels, values)):
            if self.restart_alpha is not None and k < restart and k > 0:
                last = levels[-1]
                if classify(last["extension"], last["end_radius_over_length"]) == TWIRLING:
                    arc = dataclasses.replace(
                        point, omega_ratio=ratio, shape="twirling_arc", alpha=self.restart_alpha
                    )
                    rod = arc.rod()
                    run = SteadyRun(rod, arc.initial_state(rod), chunk_time, self.saves_per_chunk)
            run.set(**{name: value})
            levels.append(steady_point(run, self.chunks, self.max_chunks, self.tolerance))
        states = [classify(p["extension"], p["end_radius_over_length"]) for p in levels]
        out = {"state": np.array(states, dtype=object)}
        for key in ("chi", "torque", "velocity", "end_radius_over_length", "extension"):
            out[key] = np.array([p[key] for p in levels], dtype=float)
        for key in ("folded", "settled"):
            out[key] = np.array([p[key] for p in levels], dtype=bool)
        out["steps"] = np.array([p["steps"] for p in levels], dtype=np.int64)
        return out
