import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rodsde._saves import TimedSaves


def _spiral(t, y, args):
    # A point turning at rate `args` about the origin, its radius relaxing to 1.
    omega = args
    radius = jnp.hypot(y[0], y[1])
    return jnp.array([-omega * y[1], omega * y[0]]) + (1.0 - radius) * y / radius


def _angle(y):
    return jnp.arctan2(y[1], y[0])


def _solve(ts, omega, ours):
    return dfx.diffeqsolve(
        dfx.ODETerm(_spiral),
        TimedSaves(dfx.Tsit5(), ts, _angle) if ours else dfx.Tsit5(),
        t0=ts[0],
        t1=ts[-1],
        dt0=None,
        y0=jnp.array([0.5, 0.0]),
        args=omega,
        saveat=dfx.SaveAt(t1=True, solver_state=True) if ours else dfx.SaveAt(ts=ts),
        stepsize_controller=dfx.PIDController(rtol=1e-7, atol=1e-9),
        max_steps=16384,
        throw=False,
    )


_both = jax.jit(lambda ts, omega: (_solve(ts, omega, False), _solve(ts, omega, True)))


def test_saves_equal_diffrax_saveat_ts_and_the_angle_keeps_every_turn():
    # Up to 10 turns between consecutive saves: the saved angle is the accumulated one,
    # omega t, although the saves alone could not tell how many turns were made.
    omega = 2 * np.pi * 10.0
    ts = jnp.array([0.0, 0.25, 1.0, 1.0, 2.0, 2.5])
    theirs, ours = _both(ts, omega)
    saved = ours.solver_state[1]
    assert theirs.result == dfx.RESULTS.successful and ours.result == dfx.RESULTS.successful
    assert int(saved.index) == len(ts)
    # The same steps (rejected ones included) and the same dense output at the save times.
    assert int(ours.stats["num_steps"]) == int(theirs.stats["num_steps"])
    assert int(ours.stats["num_rejected_steps"]) > 0
    np.testing.assert_array_equal(saved.ys, theirs.ys)
    np.testing.assert_allclose(saved.angle, omega * np.asarray(ts), rtol=0, atol=1e-5)


def test_unreached_saves_are_inf():
    ts = jnp.linspace(0.0, 1.0, 5)
    ours = dfx.diffeqsolve(
        dfx.ODETerm(_spiral),
        TimedSaves(dfx.Tsit5(), ts, _angle),
        t0=0.0,
        t1=1.0,
        dt0=1e-3,
        y0=jnp.array([0.5, 0.0]),
        args=50.0,
        saveat=dfx.SaveAt(t1=True, solver_state=True),
        stepsize_controller=dfx.ConstantStepSize(),
        max_steps=300,
        throw=False,
    )
    saved = ours.solver_state[1]
    assert ours.result == dfx.RESULTS.max_steps_reached
    assert int(saved.index) == 2  # t = 0 and 0.25 were passed in 300 steps of 1e-3
    assert np.all(np.isfinite(saved.ys[:2])) and np.all(np.isinf(saved.ys[2:]))
    assert np.all(np.isinf(saved.angle[2:]))


def test_holds_no_host_callback():
    # What keeps a program out of JAX's persistent compilation cache; Diffrax's own
    # SaveAt(ts) checks its save times in callbacks.
    ts = jnp.linspace(0.0, 1.0, 4)
    assert "callback" in str(jax.make_jaxpr(lambda t: _solve(t, 3.0, False).ys)(ts))
    assert "callback" not in str(jax.make_jaxpr(lambda t: _solve(t, 3.0, True).solver_state)(ts))


@pytest.mark.parametrize("implicit", [False, True])
def test_implicit_solver_gets_the_controller_tolerances(implicit):
    # diffeqsolve hands an implicit solver's unset root-finder tolerances to it through
    # the wrapper.
    solver = dfx.Kvaerno5() if implicit else dfx.Tsit5()
    sol = dfx.diffeqsolve(
        dfx.ODETerm(lambda t, y, args: -y),
        TimedSaves(solver, jnp.array([0.0, 1.0]), lambda y: y[0]),
        t0=0.0,
        t1=1.0,
        dt0=None,
        y0=jnp.array([1.0, 0.0]),
        saveat=dfx.SaveAt(t1=True, solver_state=True),
        stepsize_controller=dfx.PIDController(rtol=1e-8, atol=1e-10),
    )
    np.testing.assert_allclose(sol.solver_state[1].ys[-1, 0], np.exp(-1.0), rtol=1e-7)
