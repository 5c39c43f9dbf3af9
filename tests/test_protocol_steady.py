"""The steady protocol and carried sweeps: a continuation whose levels are sweep points.

One carried sweep (N = 8 on a sliding base, on worker threads of this process) is run
once for the module: a root at 1.6 omega_c that folds from its arc, the branch up to 2.0
and down to 1.0 and 0.6, where it unfolds, and 0.4 below it, which is then skipped.
"""

import dataclasses

import numpy as np
import pytest

import rodsde as rs


N, RATIOS, ROOT = 8, [0.4, 0.6, 1.0, 1.6, 2.0], 1.6
CHUNK = N**3 / 1e3 / 54  # tau0, as in the Fig. 2 study


class Interrupted(Exception):
    pass


def _spec(**protocol):
    grid = rs.Grid(
        axes=dict(omega_ratio=RATIOS),
        fixed=dict(bonds=N, persistence=1e3, base="axial", shape="twirling_arc", alpha=0.05),
    )
    steady = rs.Steady(CHUNK, 4, onset_chunks=80, settle_chunks=4, stop_unfolded=True, **protocol)
    return rs.SweepSpec(grid, steady, name="carried", carry={"omega_ratio": ROOT})


@pytest.fixture(scope="module")
def carried(tmp_path_factory):
    store = tmp_path_factory.mktemp("carried") / "sweep.zarr"
    return rs.run_sweep(_spec(), store, workers=1, processes=False)


def _at(ds, ratio):
    return ds.sel(omega_ratio=ratio)


def test_each_point_is_the_continued_run(carried):
    # The root is the onset and steady point of one SteadyRun, to the bit; a point carried
    # on from it is the run continued there at the new drive (`SteadyRun.set`), up to the
    # restart of its clock (measured 5e-5 relative at 2.0, 7e-6 at 1.0; the steady
    # means' standard errors are ~2e-3 relative).
    point = rs.RunParameters(
        bonds=N, persistence=1e3, base="axial", shape="twirling_arc", alpha=0.05,
        omega_ratio=ROOT,
    )  # fmt: skip
    rod = point.rod()
    run = rs.SteadyRun(rod, point.initial_state(rod), CHUNK, 50)
    onset = rs.onset_summary(rs.run_until_folded(run, 80, 4), N)
    root = rs.steady_point(run, 4)
    assert float(_at(carried, ROOT).velocity) == root["velocity"]
    assert float(_at(carried, ROOT).fold_time) == onset["fold_time"]
    np.testing.assert_array_equal(_at(carried, ROOT).end_state, np.asarray(run.y))
    omega_c = point.reduced().omega_c_theory
    for ratio in (2.0, 1.0):
        continued = rs.steady_point(run.copy().set(omega=ratio * omega_c), 4)
        for key in ("velocity", "chi", "torque"):
            assert float(_at(carried, ratio)[key]) == pytest.approx(continued[key], rel=1e-3)


def test_the_branch_ends_where_the_rod_unfolds(carried):
    assert carried.status.values.tolist() == [3, 1, 1, 1, 1]
    assert carried.folded.values.tolist() == [False, False, True, True, True]
    assert "the point it carries on from ended off the branch" in str(_at(carried, 0.4).error)
    assert carried.carries_on.values.tolist() == [False, False, True, True, True]
    # the onset only at the root: the carried points start folded
    assert np.isnan(carried.fold_time.values).tolist() == [True, True, True, False, True]
    assert np.all(carried.velocity.sel(omega_ratio=[1.0, 1.6, 2.0]) > 0)


def test_an_interrupted_carried_sweep_resumes_to_the_same_dataset(carried, tmp_path):
    # Interrupted after the root and one more point: the rest start from the stored end
    # states, and the dataset is the uninterrupted one.
    store, seen = tmp_path / "sweep.zarr", []

    def interrupt(report):
        seen.append(report)
        if len(seen) == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        rs.run_sweep(_spec(), store, workers=1, processes=False, progress=interrupt)
    assert (rs.open_sweep(store).status.values == 1).sum() == 2
    ds = rs.run_sweep(_spec(), store, workers=1, processes=False)
    for name in ("status", "velocity", "chi", "end_state", "state", "error", "onset_x1"):
        assert ds[name].equals(carried[name]), name


