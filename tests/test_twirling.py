import pytest

import rodsde as rs


def test_twirling_torque_is_the_motor_torque_of_the_twirling_state():
    # In the stationary twirling state every bond spins at omega, so the motor supplies
    # the rotational friction of all N bonds: M = N omega / mu_r.
    params = rs.ReducedParameters.from_omega_ratio(8, 100.0, 0.7)
    rod = rs.Rod.from_reduced(params)
    y = rs.twirling_state(rod)
    assert float(rod.base_torque(0.0, y)) == pytest.approx(float(rs.twirling_torque(rod)), rel=1e-8)
    assert float(rs.twirling_torque(rod, 2 * params.omega)) == pytest.approx(
        2 * 8 * params.omega / 3.0
    )


def test_axial_mobility_of_a_free_draining_rod_is_one_over_the_bead_count():
    rod = rs.Rod(n_bonds=5, bend_modulus=10.0, twist_modulus=20.0, mobility=rs.FreeDraining())
    assert rs.axial_mobility(rod) == pytest.approx(1 / 6)
    # hydrodynamic interactions make the rod move faster than free draining
    assert rs.axial_mobility(rs.Rod(n_bonds=5, bend_modulus=10.0, twist_modulus=20.0)) > 1 / 6
