import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import rodsde as rs


def _linear(t, y, args):
    return args @ y


def _stiff_matrix():
    # Eigenvalues -1, -10 and -1e5 in a non-normal basis.
    basis = jnp.array([[1.0, 0.3, -0.2], [0.1, 1.0, 0.4], [-0.3, 0.2, 1.0]])
    return basis @ jnp.diag(jnp.array([-1.0, -10.0, -1e5])) @ jnp.linalg.inv(basis)


def _robertson(t, y, args):
    y1, y2, y3 = y
    return jnp.array(
        [-0.04 * y1 + 1e4 * y2 * y3, 0.04 * y1 - 1e4 * y2 * y3 - 3e7 * y2**2, 3e7 * y2**2]
    )


def _exact_linear_step(matrix, y0, dt):
    # Kvaerno5 on y' = A y with every stage solved exactly, in NumPy from the tableau.
    tableau, a, y0 = dfx.Kvaerno5.tableau, np.asarray(matrix), np.asarray(y0)
    gamma, ks = tableau.a_diagonal[1], [dt * a @ y0]
    for i in range(1, len(tableau.a_diagonal)):
        partial = y0 + sum(c * k for c, k in zip(tableau.a_lower[i - 1], ks))
        z = np.linalg.solve(np.eye(len(y0)) - gamma * dt * a, partial)
        ks.append(dt * a @ z)
    y1 = y0 + sum(b * k for b, k in zip(tableau.b_sol, ks))
    return y1, sum(b * k for b, k in zip(tableau.b_error, ks))


