import numpy as np
import pytest

import rodsde as rs


def _rod(n, **kwargs):
    return rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.2), **kwargs)


def _bent(rod):
    # a twisted arc bending out of the x-y plane: every coordinate and angle in use
    y = np.array(rs.arc(rod, 2.0, azimuth=0.4))
    s = (np.arange(rod.n_bonds) + 0.5) / rod.n_bonds
    y[3 * rod.n_beads + 1 :] = 0.7 * s[1:] ** 2
    return y


def test_resampling_onto_the_same_size_changes_nothing():
    rod = _rod(10)
    y = _bent(rod)
    np.testing.assert_allclose(rs.resample_state(y, rod), y, rtol=0, atol=1e-13)


@pytest.mark.parametrize("n_from, n_to", [(10, 40), (40, 10), (20, 30)])
def test_resampled_arc_keeps_its_shape_in_units_of_its_length(n_from, n_to):
    # The arc of angle alpha with unit bonds is the same curve r(s)/L whatever N (its
    # beads turn the tangent by alpha/(N - 1) each): the resampled state is, to the
    # interpolation's O(1/N^2), the arc built at the new N directly.
    rod, target = _rod(n_from), _rod(n_to)
    y = rs.resample_state(_bent(rod), target)
    want = _bent(target)
    k = 3 * target.n_beads
    r, psi = y[:k].reshape(-1, 3), y[k:]
    r_want, psi_want = want[:k].reshape(-1, 3), want[k:]
    tol = 2.0 / min(n_from, n_to)  # the arcs differ by the base's straight bond, O(1/N)
    assert np.max(np.abs(r - r_want)) / n_to < tol
    assert np.max(np.abs(psi - psi_want)) < 0.7 * tol
    # the base is held where the clamp holds it, and the bonds keep unit length
    held = np.asarray(target.layout.held, dtype=int)
    np.testing.assert_array_equal(y[held], np.asarray(rs.straight(target))[held])
    lengths = np.linalg.norm(np.diff(r, axis=0), axis=1)
    np.testing.assert_allclose(lengths, 1.0, rtol=1e-12)


def test_bad_state_is_refused_with_one_line():
    with pytest.raises(ValueError, match=r"^y must be a state of shape \(4 N' \+ 3,\)"):
        rs.resample_state(np.zeros(12), _rod(6))
