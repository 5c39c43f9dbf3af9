import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

from rodsde._first_step import FirstStep


def _solve(controller, dt0):
    return dfx.diffeqsolve(
        dfx.ODETerm(lambda t, y, args: -3.0 * y),
        dfx.Tsit5(),
        t0=0.0,
        t1=2.0,
        dt0=dt0,
        y0=jnp.array([1.0]),
        saveat=dfx.SaveAt(steps=True),
        stepsize_controller=controller,
        max_steps=256,
        throw=False,
    )


def test_first_step_is_the_given_one_and_the_rest_follow_the_controller():
    pid = dfx.PIDController(rtol=1e-6, atol=1e-8)
    dt0 = jnp.asarray(1.7e-5)
    theirs = _solve(pid, dt0)
    ours = _solve(FirstStep(pid, dt0), None)
    assert float(ours.ts[0]) == float(dt0)
    np.testing.assert_array_equal(ours.ts, theirs.ts)
    np.testing.assert_array_equal(ours.ys, theirs.ys)


def test_traced_first_step_holds_no_host_callback():
    pid = dfx.PIDController(rtol=1e-6, atol=1e-8)
    given = str(jax.make_jaxpr(lambda dt0: _solve(pid, dt0).ys)(jnp.asarray(1e-3)))
    ours = str(jax.make_jaxpr(lambda dt0: _solve(FirstStep(pid, dt0), None).ys)(jnp.asarray(1e-3)))
    assert "callback" in given and "callback" not in ours