def test_one_step_of_a_linear_system_is_the_exact_kvaerno5_step():
    # For a linear field the chord iteration on the exact Jacobian solves each stage in
    # one iteration (a second confirms it), so the step is Kvaerno5's with exact stage
    # solves: the same y1 and error estimate.
    matrix, y0 = _stiff_matrix(), jnp.array([1.0, -2.0, 0.5])
    solver, term = rs.ChordKvaerno5(rtol=1e-8, atol=1e-8), dfx.ODETerm(_linear)
    state = solver.init(term, 0.0, 0.3, y0, matrix)
    y1, error, _, _, result = solver.step(term, 0.0, 0.3, y0, matrix, state, False)
    exact_y1, exact_error = _exact_linear_step(matrix, y0, 0.3)
    assert result == dfx.RESULTS.successful
    np.testing.assert_allclose(y1, exact_y1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(error, exact_error, rtol=1e-9, atol=1e-13)


def test_a_kept_jacobian_is_rescaled_to_the_new_step():
    # On a linear field J is the same everywhere, so keeping it from step to step
    # (rescaled by the ratio of the steps) changes nothing but rounding.
    def solve(keep):
        return dfx.diffeqsolve(
            dfx.ODETerm(_linear), rs.ChordKvaerno5(rtol=1e-8, atol=1e-8, keep_jacobian=keep),
            0.0, 3.0, 1e-4, jnp.array([1.0, -2.0, 0.5]), args=_stiff_matrix(),
            stepsize_controller=dfx.PIDController(rtol=1e-8, atol=1e-8),
            saveat=dfx.SaveAt(t1=True, solver_state=True),
        )  # fmt: skip

    kept, fresh = solve(True), solve(False)
    assert bool(kept.solver_state[2]) and not bool(fresh.solver_state[2])
    assert int(kept.stats["num_steps"]) == int(fresh.stats["num_steps"]) > 20
    np.testing.assert_allclose(kept.ys, fresh.ys, rtol=1e-10, atol=1e-14)


def test_fifth_order_at_fixed_steps():
    # y' = -y + sin(t) has y = (3/2) e^-t + (sin t - cos t) / 2 from y(0) = 1.
    def field(t, y, args):
        return -y + jnp.sin(t)

    def error(n):
        sol = dfx.diffeqsolve(
            dfx.ODETerm(field), rs.ChordKvaerno5(rtol=1e-12, atol=1e-12), 0.0, 2.0, 2.0 / n,
            jnp.array([1.0]), stepsize_controller=dfx.ConstantStepSize(),
        )  # fmt: skip
        exact = 1.5 * np.exp(-2.0) + (np.sin(2.0) - np.cos(2.0)) / 2
        return abs(float(sol.ys[-1, 0]) - exact)

    slope = np.log2(error(8) / error(16))
    assert 4.6 < slope < 5.6, slope


def test_adaptive_robertson_matches_the_reference():
    # The stiff chemical kinetics problem of Robertson; reference values at t = 40 from
    # Hairer & Wanner's test set.
    sol = dfx.diffeqsolve(
        dfx.ODETerm(_robertson), rs.ChordKvaerno5(rtol=1e-8, atol=1e-10), 0.0, 40.0, 1e-6,
        jnp.array([1.0, 0.0, 0.0]), stepsize_controller=dfx.PIDController(rtol=1e-8, atol=1e-10),
        max_steps=4096,
    )  # fmt: skip
    reference = np.array([0.7158270687, 9.185534764e-6, 0.2841637457])
    np.testing.assert_allclose(sol.ys[-1], reference, rtol=5e-5)
    assert int(sol.stats["num_accepted_steps"]) < 600


def test_a_stage_that_cannot_converge_rejects_the_step_instead_of_returning_nan():
    # With one chord iteration allowed, the first stages of a long stiff nonlinear step
    # cannot meet the stage tolerance: the step reports failure with an infinite error
    # (so a controller rejects it), and an adaptive solve still succeeds.
    solver = rs.ChordKvaerno5(rtol=1e-8, atol=1e-10, max_iterations=1)
    y0 = jnp.array([1.0, 0.0, 0.0])
    term = dfx.ODETerm(_robertson)
    state = solver.init(term, 0.0, 10.0, y0, None)
    _, error, _, _, result = solver.step(term, 0.0, 10.0, y0, None, state, False)
    assert result != dfx.RESULTS.successful and bool(jnp.all(jnp.isinf(error)))
    sol = dfx.diffeqsolve(
        dfx.ODETerm(_robertson), rs.ChordKvaerno5(rtol=1e-6, atol=1e-8, max_iterations=3),
        0.0, 1.0, 1e-6, y0, stepsize_controller=dfx.PIDController(rtol=1e-6, atol=1e-8),
        max_steps=4096,
    )  # fmt: skip
    assert sol.result == dfx.RESULTS.successful and bool(jnp.all(jnp.isfinite(sol.ys)))


def _growth_run():
    # The growth of the bend from a small arc above omega_c, lab frame, 1.5 tau0.
    params = rs.ReducedParameters.from_omega_ratio(10, 1e2, 1.4)
    rod = rs.Rod.from_reduced(params)
    return rod, rs.arc(rod, 0.1), jnp.linspace(0.0, 1.5, 4)


def test_the_rod_run_converges_to_a_tight_reference():
    # At the default rtol = atol = 1e-6 the run is within 3e-3 a of one at 1e-10
    # (measured 1.9e-3 a, as for Diffrax's Kvaerno5 with Newton stages: the slow test).
    rod, y0, ts = _growth_run()
    reference = rs.solve_deterministic(rod, y0, ts, rtol=1e-10, atol=1e-10)
    ours = rs.solve_deterministic(rod, y0, ts)
    assert ours.result == dfx.RESULTS.successful == reference.result
    assert np.abs(ours.ys - reference.ys).max() < 3e-3


@pytest.mark.parametrize(
    "frame_rotation, gmres_rtol",
    [pytest.param(0.0, 1e-10, marks=pytest.mark.slow), (3.0, 1e-10), (0.0, 1e-4)],
)
def test_gmres_stages_take_the_lu_steps(frame_rotation, gmres_rtol):
    # The same chord iteration with (I - gamma dt J) applied by GMRES instead of
    # factorised: at 1e-10 the same steps, and at the default 1e-4 as many to 2 %;
    # states within the run's own tolerance.
    rod, y0, ts = _growth_run()
    gmres = rs.ChordKvaerno5(linear_solver="gmres", gmres_rtol=gmres_rtol)
    lu = rs.solve_deterministic(rod, y0, ts, frame_rotation=frame_rotation)
    ours = rs.solve_deterministic(rod, y0, ts, frame_rotation=frame_rotation, solver=gmres)
    assert ours.result == dfx.RESULTS.successful == lu.result
    assert abs(int(ours.num_steps) - int(lu.num_steps)) <= 0.02 * int(lu.num_steps)
    if gmres_rtol == 1e-10:
        assert int(ours.num_steps) == int(lu.num_steps)
    assert np.abs(ours.ys - lu.ys).max() < 1e-6


def test_gmres_stages_need_a_stiff_term():
    with pytest.raises(ValueError, match="needs an AbstractStiffTerm .*, got ODETerm"):
        dfx.diffeqsolve(
            dfx.ODETerm(_linear), rs.ChordKvaerno5(linear_solver="gmres"), 0.0, 1.0, 0.1,
            jnp.array([1.0, -2.0, 0.5]), args=_stiff_matrix(),
        )  # fmt: skip


@pytest.mark.slow
def test_the_rod_run_is_as_accurate_as_kvaerno5_newton():
    # Against the same reference, as close as Diffrax's Kvaerno5 with Newton stages
    # (1e-2 in f-space, the previous default), in as many steps.
    rod, y0, ts = _growth_run()
    newton = dfx.Kvaerno5(root_finder=optx.Newton(rtol=1e-2, atol=1e-2, kappa=1e-2))
    reference = rs.solve_deterministic(rod, y0, ts, rtol=1e-10, atol=1e-10)
    ours = rs.solve_deterministic(rod, y0, ts)
    theirs = rs.solve_deterministic(rod, y0, ts, solver=newton)
    ours_error = np.abs(ours.ys - reference.ys).max()
    theirs_error = np.abs(theirs.ys - reference.ys).max()
    assert ours_error < 1.25 * theirs_error, (ours_error, theirs_error)
    assert int(ours.num_steps) < 1.1 * int(theirs.num_steps)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rtol=0.0), "rtol must be a finite scalar > 0"),
        (dict(atol=np.inf), "atol must be a finite scalar > 0"),
        (dict(kappa=1.0), r"kappa must be a number in \(0, 1\)"),
        (dict(max_iterations=0), "max_iterations must be an integer >= 1"),
        (dict(refresh_above=1.5), r"refresh_above must be a number in \(0, 1\)"),
        (dict(linear_solver="cg"), "linear_solver must be 'lu' or 'gmres', got 'cg'"),
        (dict(gmres_rtol=1.5), r"gmres_rtol must be a float in \(0, 1\)"),
    ],
)
def test_bad_settings_are_refused_in_one_line(kwargs, message):
    with pytest.raises(ValueError, match=message):
        rs.ChordKvaerno5(**kwargs)


def test_traced_tolerances_are_accepted_and_hold_no_callback():
    def solve(rtol):
        sol = dfx.diffeqsolve(
            dfx.ODETerm(_linear), rs.ChordKvaerno5(rtol=rtol, atol=rtol), 0.0, 1.0, None,
            jnp.array([1.0, -2.0, 0.5]), args=_stiff_matrix(),
            stepsize_controller=dfx.PIDController(rtol=rtol, atol=rtol), throw=False,
        )  # fmt: skip
        return sol.ys

    assert "callback" not in str(jax.make_jaxpr(solve)(1e-6))
