import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

import rodsde as rs


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(bend_modulus=-1.0), r"bend_modulus \(A\) must be finite and > 0, got -1.0"),
        (dict(twist_modulus=float("nan")), r"twist_modulus \(C\) must be finite and > 0"),
        (dict(temperature=-0.5), r"temperature must be finite and >= 0, got -0.5"),
        (dict(n_bonds=1), r"n_bonds \(N\) must be an integer >= 2, got 1"),
        (dict(n_bonds=True), r"n_bonds \(N\) must be an integer >= 2"),
        (dict(drive=float("inf")), r"omega must be finite"),
    ],
)
def test_concrete_values_are_refused_naming_the_parameter(kwargs, message):
    args = dict(n_bonds=4, bend_modulus=10.0, twist_modulus=20.0) | kwargs
    with pytest.raises(ValueError, match=message):
        rs.Rod(**args)


def test_traced_values_are_checked_under_jit_and_vmap():
    # Under jit or vmap the value is not known when the rod is built; the check runs with
    # the program and names the parameter.
    def build(a):
        return rs.Rod(n_bonds=4, bend_modulus=a, twist_modulus=20.0).bend_modulus

    jitted = eqx.filter_jit(build)
    assert float(jitted(jnp.asarray(3.0))) == 3.0
    with pytest.raises(Exception, match=r"bend_modulus \(A\) must be finite and > 0"):
        jax.block_until_ready(jitted(jnp.asarray(-3.0)))
    batched = jax.vmap(build)
    with pytest.raises(Exception, match=r"bend_modulus \(A\) must be finite and > 0"):
        jax.block_until_ready(batched(jnp.asarray([1.0, -1.0])))
