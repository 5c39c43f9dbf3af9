import jax
import jax.numpy as jnp
import pytest

import rodsde as rs
from rodsde._branch_parameters import PARAMETERS


def _rod(n=10, **kwargs):
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.0)
    return rs.Rod.from_reduced(params, **kwargs), params


def test_parameters_set_and_read_back():
    rod, params = _rod()
    for parameter, value in [
        (rs.DriveFrequency(), 1234.5),
        (rs.PersistenceRatio(), 500.0),
        (rs.TwistRatio(), 1.5),
        (rs.ExternalForce(), -3.0),
    ]:
        changed = parameter.set(rod, value)
        assert float(parameter.value(changed)) == pytest.approx(value, rel=1e-14)
    stiff = rs.PersistenceRatio().set(rod, 500.0)
    # C/A and K a^2/A stay as they were
    assert float(stiff.twist_modulus / stiff.bend_modulus) == pytest.approx(params.twist_ratio)
    assert float(stiff.stretch_modulus / stiff.bend_modulus) == pytest.approx(16.0)


ALL = [rs.DriveFrequency(), rs.PersistenceRatio(), rs.TwistRatio(), rs.ExternalForce()]


@pytest.mark.parametrize("parameter", ALL, ids=lambda p: p.name)
def test_a_traced_value_is_set_and_read_back(parameter):
    # One compiled linearisation serves a whole branch: set() takes a tracer.
    rod, _ = _rod(6, base="axial")
    read = jax.jit(lambda v: parameter.value(parameter.set(rod, v)))
    assert float(read(jnp.asarray(3.25))) == pytest.approx(3.25, rel=1e-14)


@pytest.mark.parametrize("parameter", ALL, ids=lambda p: p.name)
def test_set_changes_nothing_else(parameter):
    rod, _ = _rod(6)
    changed = parameter.set(rod, 2.0 * float(parameter.value(rod)) + 1.0)
    touched = {
        "omega": {"drive"},
        "persistence": {"bend_modulus", "twist_modulus", "stretch_modulus"},
        "twist_ratio": {"twist_modulus"},
        "external_force": {"external_force"},
    }[parameter.name]
    for name in ("drive", "bend_modulus", "twist_modulus", "stretch_modulus", "external_force"):
        same = jax.tree.all(
            jax.tree.map(lambda a, b: bool(a == b), getattr(rod, name), getattr(changed, name))
        )
        assert same == (name not in touched), name
    assert changed.n_bonds == rod.n_bonds and changed.mobility == rod.mobility


def test_parameters_by_name():
    assert PARAMETERS == {
        "omega": rs.DriveFrequency,
        "persistence": rs.PersistenceRatio,
        "twist_ratio": rs.TwistRatio,
        "external_force": rs.ExternalForce,
    }
    assert len({p.symbol for p in PARAMETERS.values()}) == 4
    assert all(p.symbol.startswith("$") and p.symbol.endswith("$") for p in PARAMETERS.values())


def test_drive_frequency_of_a_stepped_drive_is_refused_with_one_line():
    rod, _ = _rod(6, drive=rs.StepDrive([1.0, 2.0], hold=1.0))
    with pytest.raises(ValueError, match="omega needs a ConstantDrive") as err:
        rs.DriveFrequency().value(rod)
    assert "\n" not in str(err.value)
