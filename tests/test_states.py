import numpy as np

import rodsde as rs


def test_three_states():
    assert rs.classify(0.99, 0.01) == rs.TWIRLING
    assert rs.classify(-0.4, 0.02) == rs.OVERWHIRLING  # folded with a small radius
    assert rs.classify(0.5, 0.4) == rs.TRANSIENT
    assert rs.classify(0.97, 0.2) == rs.TRANSIENT  # straightish but far off the axis


def test_thresholds_are_the_documented_ones():
    assert rs.is_folded(rs.FOLD_EXTENSION - 1e-9) and not rs.is_folded(rs.FOLD_EXTENSION)
    assert rs.is_straight(rs.STRAIGHT_EXTENSION + 1e-9, rs.STRAIGHT_RADIUS - 1e-9)
    assert not rs.is_straight(rs.STRAIGHT_EXTENSION, 0.0)
    # a tighter tolerance applies to both the radius and the extension
    assert rs.is_straight(0.995, 0.004, tolerance=0.01)
    assert not rs.is_straight(0.985, 0.004, tolerance=0.01)
    np.testing.assert_array_equal(rs.is_folded(np.array([0.3, -0.3])), [False, True])
