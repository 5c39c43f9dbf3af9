import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import rotation


def _rod(n=6, omega_ratio=1.0, **kwargs):
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, omega_ratio)
    return rs.Rod.from_reduced(params, **kwargs), params


def test_bad_input_is_refused_with_one_line():
    rod, _ = _rod()
    y = np.asarray(rs.twirling_state(rod))
    cases = [
        (lambda: rs.relative_equilibrium(rod, y, np.nan), "chi0"),
        (lambda: rs.relative_equilibrium(rod, y, np.inf), "chi0"),
        (lambda: rs.relative_equilibrium(rod, y[:-1], 1.0), r"y0 must have shape \(27,\)"),
        (lambda: rs.relative_equilibrium(rod, y, 1.0, relax_time=-1.0), "relax_time must be"),
    ]
    for kwargs, name in (
        (dict(base="free"), "base must be 'clamped' or 'axial'"),
        (dict(frame=rs.LabFrame()), "frame must be TransportFrame"),
        (dict(intrinsic_strain=(0.0, 0.1, 0.0)), r"intrinsic_strain\[:2\] must be 0"),
    ):
        other, _ = _rod(**kwargs)
        cases.append((lambda other=other: rs.relative_equilibrium(other, y, 1.0), name))
        cases.append((lambda other=other: rs.co_rotating_spectrum(other, y, 1.0), name))
    for call, name in cases:
        with pytest.raises(ValueError, match=name) as err:
            call()
        assert "\n" not in str(err.value)


def test_stable_means_every_eigenvalue_decays():
    def point(eigenvalues):
        return rs.RelativeEquilibrium(
            y=np.zeros(27), chi=1.0, velocity=0.0, base_torque=1.0, end_radius=1.0,
            extension=0.5, eigenvalues=np.asarray(eigenvalues), residual=0.0, iterations=3,
        )  # fmt: skip

    assert point([-0.1 + 2j, -0.1 - 2j, -5.0]).stable
    assert not point([1e-6, -0.1, -5.0]).stable


@pytest.mark.slow  # two linearisations of N = 6 (about a minute on two busy cores)
def test_twirling_spectrum_is_linear_stabilitys():
    # On the axis the rotation acts trivially: the spectrum at chi = 0 is that of
    # rodsde.spectrum, to rounding of the eigenvalue solver.
    rod, _ = _rod(6, omega_ratio=0.9)
    ev = rs.co_rotating_spectrum(rod, rs.twirling_state(rod), 0.0)
    reference = rs.spectrum(rod)
    assert ev.shape == reference.shape
    np.testing.assert_allclose(ev, reference, rtol=1e-9, atol=1e-9 * np.max(np.abs(reference)))


@pytest.mark.slow  # a bifurcation diagram
def test_solution_does_not_depend_on_the_phase_of_the_guess(getkey):
    # A stable whirling state of N = 6 turned by 1 rad about x and perturbed: Newton
    # finds the same state, turned back into the phase condition's half plane (z_end = 0,
    # y_end > 0), at the same chi, with the spectrum co_rotating_spectrum gives there.
    rod, params = _rod(6)
    d = rs.bifurcation_diagram(rod)
    w = d.whirling
    i = np.flatnonzero(w.stable)[0] + 2
    at = rs.DriveFrequency().set(rod, w.values[i])
    r, psi = at.unpack(jnp.asarray(w.ys[i]))
    guess = np.array(at.pack(r @ rotation([1.0, 0.0, 0.0], 1.0).T, psi))
    free = np.r_[6 : 3 * rod.n_beads, 3 * rod.n_beads + 1 : rod.state_size]  # not the clamp
    guess[free] += 1e-4 * np.sin(np.arange(free.size))
    re = rs.relative_equilibrium(at, guess, 1.01 * w.chi[i])
    assert re.chi == pytest.approx(w.chi[i], rel=1e-8)
    np.testing.assert_allclose(re.y, w.ys[i], atol=1e-8 * rod.n_bonds)
    end = re.y[3 * rod.n_bonds : 3 * rod.n_beads]
    assert end[2] == pytest.approx(0.0, abs=1e-12) and end[1] > 0
    assert re.stable and re.residual < 1e-8 * float(at.drive(0.0))
    ev = rs.co_rotating_spectrum(at, re.y, re.chi)
    np.testing.assert_allclose(ev[:4], re.eigenvalues[:4], rtol=1e-8)


@pytest.mark.slow  # a bifurcation diagram at N = 10 and two Newton solves at N = 20
def test_a_resampled_state_converges_once_its_stiff_modes_have_relaxed():
    # The overwhirled state at 1.2 omega_c of N = 10 resampled onto N = 20: Newton
    # fails from it, and converges after 10 / omega_c in the turning frame, to the chi of
    # the omega_c study (139.846 rad/tau0, found there through N = 14 and 17).
    small, params = _rod(10, 1.2)
    oc = params.omega_c_theory
    w = rs.bifurcation_diagram(small, bounds=(0.5 * oc, 1.25 * oc)).whirling
    upper = np.flatnonzero((np.arange(len(w)) > w.folds()[0].index) & w.stable)
    i = upper[np.argmin(np.abs(w.values[upper] - 1.2 * oc))]
    start = rs.relative_equilibrium(small, w.ys[i], w.chi[i])
    rod, params = _rod(20, 1.2)
    y = rs.resample_state(start.y, rod)
    chi = start.chi / 4  # chi ~ N^-2
    with pytest.raises(RuntimeError, match="Newton did not converge"):
        rs.relative_equilibrium(rod, y, chi)
    re = rs.relative_equilibrium(rod, y, chi, relax_time=10 / params.omega_c_theory)
    assert re.chi == pytest.approx(139.84602817, rel=1e-8) and re.stable


def test_drift_is_equivariant_under_rotations_about_x_in_the_transport_frame_only():
    # The premise of a relative equilibrium: turning the positions about x with the
    # co-rotating angles psi unchanged turns the drift. True for the transport reference
    # (its normals turn with the rod), false for the lab reference n = t x z / |t x z|.
    errors = {}
    for frame in (rs.TransportFrame(), rs.LabFrame()):
        rod = rs.Rod(n_bonds=6, bend_modulus=40.0, twist_modulus=70.0, drive=2.0, frame=frame)
        y = np.array(rs.twirling_state(rod, rs.arc(rod, 1.0, azimuth=0.3)))
        y[-6:] += 0.3 * np.arange(6)
        c, s = np.cos(0.7), np.sin(0.7)
        turn = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        turned = y.copy()
        turned[:21] = (y[:21].reshape(-1, 3) @ turn.T).ravel()
        f = eqx.filter_jit(lambda r, z: r.drift(0.0, z))
        drift = np.asarray(f(rod, jnp.asarray(y)))
        expected = drift.copy()
        expected[:21] = (drift[:21].reshape(-1, 3) @ turn.T).ravel()
        got = np.asarray(f(rod, jnp.asarray(turned)))
        errors[type(frame).__name__] = np.max(np.abs(got - expected)) / np.max(np.abs(drift))
    assert errors["TransportFrame"] < 1e-12
    assert errors["LabFrame"] > 1e-2
