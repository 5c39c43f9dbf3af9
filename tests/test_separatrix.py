import numpy as np
import pytest

import rodsde as rs


T, O = rs.TWIRLING, rs.OVERWHIRLING


def test_brackets_each_column_and_the_end():
    omegas = [0.9, 1.0, 1.1]
    alphas = [0.1, 0.5, 1.0, 2.0]
    labels = [
        [T, T, O, O],  # boundary between 0.5 and 1.0
        [T, O, T, O],  # not monotone: first overwhirling at 0.5
        [O, O, O, O],  # all overwhirl
    ]
    s = rs.separatrix(omegas, alphas, labels)
    np.testing.assert_array_equal(s.alpha_low, [0.5, 0.1, 0.0])
    np.testing.assert_array_equal(s.alpha_high, [1.0, 0.5, 0.1])
    np.testing.assert_array_equal(s.monotone, [True, False, True])
    assert (s.end_low, s.end_high, s.end) == (1.0, 1.1, pytest.approx(1.05))


def test_takes_the_arrays_of_a_sweep_dataset():
    labels = np.array([[T, O], [O, O]])
    s = rs.separatrix(np.array([1.0, 2.0]), np.array([0.1, 0.2]), labels)
    np.testing.assert_array_equal(s.alpha_high, [0.2, 0.1])


def test_a_grid_that_never_overwhirls_has_an_open_bracket():
    s = rs.separatrix([1.0, 2.0], [0.1, 0.2], [[T, rs.TRANSIENT], [T, T]])
    np.testing.assert_array_equal(s.alpha_low, [0.2, 0.2])
    assert np.all(np.isinf(s.alpha_high)) and s.monotone.all()
    assert s.end_low == 2.0 and np.isnan(s.end_high)


def test_overwhirling_at_the_lowest_omega_leaves_no_twirling_end():
    s = rs.separatrix([1.0, 2.0], [0.1], [[O], [O]])
    assert np.isnan(s.end_low) and s.end_high == 1.0


@pytest.mark.parametrize(
    "omegas, alphas, labels, message",
    [
        ([1.0], [0.1, 0.2], [[T]], "labels must have shape"),
        ([1.0, 0.5], [0.1], [[T], [O]], "omega_ratios must be increasing"),
        ([1.0], [], [[]], "alphas must be increasing"),
    ],
)
def test_bad_grids_are_refused_with_one_line(omegas, alphas, labels, message):
    with pytest.raises(ValueError, match=message) as err:
        rs.separatrix(omegas, alphas, labels)
    assert "\n" not in str(err.value)
