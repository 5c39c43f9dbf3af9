"""The thermal ramp protocol: its checks (the runs themselves are the Fig. 1(e) and
1(f) quick studies, which go through it)."""

import pytest

import rodsde as rs


RAMP = dict(hold_steps=300, chunk_steps=100, save_every=5)
POINT = dict(bonds=10, temperature=1.0, shape="twirling")


def test_a_ramp_is_levels_or_a_linear_ramp_from_the_point():
    linear = rs.ThermalRamp(**RAMP, step=0.01, count=3)
    point = rs.RunParameters(**POINT, omega_ratio=0.9, persistence=10.0, seed=4)
    ramp = linear.ramp(point)
    assert ramp.omega_ratios == pytest.approx((0.9, 0.91, 0.92))
    assert (ramp.n_bonds, ramp.persistence_ratio, ramp.seed) == (10, 10.0, 4)
    assert linear.frames == 3 * 300 // 5
    given = rs.ThermalRamp(**RAMP, levels=[0.9, 1.1, 0.9])
    assert given.ramp(point).omega_ratios == (0.9, 1.1, 0.9)
    spec = rs.SweepSpec(rs.Grid(axes={"seed": [0, 1]}, fixed=POINT), given, batch=2)
    assert spec.protocol.extra_dims() == {"level": 3, "frame": 180}


def test_the_displacement_cap_raises_the_substeps():
    # N = 10, L_p/L = 10: dt = 0.8/omega_c = 0.030 tau0, a thermal displacement of
    # sqrt(2 dt) = 0.24 a; a cap of 0.1 a needs 6 substeps
    ramp = rs.Ramp(10, 10.0, (1.0,), 300)
    assert rs.ThermalRamp(**RAMP, count=1, max_displacement=0.1).substeps(ramp) == 6
    assert rs.ThermalRamp(**RAMP, count=1, refine=8, max_displacement=0.1).substeps(ramp) == 8


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(count=0), "give either levels or count"),
        (dict(count=2, levels=[1.0]), "give either levels or count"),
        (dict(count=2, chunk_steps=70), "chunk_steps \\(70\\) must divide hold_steps"),
        (dict(count=2, refine=0), "refine must be an integer >= 1"),
        (dict(count=2, scheme="rk4"), "scheme must be one of explicit, implicit"),
        (dict(count=2, jacobian_every=0), "jacobian_every must be an integer >= 1"),
        (dict(count=2, max_displacement=-1.0), "max_displacement must be finite and >= 0"),
    ],
)
def test_bad_ramps_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        rs.ThermalRamp(**{**RAMP, **fields})


@pytest.mark.parametrize(
    "point, message",
    [
        (dict(POINT, temperature=0.0), "temperature must be 1.0, got 0.0"),
        (dict(POINT, shape="arc"), "shape must be 'twirling', got 'arc'"),
        (dict(POINT, base="axial"), "base must be 'clamped', got 'axial'"),
    ],
)
def test_a_point_a_ramp_cannot_run_is_refused(point, message):
    with pytest.raises(ValueError, match=f"the ramp protocol runs a rodsde.Ramp: {message}"):
        rs.SweepSpec(rs.Grid(fixed=point, axes={"seed": [0]}), rs.ThermalRamp(**RAMP, count=2))


def test_a_kept_jacobian_is_refused_where_a_ramp_step_moves_the_beads_far():
    # At L_p/L = 10 (N = 10) the step 0.8 / omega_c moves a free bead by 0.245 a; capped
    # at 0.1 a by max_displacement, or at L_p/L = 1e3 (0.024 a), the kept Jacobian runs.
    grid = rs.Grid(fixed=dict(POINT, persistence=10.0), axes={"seed": [0]})
    kept = dict(RAMP, count=2, jacobian_every=4)
    with pytest.raises(ValueError, match="jacobian_every must be 1 at this step, got 4: a free"):
        rs.SweepSpec(grid, rs.ThermalRamp(**kept))
    rs.SweepSpec(grid, rs.ThermalRamp(**kept, max_displacement=0.1))
    stiff = rs.Grid(fixed=dict(POINT, persistence=1e3), axes={"seed": [0]})
    assert (
        rs.ThermalRamp(**kept).jacobian_every_at([rs.ThermalRamp(**kept).ramp(stiff.point((0,)))])
        == 4
    )
