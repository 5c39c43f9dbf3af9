"""Steady states at T = 0: the continuation logic on a stand-in for the runs, and one
short real run held at a twirling drive."""

import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs
import rodsde._steady as steady


class FakeRun(rs.SteadyRun):
    """Stands in for `SteadyRun` in the continuation: only the drive matters."""

    def __init__(self, omega=0.0, force=0.0, history=()):
        self.omega, self.force, self.history = omega, force, list(history)

    def copy(self):
        return FakeRun(self.omega, self.force, self.history)

    def set(self, *, omega=None, force=None):
        self.omega = self.omega if omega is None else omega
        self.force = self.force if force is None else force
        return self


@pytest.fixture
def fake_points(monkeypatch):
    # the branch folds for omega >= 0.62 (units of omega_c = 2)
    calls = []

    def point(run, chunks, max_chunks, tolerance):
        run.history.append(run.omega)
        calls.append((run.omega, chunks, max_chunks))
        return dict(omega=run.omega, force=run.force, folded=run.omega >= 0.62 * 2.0)

    monkeypatch.setattr(steady, "steady_point", point)
    return calls


def test_sweep_continues_and_stops(fake_points):
    start = FakeRun(omega=2.0)
    points, ends = rs.sweep(
        start, [1.6, 1.3, 1.0, 0.8], chunks=4, max_chunks=6, until=lambda p: not p["folded"]
    )
    # from the end state of the point before, stopping after the first that unfolds
    assert [p["omega"] for p in points] == [1.6, 1.3, 1.0]
    assert ends[-1].history == [1.6, 1.3, 1.0]
    assert start.history == [] and start.omega == 2.0  # the start run is left as it is
    assert all(c[1:] == (4, 6) for c in fake_points)
    forces, _ = rs.sweep(start, [0.5, -0.5], param="force", chunks=4)
    assert [p["force"] for p in forces] == [0.5, -0.5]
    assert all(p["omega"] == 2.0 for p in forces)


def test_continue_branch(fake_points):
    seen = []
    points, runs = rs.continue_branch(
        FakeRun(),
        2.0,
        1.1,
        up=(1.2, 1.3),
        down=(1.0, 0.8, 0.6, 0.4),
        chunks=4,
        max_chunks=8,
        refine_step=0.05,
        progress=seen.append,
    )
    ratios = [p["omega_ratio"] for p in points]
    # down stops at the first unfolded ratio, 0.6; the refinement restarts from 0.8, with
    # twice the chunks, and goes no further than 0.6 + step / 2
    assert ratios == sorted(ratios)
    assert sorted(ratios) == sorted([1.1, 1.2, 1.3, 1.0, 0.8, 0.6, 0.75, 0.7, 0.65])
    assert len(seen) == len(points)
    assert runs[1.3].history == [2.2, 2.4, 2.6]
    assert runs[0.65].history == [2.2, 2.0, 1.6, 1.5, 1.4, 1.3]
    assert [c[1:] for c in fake_points[-3:]] == [(8, 8)] * 3
    assert not any(p["folded"] for p in points if p["omega_ratio"] < 0.62)


def test_continue_branch_without_refinement(fake_points):
    points, _ = rs.continue_branch(FakeRun(), 2.0, 1.1, down=(0.7, 0.5, 0.3), chunks=2)
    assert [p["omega_ratio"] for p in points] == [0.5, 0.7, 1.1]


@pytest.mark.slow  # about a minute, mostly compiling the sliding-base solves
def test_twirling_rod_held_steady():
    # Below omega_c on a sliding base a small arc decays back to the straight twirling
    # rod: next to no thrust (V ~ R^2, R/L ~ 0.01), the torque of rigid rotation, no fold.
    params = rs.ReducedParameters.from_omega_ratio(6, 10.0, 0.5)
    rod = rs.Rod.from_reduced(params, base="axial", hydrodynamics=False)
    run = rs.SteadyRun(rod, rs.twirling_state(rod, rs.arc(rod, 0.05)), 0.5, saves_per_chunk=20)
    p = rs.steady_point(run, 2, 3)
    assert 2 <= p["chunks"] <= 3 and run.t == pytest.approx(0.5 * p["chunks"])
    assert abs(p["velocity"]) < 1e-3
    assert p["velocity_from_displacement"] == pytest.approx(p["velocity"], rel=0.05)
    assert p["torque"] == pytest.approx(float(rs.twirling_torque(rod)), rel=1e-4)
    assert p["omega"] == pytest.approx(params.omega) and p["force"] == 0.0
    assert not p["folded"] and p["extension"] > 0
    assert p["samples"] >= 10 and p["steps"] > 0
    # the force on the base along -x drags the rod backwards, at the straight rod's
    # axial mobility
    pulled = run.copy().set(force=0.1)
    assert float(pulled.rod.external_force) == -0.1
    series = pulled.advance(1)
    assert set(series) >= {"t", "x1", "base_velocity", "base_torque", "extension"}
    assert series["t"].shape == (20,) and series["t"][0] > run.t
    v = series["base_velocity"][-1]
    assert v == pytest.approx(-0.1 * rs.axial_mobility(rod), rel=1e-2)
    assert run.t < pulled.t  # the copy moved on, not the original
    with pytest.raises(RuntimeError, match="did not fold"):
        rs.run_until_folded(run.copy(), max_chunks=1)
    assert np.all(np.isfinite(np.asarray(jnp.asarray(run.y))))


def test_onset_summary_of_a_synthetic_fold():
    # R/L grows from 1 % at 0.1 / tau0 and reaches 0.05 at frame 81; the base stands still
    # before (velocity exactly 0) and swims at 2 a/tau0 after; the end passes behind the
    # base at frame 120
    n = 10
    t = np.arange(200) * 0.25
    radius = n * 0.01 * np.exp(0.08 * t)
    first = int(np.argmax(radius / n >= rs.STRAIGHT_RADIUS))
    series = dict(
        t=t,
        x1=np.zeros_like(t),
        extension=np.where(np.arange(200) >= 120, -0.4, 1.0),
        end_radius=radius,
        base_velocity=np.where(np.arange(200) >= first, 2.0, 0.0),
    )
    onset = rs.onset_summary(series, n)
    assert onset["twirling_velocity"] == 0.0 and onset["twirling_velocity_stderr"] == 0.0
    assert onset["twirling_window"] == t[first - 1]
    assert onset["fold_time"] == t[120]
    assert onset["end_radius_over_length"] == pytest.approx(radius / n, rel=1e-15)
