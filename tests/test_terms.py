import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxtyping import Array

import rodsde as rs
from rodsde._terms import StepTimeDrift, StepTimeNoise

from .helpers import random_configuration, random_rod


T0, DT, S = 0.25, 1e-3, 3.0  # a step of dt from t0; local times s = S -> S + 1
STEPS = (1e-3, 5e-4, 2.5e-4)  # for the consistency of `advance`


class _Pushed(dfx.AbstractTerm):
    """A drift term whose vector field is `drift`'s plus a constant `push`."""

    drift: dfx.AbstractTerm
    push: Array

    def vf(self, t, y, args):
        return self.drift.vf(t, y, args) + self.push

    def contr(self, t0, t1, **kwargs):
        return self.drift.contr(t0, t1, **kwargs)

    def prod(self, vf, control):
        return self.drift.prod(vf, control)


@eqx.filter_jit
def _evaluate(rod, y, path, push):
    # The solver sees the drift as _Pushed(RodDrift(rod), push); push = 0 is the rod's.
    # Each drift evaluation here is compiled on its own (about as long as rod.drift):
    # the Euler step's, rod.drift and the rates, no more.
    drift, noise = rs.RodDrift(rod), rs.RodNoise(rod, path)
    t0, t1 = T0, T0 + DT
    dw = path.evaluate(t0, t1)
    r, _ = rod.unpack(y)
    rates = drift.rates(t0, y, None)
    ito = rs.ito_drift(rod, y)
    euler = dfx.Euler().step(
        dfx.MultiTerm(_Pushed(drift, push), noise), t0, t1, y, None, None, False
    )[0]
    return dict(
        drift=rod.drift(t0, y),
        ito=ito,
        term_ito=drift.ito_drift(t0, y, None),
        contr=drift.contr(t0, t1),
        diffusion=rs.diffusion(rod, y),
        noise_vf=noise.vf(t0, y, None),
        noise_contr=noise.contr(t0, t1),
        dw=dw,
        noise_prod=noise.prod(noise.vf(t0, y, None), dw),
        noise_vf_prod=noise.vf_prod(t0, y, None, dw),
        euler=euler,
        rates=rates,
        twist_rates=rs.twist_rates(rod.frame, r, rod.unpack(rates)[0]),
        omega=rod.drive(t0),
        advance={h: drift.advance(t0, t0 + h, y, h * (rates + ito)) for h in STEPS},
        still=drift.advance(t0, t1, y, jnp.zeros_like(y)),
        phase=rod.drive.phase(t1) - rod.drive.phase(t0),
    )


@pytest.fixture(scope="module")
def evaluated():
    # A thermal, driven, clamped chain of 6 bonds in a bent, stretched, twisted state:
    # every piece of the drift and the noise is nonzero. One compilation for all.
    rod = random_rod(6, temperature=1.0)
    r, theta = random_configuration(rod, jax.random.PRNGKey(11))
    y = rod.pack(r, theta)
    path = rs.StepBrownianPath((rod.noise_size,), jax.random.PRNGKey(12), DT)
    push = 0.3 * jax.random.normal(jax.random.PRNGKey(13), y.shape)
    out = jax.tree.map(np.asarray, _evaluate(rod, y, path, jnp.zeros_like(y)))
    # the same program with the drift pushed
    out["pushed"] = np.asarray(_evaluate(rod, y, path, push)["euler"])
    return rod, np.asarray(y), np.asarray(push), out


def test_drift_term_reads_the_rods_ito_drift_and_the_step(evaluated):
    _, _, _, out = evaluated
    np.testing.assert_array_equal(out["term_ito"], out["ito"])
    assert np.max(np.abs(out["ito"])) > 1e-3  # a chain with hydrodynamics: div mu != 0
    assert out["contr"] == pytest.approx(DT, rel=1e-12)


def test_noise_term_applies_the_rods_diffusion_to_the_paths_increment(evaluated):
    rod, _, _, out = evaluated
    np.testing.assert_array_equal(out["noise_vf"], out["diffusion"])
    np.testing.assert_array_equal(out["noise_contr"], out["dw"])
    # G dW without G, as with it: to rounding
    scale = np.max(np.abs(out["noise_prod"]))
    np.testing.assert_allclose(out["noise_vf_prod"], out["noise_prod"], rtol=0, atol=1e-13 * scale)
    assert out["noise_prod"].shape == (rod.state_size,)


def test_a_diffrax_solver_steps_the_terms_it_is_given(evaluated):
    # Euler on MultiTerm(RodDrift, RodNoise) is y0 + (rod.drift + rs.ito_drift) dt
    # + G dW; a drift pushed by a constant p moves the state by p dt more, to rounding.
    _, y, push, out = evaluated
    expected = y + DT * (out["drift"] + out["ito"]) + out["noise_prod"]
    np.testing.assert_allclose(out["euler"], expected, rtol=0, atol=1e-14)
    assert np.max(np.abs(out["euler"] - y)) > 1e-3
    np.testing.assert_allclose(out["pushed"] - out["euler"], DT * push, rtol=0, atol=1e-14)


def test_rates_are_the_drift_less_the_kinematic_twist(evaluated):
    # rod.drift = rates + (0, -b . n'(v) - omega): the bead velocities are shared, the
    # twist rates add the turn of the reference normals and the co-rotating shift.
    rod, _, _, out = evaluated
    n3 = 3 * rod.n_beads
    np.testing.assert_array_equal(out["rates"][:n3], out["drift"][:n3])
    twist = out["rates"][n3:] + out["twist_rates"] - out["omega"]
    scale = np.max(np.abs(out["drift"][n3:]))
    np.testing.assert_allclose(out["drift"][n3:], twist, rtol=0, atol=1e-12 * scale)
    assert np.max(np.abs(out["twist_rates"])) > 1e-3 * scale


