import dataclasses

import pytest

import rodsde as rs


def test_outputs_and_their_extra_dimensions():
    run = rs.RunToStop(t_max=60.0, chunk_time=5.0, saves_per_chunk=2, keep_series=True)
    assert run.extra_dims() == {"frame": 12 * 2 + 1}
    outputs = run.outputs()
    assert outputs["state"] == rs.Output((), "str", "1", "twirling, overwhirling or transient")
    assert outputs["series_extension"].dims == ("frame",)
    assert "series_extension" not in rs.RunToStop(60.0, 5.0).outputs()
    assert rs.RunToStop(60.0, 5.0).extra_dims() == {}
    hold = rs.ThermalHold(t_end=1.0, saves=20, chunks=4, keep_series=True)
    assert hold.extra_dims() == {"frame": 20} and hold.batchable
    ladder = rs.Ladder([1.0, 1.2, 1.1], chunk_time=1.0, chunks=2)
    assert ladder.extra_dims() == {"level": 3}
    assert ladder.extra_coords() == {"omega_ratio": ("level", [1.0, 1.2, 1.1])}
    assert all(o.dims == ("level",) for o in ladder.outputs().values())
    for protocol in (run, hold, ladder):
        assert all(o.dtype in ("f8", "i8", "bool", "str") for o in protocol.outputs().values())
        with pytest.raises(dataclasses.FrozenInstanceError):
            protocol.kind = "other"


def test_points_a_protocol_cannot_run_are_refused():
    thermal, cold = rs.RunParameters(temperature=1.0), rs.RunParameters()
    with pytest.raises(ValueError, match="the run protocol is deterministic: temperature"):
        rs.RunToStop(10.0, 5.0).check_point(thermal)
    with pytest.raises(ValueError, match="the ladder protocol is deterministic"):
        rs.Ladder([1.0], 1.0, 2).check_point(thermal)
    with pytest.raises(ValueError, match="the hold protocol is thermal: temperature must be > 0"):
        rs.ThermalHold(1.0).check_point(cold)
    rs.RunToStop(10.0, 5.0).check_point(cold)
    rs.ThermalHold(1.0).check_point(thermal)


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: rs.RunToStop(0.0, 5.0), "t_max must be finite and > 0, got 0.0"),
        (lambda: rs.RunToStop(10.0, 20.0), r"chunk_time \(20.0\) must not exceed t_max"),
        (lambda: rs.RunToStop(10.0, 5.0, time_unit="s"), "time_unit must be one of tau0"),
        (lambda: rs.RunToStop(10.0, 5.0, saves_per_chunk=0), "saves_per_chunk must be an"),
        (lambda: rs.ThermalHold(1.0, saves=10, chunks=3), r"saves \(10\) must be a multiple"),
        (lambda: rs.ThermalHold(1.0, dt_safety=2.0), r"dt_safety must be in \(0, 1\]"),
        (lambda: rs.ThermalHold(1.0, scheme="rk4"), "scheme must be one of explicit, implicit"),
        (lambda: rs.ThermalHold(1.0, jacobian_every=0), "jacobian_every must be an integer >= 1"),
        (
            lambda: rs.ThermalHold(1.0, scheme="explicit", jacobian_every=0),
            "jacobian_every must be an integer >= 1",
        ),
        (lambda: rs.Ladder([], 1.0, 2), "levels must not be empty"),
        (lambda: rs.Ladder([1.0], 1.0, 2, param="kT"), "param must be one of omega_ratio"),
        (lambda: rs.Ladder([1.0], 1.0, 0), "chunks must be an integer >= 1, got 0"),
        (lambda: rs.Ladder([1.0], 1.0, 4, max_chunks=2), "max_chunks must be an integer >= 4"),
        (lambda: rs.Ladder([float("nan")], 1.0, 2), r"omega_ratio must be finite"),
    ],
)
def test_bad_protocols_are_refused_with_one_line(build, message):
    with pytest.raises(ValueError, match=message) as err:
        build()
    assert "\n" not in str(err.value)


def test_a_ladder_restarts_only_in_omega():
    with pytest.raises(ValueError, match="restart_alpha needs param = 'omega_ratio'"):
        rs.Ladder([1.0], 1.0, 2, param="external_force", restart_alpha=0.02)
    with pytest.raises(ValueError, match="alpha must be in"):
        rs.Ladder([1.0], 1.0, 2, restart_alpha=4.0)
