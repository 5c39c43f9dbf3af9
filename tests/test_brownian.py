import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def _increments(path, steps, dt):
    """The increments of steps `steps` (integers) of size `dt`, stacked."""
    return _stacked(path, jnp.asarray(steps, dtype=float), jnp.asarray(dt))


@eqx.filter_jit
def _stacked(path, steps, dt):
    return jax.vmap(lambda k: path.evaluate(k * dt, (k + 1) * dt))(steps)


def test_brownian_path_keyed_on_step(getkey):
    key = getkey()
    dt = 1e-3
    bm = rs.StepBrownianPath((5,), key, dt)
    a = bm.evaluate(0.0, dt)
    b = bm.evaluate(dt, 2 * dt)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(a, bm.evaluate(0.0, dt))
    # far into a long run (1e8 steps) consecutive increments are still distinct
    big = 1e8 * dt
    c, d = bm.evaluate(big, big + dt), bm.evaluate(big + dt, big + 2 * dt)
    assert not np.allclose(c, d)
    draws = _increments(bm, np.arange(2000), dt) / np.sqrt(dt)
    assert abs(float(jnp.mean(draws))) < 4 / np.sqrt(draws.size)
    assert abs(float(jnp.var(draws)) - 1) < 4 * np.sqrt(2 / draws.size)


def test_increments_are_independent_gaussians_of_variance_dt(getkey):
    # Shape and dtype as asked; over 4000 steps x 6 components the mean is 0, the
    # variance dt and consecutive steps uncorrelated, each within 4 standard errors.
    dt = 2.5e-4
    path = rs.StepBrownianPath((2, 3), getkey(), dt)
    one = path.evaluate(0.0, dt)
    assert one.shape == (2, 3) and one.dtype == jnp.float64
    dw = np.asarray(_increments(path, np.arange(4000), dt)).reshape(4000, 6)
    n = dw.size
    assert abs(dw.mean()) < 4 * np.sqrt(dt / n)
    assert abs(dw.var() / dt - 1) < 4 * np.sqrt(2 / n)
    lag = np.mean(dw[1:] * dw[:-1]) / dt
    assert abs(lag) < 4 / np.sqrt(dw[1:].size)
    # the components are independent too
    assert abs(np.mean(dw[:, 0] * dw[:, 1]) / dt) < 4 / np.sqrt(len(dw))


def test_the_same_key_gives_the_same_path(getkey):
    key, other = getkey(), getkey()
    dt = 1e-3
    steps = np.array([0, 1, 7, 10**6, 2**31 + 5])
    first = _increments(rs.StepBrownianPath((4,), key, dt), steps, dt)
    again = _increments(rs.StepBrownianPath((4,), key, dt), steps, dt)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, _increments(rs.StepBrownianPath((4,), other, dt), steps, dt))
    # eager and compiled draws are the same (to the rounding of sqrt(t1 - t0))
    eager = rs.StepBrownianPath((4,), key, dt).evaluate(7 * dt, 8 * dt)
    np.testing.assert_allclose(eager, first[2], rtol=1e-14)
    # the index's high word counts: step 2^31 + 5 is not step 5
    assert not np.allclose(first[-1], _increments(rs.StepBrownianPath((4,), key, dt), [5], dt)[0])


def test_the_step_index_is_counted_from_the_origin(getkey):
    # Step k of a path with origin t_o is the step from t_o + k dt, whatever t0 a chunk
    # starts at, and rounding of t0 does not change the step it names (the same draw,
    # times sqrt(t1 - t0): equal to rounding).
    key, dt = getkey(), 0.1
    path = rs.StepBrownianPath((3,), key, dt)
    shifted = rs.StepBrownianPath((3,), key, dt, origin=12.3)
    np.testing.assert_allclose(
        shifted.evaluate(12.3 + 0.4, 12.3 + 0.5), path.evaluate(0.4, 0.5), rtol=1e-13
    )
    assert int(path.step_index(0.1 + 0.2)) == 3 and int(path.step_index(0.3)) == 3
    np.testing.assert_allclose(path.evaluate(0.1 + 0.2, 0.4), path.evaluate(0.3, 0.4), rtol=1e-13)
    # what Diffrax reads of it: unbounded in time, increments only
    assert path.t0 == -jnp.inf and path.t1 == jnp.inf
    assert path.levy_area is dfx.BrownianIncrement


def test_levy_areas_and_point_values_are_refused_with_one_line(getkey):
    path = rs.StepBrownianPath((3,), getkey(), 1e-3)
    for kwargs, match in (
        (dict(t1=1e-3, use_levy=True), "no Levy area"),
        (dict(), r"increments W\(t1\) - W\(t0\)"),
    ):
        with pytest.raises(ValueError, match=match) as err:
            path.evaluate(0.0, **kwargs)
        assert "\n" not in str(err.value)
