"""One steady state at zero temperature as a sweep protocol, from the point's own initial
shape or carried on from the end state of a neighbouring point (`rodsde.SweepSpec`'s
`carry`): a continuation whose every level is a point of the sweep.

Times in tau0 (or 1/omega_c with `time_unit="omega_c"`), frequencies in rad/tau0.
"""

import abc
import dataclasses
from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from ._parameters import RunParameters
from ._protocol import (
    _count,
    _deterministic,
    _steady_settings,
    _time_scale,
    AbstractProtocol,
    Output,
)
from ._relative_equilibrium import point_observables
from ._states import classify, TWIRLING
from ._steady import onset_summary, run_until_folded, steady_point, SteadyRun


__all__ = ["AbstractCarriedProtocol", "Steady"]


class AbstractCarriedProtocol(AbstractProtocol):
    """A protocol whose points can start from the end state of another point (a sweep
    with `carry`). `run` runs every point from its own initial state."""

    @abc.abstractmethod
    def run_from(
        self, point: RunParameters, state: np.ndarray | None
    ) -> tuple[dict, np.ndarray, bool]:
        """Run `point` from `state` (its initial shape if `None`). Returns the outputs,
        the end state, and whether the points carried on from this one should run."""

    def run(self, points: Sequence[RunParameters]) -> list[dict]:
        return [self.run_from(p, None)[0] for p in points]


_STEADY = {
    "chi": ("rad/tau0", "mean crankshaft frequency"),
    "chi_stderr": ("rad/tau0", "blocking standard error of chi"),
    "torque": ("k_BT", "mean torque on the driven bond"),
    "torque_stderr": ("k_BT", "blocking standard error of the torque"),
    "velocity": ("a/tau0", "mean base velocity V_par along +x"),
    "velocity_stderr": ("a/tau0", "blocking standard error of V_par"),
    "velocity_from_displacement": ("a/tau0", "base displacement over the window / its time"),
    "end_radius_over_length": ("1", "mean R/L"),
    "extension": ("1", "mean (x_end - x_base)/L"),
    "helicity": ("1", "helicity of the end shape"),
    "transient": ("tau0", "discarded start of the averaged run"),
    "duration": ("tau0", "length of the averaged run"),
}
# The series of `rodsde.onset_summary` kept as the outputs `onset_<key>`.
_ONSET = {
    "t": ("tau0", "time of the saved onset frame"),
    "x1": ("a", "lab x of the base bead at the saved onset frame"),
    "extension": ("1", "(x_end - x_base)/L at the saved onset frame"),
    "end_radius_over_length": ("1", "R/L at the saved onset frame"),
    "velocity": ("a/tau0", "base velocity at the saved onset frame"),
}


def _state_of(rod, y) -> str:
    """`rodsde.classify` of the state vector `y`."""
    p = point_observables(rod, y)
    return classify(p["extension"], p["end_radius"] / rod.n_bonds)


