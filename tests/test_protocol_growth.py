"""The growth-rate protocol: its checks (the runs themselves are the Fig. 2(a) quick
study, which goes through it)."""

import pytest

import rodsde as rs


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(low=0.1, high=0.01), "low \\(0.1\\) must be below high"),
        (dict(t_min=5.0), "t_min \\(5.0\\) must be below duration"),
        (dict(saves=1), "saves must be an integer >= 2"),
        (dict(rtol=0.0), "rtol must be finite and > 0"),
    ],
)
def test_bad_growth_runs_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        rs.GrowthRun(**fields)


def test_a_growth_run_is_deterministic():
    grid = rs.Grid(axes={"omega_ratio": [1.2]}, fixed={"temperature": 1.0})
    with pytest.raises(ValueError, match="the growth protocol is deterministic"):
        rs.SweepSpec(grid, rs.GrowthRun())