def test_advance_is_a_first_order_step_of_the_drift(evaluated):
    # advance(t0, t0 + h, y0, (rates + ito) h) = y0 + vf h + O(h^2): exact on the
    # positions, and on the angles the remainder of the kinematic twist, which halving h
    # quarters (ratio 4 to within a few per cent).
    rod, y, _, out = evaluated
    n3 = 3 * rod.n_beads
    errors = []
    for h in STEPS:
        excess = out["advance"][h] - (y + h * (out["drift"] + out["ito"]))
        np.testing.assert_allclose(excess[:n3], 0.0, atol=1e-15)
        errors.append(np.max(np.abs(excess[n3:])))
    assert 3.6 < errors[0] / errors[1] < 4.4, errors
    assert 3.6 < errors[1] / errors[2] < 4.4, errors


def test_advance_turns_the_driven_bond_by_exactly_the_drive_angle(evaluated):
    # With no increment the beads stay put and no material frame spins, except the
    # driven one, which turns by Theta(t1) - Theta(t0): psi_1 is unchanged, the other
    # psi_k fall behind by the drive angle.
    rod, y, _, out = evaluated
    n3 = 3 * rod.n_beads
    still = out["still"]
    np.testing.assert_array_equal(still[:n3], y[:n3])
    assert still[n3] == y[n3]
    np.testing.assert_allclose(still[n3 + 1 :], y[n3 + 1 :] - out["phase"], rtol=0, atol=1e-15)
    assert out["phase"] == pytest.approx(2.0 * DT, rel=1e-12)


class _Probe(rs.AbstractRodDrift):
    """A drift whose every piece shows the time it is evaluated at."""

    def vf(self, t, y, args):
        return t + y

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return control * vf

    def rates(self, t, y, args):
        return 2 * t + y

    def ito_drift(self, t, y, args):
        return 3 * t + y

    def advance(self, t0, t1, y0, dy):
        return y0 + dy + jnp.stack([t0, t1])

    def stiff_jacobian(self, t, y, args, dense):
        return t * jnp.eye(y.size)

    def stiff_operator(self, t, y, args):
        rod = rs.Rod(n_bonds=2, bend_modulus=10.0, twist_modulus=20.0)
        return rs.StiffOperator.at(rod, t, rs.straight(rod), scale=t)

    def axial_rotation(self, y_from, y_to):
        return jnp.sum(y_to - y_from)

    def turn(self, dy, angle):
        return dy + angle


def test_local_time_terms_are_the_terms_in_units_of_the_step(getkey):
    # StepTimeDrift at local time s is dt times the drift at t0 + dt s, with control
    # 1 over (s, s + 1); StepTimeNoise there is the noise at t0 + dt s, its increment
    # over (s, s + 1) that over (t0 + dt s, t0 + dt (s + 1)): a unit step is a step of dt.
    t0, dt = jnp.asarray(T0), jnp.asarray(DT)
    t, s = T0 + DT * S, jnp.asarray(S)
    y = jnp.array([1.5, -0.5])
    local = StepTimeDrift(_Probe(), t0, dt)
    np.testing.assert_allclose(local.vf(s, y, None), DT * (t + y), rtol=1e-15)
    np.testing.assert_allclose(local.rates(s, y, None), DT * (2 * t + y), rtol=1e-15)
    np.testing.assert_allclose(local.ito_drift(s, y, None), DT * (3 * t + y), rtol=1e-15)
    np.testing.assert_allclose(local.stiff_jacobian(s, y, None, True), DT * t * jnp.eye(2))
    assert float(local.stiff_operator(s, y, None).scale) == pytest.approx(DT * t, rel=1e-15)
    np.testing.assert_allclose(local.advance(s, s + 1, y, y), 2 * y + jnp.array([t, t + DT]))
    # rotations about the axis do not involve time: passed through unchanged
    assert float(local.axial_rotation(y, 2 * y)) == float(jnp.sum(y))
    np.testing.assert_allclose(local.turn(y, 0.25), y + 0.25, rtol=0)
    assert local.contr(s, s + 1) == 1.0
    path = rs.StepBrownianPath((3,), getkey(), DT)
    noise = dfx.ControlTerm(lambda t, y, args: t * jnp.ones((2, 3)), path)
    local_noise = StepTimeNoise(noise, t0, dt)
    dw = local_noise.contr(s, s + 1)
    np.testing.assert_allclose(dw, path.evaluate(t, t + DT), rtol=1e-12)
    np.testing.assert_allclose(local_noise.vf(s, y, None), t * jnp.ones((2, 3)), rtol=1e-15)
    expected = t * jnp.sum(dw) * jnp.ones(2)
    np.testing.assert_allclose(local_noise.vf_prod(s, y, None, dw), expected, rtol=1e-14)
    np.testing.assert_allclose(local_noise.prod(local_noise.vf(s, y, None), dw), expected)


def test_the_rod_drift_is_a_public_stiff_term():
    # A user's own rod term can give the GMRES solvers its operator: the base class and
    # the operator are public, and the rod's drift is one.
    rod = rs.Rod(n_bonds=3, bend_modulus=10.0, twist_modulus=20.0, drive=1.0)
    drift = rs.RodDrift(rod)
    assert isinstance(drift, rs.AbstractStiffTerm) and issubclass(_Probe, rs.AbstractStiffTerm)
    op = drift.stiff_operator(0.0, rs.arc(rod, 0.5), None)
    assert isinstance(op, rs.StiffOperator)