@dataclasses.dataclass(frozen=True)
class Steady(AbstractCarriedProtocol):
    """A zero-temperature steady state (`rodsde.SteadyRun`, `rodsde.steady_point`) at the
    point's drive and force, run from the point's initial shape or, in a sweep with
    `carry`, from the end state of the point it continues from.

    - `chunk_time` (in `time_unit`), `chunks`, `max_chunks`, `tolerance`,
      `saves_per_chunk`: as in `rodsde.SteadyRun` and `rodsde.steady_point`.
    - `onset_chunks`: a point that starts from its own initial shape (every point, or
      the root of a carried sweep) first runs until the free end has swung behind the
      base, for at most this many chunks (`rodsde.run_until_folded`; a rod that has not
      folded by then fails), then `settle_chunks` more, and keeps that onset
      (`rodsde.onset_summary`); `None`: no onset.
    - `stop_unfolded`: the points carried on from a point that ends unfolded are
      skipped (the continuation has left the folded branch).
    - `initial`: the state every point that is not carried on from another starts from,
      instead of its shape (e.g. an `end_state` of another sweep; its length must be
      the point's state size); such a point has no onset.
    - `restart_twirling`: a point carried on from a twirling state (`rodsde.classify` of
      that state's extension and R/L) starts from its own shape instead, with no onset:
      without noise a straight rod never leaves twirling, so a sweep up in omega from a
      small arc restarts from the arc at every level until one folds, and carries the
      folded state on from there.

    Outputs: `state` (`rodsde.classify` of the mean extension and R/L), the means with
    their blocking standard errors `chi`, `torque`, `velocity` (and
    `velocity_from_displacement`), `end_radius_over_length`, `extension`, `helicity`,
    `transient`, `duration`, `folded`, `settled`, `velocity_blocks_converged`,
    `samples`, `steps`; with
    `onset_chunks`, the onset's `fold_time`, `twirling_velocity` (and its stderr) and
    its saved frames along `onset_frame` (`onset_t`, `onset_x1`, `onset_extension`,
    `onset_end_radius_over_length`, `onset_velocity`; NaN after it ended, and at points
    carried on from another).
    """

    chunk_time: float
    chunks: int
    time_unit: str = "tau0"
    max_chunks: int | None = None
    tolerance: float = 1e-4
    saves_per_chunk: int = 50
    onset_chunks: int | None = None
    settle_chunks: int = 0
    stop_unfolded: bool = False
    initial: tuple[float, ...] | None = None
    restart_twirling: bool = False
    kind = "steady"
    added_fields = ("restart_twirling",)

    def __post_init__(self):
        _steady_settings(self)
        if self.onset_chunks is not None:
            _count("onset_chunks", self.onset_chunks)
        _count("settle_chunks", self.settle_chunks, 0)
        for name in ("stop_unfolded", "restart_twirling"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}.")
        if self.initial is not None:
            initial = np.asarray(self.initial, dtype=float)
            if initial.ndim != 1 or not np.all(np.isfinite(initial)):
                raise ValueError("initial must be a list of finite numbers (a state vector).")
            object.__setattr__(self, "initial", tuple(float(v) for v in initial))

    @property
    def onset_frames(self) -> int:
        return (self.onset_chunks + self.settle_chunks) * self.saves_per_chunk

    def outputs(self):
        out = dict(state=Output((), "str", "1", "state of the mean extension and R/L"))
        out.update({k: Output((), "f8", *v) for k, v in _STEADY.items()})
        out.update(
            folded=Output((), "bool", "1", "the free end behind the base over the last chunk"),
            settled=Output((), "bool", "1", "the mean velocity settled within tolerance"),
            velocity_blocks_converged=Output(
                (), "bool", "1", "the blocking standard error of V_par reached its plateau"
            ),
            samples=Output((), "i8", "1", "frames averaged"),
            steps=Output((), "i8", "1", "solver steps, onset included"),
        )
        if self.onset_chunks is not None:
            out.update(
                fold_time=Output((), "f8", "tau0", "first onset frame with the end behind"),
                twirling_velocity=Output((), "f8", "a/tau0", "V_par before the arc grew"),
                twirling_velocity_stderr=Output(
                    (), "f8", "a/tau0", "blocking standard error of twirling_velocity"
                ),
            )
            out.update(
                {f"onset_{k}": Output(("onset_frame",), "f8", *v) for k, v in _ONSET.items()}
            )
        return out

    def extra_dims(self):
        return {"onset_frame": self.onset_frames} if self.onset_chunks is not None else {}

    def check_point(self, point):
        _deterministic("steady", point)
        if self.initial is not None:
            size = point.rod().state_size
            if len(self.initial) != size:
                raise ValueError(
                    f"initial has {len(self.initial)} values; the state at bonds = "
                    f"{point.bonds}, base = {point.base} has {size}."
                )

    def run_from(self, point, state):
        rod = point.rod()
        chunk_time = self.chunk_time * _time_scale(self.time_unit, point)
        from_shape = state is None and self.initial is None
        if state is None:
            state = self.initial
        elif self.restart_twirling and _state_of(rod, state) == TWIRLING:
            state = None  # from the point's own shape, with no onset
        y = point.initial_state(rod) if state is None else jnp.asarray(state, dtype=float)
        run = SteadyRun(rod, y, chunk_time, self.saves_per_chunk)
        out = {}
        if self.onset_chunks is not None:
            out.update(fold_time=np.nan, twirling_velocity=np.nan)
            out.update(twirling_velocity_stderr=np.nan)
            out.update({f"onset_{k}": np.full(self.onset_frames, np.nan) for k in _ONSET})
            if from_shape:
                series = run_until_folded(run, self.onset_chunks, self.settle_chunks)
                onset = onset_summary(series, rod.n_bonds)
                for key in ("fold_time", "twirling_velocity", "twirling_velocity_stderr"):
                    out[key] = onset[key]
                for key in _ONSET:
                    values = np.asarray(onset[key], dtype=float)
                    out[f"onset_{key}"][: len(values)] = values
        onset_steps = run.steps
        p = steady_point(run, self.chunks, self.max_chunks, self.tolerance)
        out["state"] = classify(p["extension"], p["end_radius_over_length"])
        out.update({k: p[k] for k in _STEADY})
        out.update(folded=p["folded"], settled=p["settled"], samples=p["samples"])
        out["velocity_blocks_converged"] = p["velocity_blocks_converged"]
        out["steps"] = p["steps"] + onset_steps
        # The co-rotating angles are relative to the drive's phase: a point carried on from
        # this one starts at t = 0 from them, all material frames turned about their
        # tangents by the same angle, which an isotropic rod does not feel.
        return out, np.asarray(run.y), p["folded"] or not self.stop_unfolded
