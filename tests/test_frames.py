import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs
from rodsde._frames import signed_angle

from .helpers import normals, random_configuration, random_rod, reexpress, rotate, rotation


def test_parallel_transport_is_minimal_rotation(getkey):
    a, b, v = (jax.random.normal(getkey(), (3,)) for _ in range(3))
    a, b = a / jnp.linalg.norm(a), b / jnp.linalg.norm(b)
    np.testing.assert_allclose(rs.parallel_transport(a, b, a), b, atol=1e-14)
    pv = rs.parallel_transport(a, b, v)
    assert float(jnp.linalg.norm(pv)) == pytest.approx(float(jnp.linalg.norm(v)))
    k = jnp.cross(a, b)
    # the rotation axis a x b is left alone
    np.testing.assert_allclose(rs.parallel_transport(a, b, k), k, atol=1e-14)


def test_transport_frame_orthonormal_through_z(getkey):
    # A rod whose tangents sweep through +z and -z: the transport frame stays defined.
    n = 12
    phi = jnp.linspace(0, 2 * jnp.pi, n)
    t = jnp.stack([jnp.cos(phi) * 0.0 + 0.1, jnp.sin(phi), jnp.cos(phi)], -1)
    t = t / jnp.linalg.norm(t, axis=-1, keepdims=True)
    t = t.at[0].set(jnp.array([1.0, 0.0, 0.0]))
    nrm = rs.TransportFrame().normals(t)
    assert bool(jnp.all(jnp.isfinite(nrm)))
    np.testing.assert_allclose(jnp.sum(nrm * t, -1), 0.0, atol=1e-13)
    np.testing.assert_allclose(jnp.linalg.norm(nrm, axis=-1), 1.0, atol=1e-13)
    # the lab frame is singular there
    lab = rs.LabFrame().normals(jnp.array([[0.0, 0.0, 1.0]]))
    assert not bool(jnp.all(jnp.isfinite(lab)))


@pytest.mark.parametrize(
    "axis,angle",
    [((0, 1, 0), -jnp.pi / 2), ((1, 0, 0), 1.0), ((1, 2, 3), 2.5), ((0, 1, 0), jnp.pi / 2)],
)
def test_frame_indifference(getkey, axis, angle):
    # Energy invariant and forces covariant under rigid rotations, including ones that
    # carry the tangents through +-z (rotations about y by +-90 deg put x^ on -+z^).
    rod = random_rod(8, base="free", intrinsic_strain=(0.1, -0.2, 0.05))
    r, theta = random_configuration(rod, getkey())
    q = rotation(axis, angle)
    r2, theta2 = rotate(rod, r, theta, q)
    e1, e2 = rod.energy(r, theta), rod.energy(r2, theta2)
    for name in ("stretch", "bend", "twist"):
        assert float(getattr(e2, name)) == pytest.approx(float(getattr(e1, name)), rel=1e-10)
    f1, m1 = rod.forces(r, theta)
    f2, m2 = rod.forces(r2, theta2)
    np.testing.assert_allclose(f2, f1 @ q.T, atol=1e-9 * float(jnp.max(jnp.abs(f1))))
    np.testing.assert_allclose(m2, m1, atol=1e-9 * float(jnp.max(jnp.abs(m1))))


def test_lab_and_transport_frames_agree(getkey):
    # The same material configuration described in the two references: identical energy,
    # forces, torques, bead velocities and material spin rates.
    kw = dict(intrinsic_strain=(0.2, 0.1, 0.05), base="free")
    rod_t = random_rod(7, frame=rs.TransportFrame(), **kw)
    rod_l = random_rod(7, frame=rs.LabFrame(), **kw)
    r, theta = random_configuration(rod_t, getkey(), alpha=0.8)
    theta_l = reexpress(rod_t, rod_l, r, theta)
    et, el = rod_t.energy(r, theta), rod_l.energy(r, theta_l)
    assert float(el.total) == pytest.approx(float(et.total), rel=1e-11)
    ft, mt = rod_t.forces(r, theta)
    fl, ml = rod_l.forces(r, theta_l)
    np.testing.assert_allclose(fl, ft, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ml, mt, rtol=1e-9, atol=1e-9)
    yt, yl = rod_t.pack(r, theta), rod_l.pack(r, theta_l)
    dt_, dl = rod_t.drift(0.0, yt), rod_l.drift(0.0, yl)
    np.testing.assert_allclose(dl[: 3 * 8], dt_[: 3 * 8], rtol=1e-9, atol=1e-9)
    # The material spin about each tangent, theta' + b . n', is frame independent.
    v = rod_t.unpack(dt_)[0]
    spin_t = rod_t.unpack(dt_)[1] - rs.twist_rates(rod_t.frame, r, v)
    spin_l = rod_l.unpack(dl)[1] - rs.twist_rates(rod_l.frame, r, v)
    np.testing.assert_allclose(spin_l, spin_t, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("frame", [rs.TransportFrame(), rs.LabFrame()])
def test_twist_rates_match_autodiff(getkey, frame):
    rod = random_rod(9, frame=frame, base="free")
    r, _ = random_configuration(rod, getkey())
    v = jax.random.normal(getkey(), r.shape)
    fast = rs.twist_rates(rod.frame, r, v)
    n, n_dot = jax.jvp(lambda x: normals(rod, x), (r,), (v,))
    reference = -jnp.sum(jnp.cross(rs.tangents(r), n) * n_dot, -1)
    np.testing.assert_allclose(fast, reference, rtol=1e-10, atol=1e-12)


def test_curvature_binormal_magnitude():
    phi = 2.0
    t = jnp.array([[1.0, 0, 0], [np.cos(phi), np.sin(phi), 0]])
    kb = rs.curvature_binormals(t)
    np.testing.assert_allclose(kb, [[0, 0, 2 * np.sin(phi / 2)]], atol=1e-14)


def _chain(key, n=20, bias=0.5):
    u = jax.random.normal(key, (n, 3)).at[:, 0].add(bias)
    steps = u / jnp.linalg.norm(u, axis=1, keepdims=True)
    return jnp.concatenate([jnp.zeros((1, 3)), jnp.cumsum(steps, axis=0)])


def test_transport_normals_are_the_sequential_transport(getkey):
    # n_1 = P(x^ -> t_1) y^, n_k = P(t_{k-1} -> t_k) n_{k-1}, one bond after the other.
    t = rs.tangents(_chain(getkey()))
    ex, ey = jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0])
    expected = [rs.parallel_transport(ex, t[0], ey)]
    for k in range(1, t.shape[0]):
        expected.append(rs.parallel_transport(t[k - 1], t[k], expected[-1]))
    np.testing.assert_allclose(rs.TransportFrame().normals(t), jnp.stack(expected), atol=1e-13)


@pytest.mark.parametrize("frame", [rs.TransportFrame(), rs.LabFrame()])
def test_transport_twist_is_the_angle_to_the_carried_normal(getkey, frame):
    # A finite step: the angle about t_new from the new normal to the old normal carried
    # by parallel transport, straight from the definition.
    r_old = _chain(getkey())
    r_new = r_old + 0.05 * jax.random.normal(getkey(), r_old.shape)
    t_old, t_new = rs.tangents(r_old), rs.tangents(r_new)
    carried = rs.parallel_transport(t_old, t_new, frame.normals(t_old))
    expected = signed_angle(frame.normals(t_new), carried, t_new)
    np.testing.assert_allclose(frame.transport_twist(t_old, t_new), expected, atol=1e-12)