def test_a_sweep_of_steady_points_starts_from_a_given_state(carried):
    # `initial`: the roots start from a stored end state instead of their shape, without
    # an onset; from the root's own end state, the same steady point as the point
    # carried on from it.
    end = tuple(_at(carried, ROOT).end_state.values)
    grid = rs.Grid(axes=dict(omega_ratio=[2.0]), fixed=dict(bonds=N, persistence=1e3, base="axial"))
    spec = rs.SweepSpec(grid, rs.Steady(CHUNK, 4, initial=end), name="from")
    outputs, state, carries_on = spec.protocol.run_from(spec.grid.point((0,)), None)
    assert outputs["velocity"] == float(_at(carried, 2.0).velocity)
    assert carries_on and state.shape == (len(end),)


def test_a_point_carried_on_from_a_twirling_state_can_restart_from_its_shape(carried):
    # `restart_twirling`: from a twirling rod (the arc at 0.6, R/L = 0.025), the point at
    # 1.0 starts from its own arc (the same run as from no state; without the option it
    # differs); from the folded rod of the root, the point at 2.0 carries it on as
    # without the option.
    point = rs.RunParameters(
        bonds=N, persistence=1e3, base="axial", shape="twirling_arc", alpha=0.05
    )  # fmt: skip
    restart = rs.Steady(CHUNK, 4, restart_twirling=True)
    at = {r: dataclasses.replace(point, omega_ratio=r) for r in (0.6, 1.0, 2.0)}
    twirling = np.asarray(at[0.6].initial_state(at[0.6].rod()))
    out, _, _ = restart.run_from(at[1.0], twirling)
    shape, _, _ = rs.Steady(CHUNK, 4).run_from(at[1.0], None)
    carried_on, _, _ = rs.Steady(CHUNK, 4).run_from(at[1.0], twirling)
    assert out["velocity"] == shape["velocity"] and out["chi"] == shape["chi"]
    assert out["torque"] != carried_on["torque"]
    out, _, _ = restart.run_from(at[2.0], _at(carried, ROOT).end_state.values)
    assert out["velocity"] == float(_at(carried, 2.0).velocity)


def test_options_added_later_leave_the_spec_and_its_hash_alone():
    # A store made before `restart_twirling` existed is continued: at its default the
    # field is not in the spec, and so not in its hash.
    def spec(**extra):
        protocol = dict(kind="steady", chunk_time=CHUNK, chunks=4, **extra)
        return rs.SweepSpec.from_dict(
            dict(axes=dict(omega_ratio=RATIOS), parameters=dict(bonds=N), protocol=protocol)
        )

    assert "restart_twirling" not in spec().to_dict()["protocol"]
    assert spec(restart_twirling=False).hash == spec().hash
    assert spec(restart_twirling=True).to_dict()["protocol"]["restart_twirling"] is True
    assert spec(restart_twirling=True).hash != spec().hash


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: rs.Steady(0.0, 4), "chunk_time must be finite and > 0"),
        (lambda: rs.Steady(1.0, 0), "chunks must be an integer >= 1"),
        (lambda: rs.Steady(1.0, 4, max_chunks=2), "max_chunks must be an integer >= 4"),
        (lambda: rs.Steady(1.0, 4, onset_chunks=0), "onset_chunks must be an integer >= 1"),
        (lambda: rs.Steady(1.0, 4, settle_chunks=-1), "settle_chunks must be an integer >= 0"),
        (lambda: rs.Steady(1.0, 4, initial=(0.0, np.nan)), "initial must be a list of finite"),
    ],
)
def test_bad_steady_protocols_are_refused_with_one_line(build, message):
    with pytest.raises(ValueError, match=message) as err:
        build()
    assert "\n" not in str(err.value)


def test_points_a_steady_protocol_cannot_run_are_refused():
    with pytest.raises(ValueError, match="the steady protocol is deterministic"):
        rs.Steady(1.0, 4).check_point(rs.RunParameters(temperature=1.0))
    with pytest.raises(ValueError, match="initial has 3 values; the state at bonds = 6"):
        rs.Steady(1.0, 4, initial=(0.0, 0.0, 0.0)).check_point(rs.RunParameters(bonds=6))


def test_onset_outputs_only_with_an_onset():
    plain, onset = rs.Steady(1.0, 4), rs.Steady(1.0, 4, onset_chunks=3, settle_chunks=1)
    assert "fold_time" not in plain.outputs() and plain.extra_dims() == {}
    assert onset.extra_dims() == {"onset_frame": 4 * 50}
    assert onset.outputs()["onset_x1"].dims == ("onset_frame",)
