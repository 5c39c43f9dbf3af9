import math

import numpy as np
import pytest

import rodsde as rs
from rodsde._parameters import check, RULES


def test_values_are_returned_in_their_types():
    # 6.0 and 6 are one point (and one spec hash) once checked
    for name, value, expected in [
        ("bonds", 6.0, 6),
        ("seed", np.int64(3), 3),
        ("persistence", 100, 100.0),
        ("alpha", np.float64(0.5), 0.5),
        ("shape", "straight", "straight"),
    ]:
        checked = check(name, value)
        assert checked == expected and type(checked) is type(expected)
    p = rs.RunParameters(bonds=6, persistence=100.0, seed=3, alpha=np.float64(0.5))
    assert type(p.alpha) is float and p == rs.RunParameters(6, 100.0, seed=3, alpha=0.5)
    assert set(RULES) == set(rs.RunParameters.__dataclass_fields__)


def test_the_reduced_groups_and_the_rod_follow_the_parameters():
    p = rs.RunParameters(bonds=6, persistence=1000.0, omega_ratio=1.1, temperature=0.5)
    reduced = p.reduced()
    assert math.isclose(reduced.omega / reduced.omega_c_theory, 1.1)
    assert math.isclose(reduced.omega_c_theory, 8.9 * 3 * 1000.0 / 6, rel_tol=0.05)
    rod = p.rod()
    assert rod.n_bonds == 6 and float(rod.temperature) == 0.5
    r, theta = rod.unpack(p.initial_state(rod))
    assert r.shape == (7, 3) and theta.shape == (6,)
    straight = rs.RunParameters(bonds=6, shape="straight")
    r, _ = straight.rod().unpack(straight.initial_state(straight.rod()))
    np.testing.assert_allclose(r[:, 1:], 0.0)


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("bonds", 1, "bonds must be an integer >= 2, got 1"),
        ("bonds", 6.5, "bonds must be an integer >= 2, got 6.5"),
        ("bonds", True, "bonds must be an integer >= 2, got True"),
        ("bonds", float("inf"), "bonds must be an integer >= 2, got inf"),
        ("seed", -1, "seed must be an integer >= 0, got -1"),
        ("seed", "1", "seed must be an integer >= 0, got '1'"),
        ("persistence", 0.0, r"persistence must be finite and > 0 \(L_p/L\), got 0.0"),
        ("persistence", float("nan"), r"persistence must be finite and > 0 \(L_p/L\)"),
        ("twist_ratio", -2.0, r"twist_ratio must be finite and > 0 \(C/A\), got -2.0"),
        ("omega_ratio", float("inf"), r"omega_ratio must be finite \(omega/omega_c\)"),
        ("omega_ratio", "1.1", r"omega_ratio must be finite \(omega/omega_c\), got '1.1'"),
        ("alpha", 4.0, r"alpha must be in \[-pi, pi\] \(rad\), got 4.0"),
        ("external_force", float("-inf"), r"external_force must be finite \(k_BT/a\)"),
        ("temperature", -1.0, r"temperature must be finite and >= 0 \(k_BT\), got -1.0"),
        ("shape", "helix", "shape must be one of arc, straight, twirling, twirling_arc"),
        ("mobility", "stokes", "mobility must be one of rotne_prager, free_draining"),
        ("base", "glued", "base must be one of clamped, axial, free, got 'glued'"),
        ("colour", "red", "unknown parameter 'colour'; known: bonds, persistence"),
    ],
)
def test_bad_values_are_refused_with_one_line(name, value, message):
    with pytest.raises(ValueError, match=message) as err:
        check(name, value)
    assert "\n" not in str(err.value)
    field = rs.RunParameters.__dataclass_fields__.get(name)
    if field is not None and type(value) is field.type:  # (the tests check annotations)
        with pytest.raises(ValueError, match=message):
            rs.RunParameters(**{name: value})
