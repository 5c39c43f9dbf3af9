import contextlib
import dataclasses
import importlib.util
import pathlib
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import rodsde as rs


def random_rod(n_bonds=6, base="clamped", frame=None, mobility=None, **kwargs):
    kwargs.setdefault("bend_modulus", 40.0)
    kwargs.setdefault("twist_modulus", 70.0)
    kwargs.setdefault("drive", 2.0)
    return rs.Rod(n_bonds=n_bonds, base=base, frame=frame, mobility=mobility, **kwargs)


def undriven_chain(bend=3.0, twist=3.0, n_bonds=4, hydro=True):
    """A thermal (k_BT = 1), undriven, clamped chain: its equilibrium is Boltzmann."""
    return rs.Rod(
        n_bonds=n_bonds,
        bend_modulus=bend,
        twist_modulus=twist,
        temperature=1.0,
        mobility=rs.RotnePrager() if hydro else rs.FreeDraining(),
    )


class Interrupted(Exception):
    """Raised by `interrupt_after` to stop a run from inside its progress callback."""


def interrupt_after(chunk):
    """A `simulate` progress callback that interrupts the run after chunk `chunk`
    (counted from 0), as a crash between two chunks would."""

    def progress(report):
        if report.chunk == chunk:
            raise Interrupted

    return progress


def random_configuration(rod, key, alpha=1.2, noise=0.08):
    """A generic bent, stretched and twisted configuration (base on the x axis)."""
    k1, k2 = jax.random.split(key)
    r, _ = rod.unpack(rs.arc(rod, alpha, azimuth=0.4))
    r = r + noise * jax.random.normal(k1, r.shape)
    r = r.at[0].set(jnp.zeros(3)).at[1].set(jnp.array([1.0, 0.0, 0.0]))
    theta = 0.4 * jax.random.normal(k2, (rod.n_bonds,))
    return r, theta


def folded_configuration(rod, gap=0.7):
    """A hairpin: the chain runs along +x from the base, turns and comes back at a
    distance `gap` (a), so beads of the two strands face each other closer than a
    diameter (the overlap branch of the Rotne-Prager tensor)."""
    n = rod.n_beads
    out = (n + 1) // 2
    i = np.arange(n)
    x = np.where(i < out, i, 2 * (out - 1) - i + 0.5).astype(float)
    y = np.where(i < out, 0.0, gap)
    r = np.stack([x, y, 0.1 * np.sin(i)], axis=1)
    r[:2, 2] = 0.0
    return jnp.asarray(r)


def boltzmann_bends(rod, seed=0):
    """Bead positions of a clamped chain (first bond along +x, unit bonds) whose turning
    angles are drawn from the exact Boltzmann distribution of the bend energy
    A (1 - cos phi) at k_BT = 1: u = 1 - cos phi from p(u) ~ exp(-A u) on [0, 2], the
    azimuth uniform (the bond directions are a Markov chain)."""
    rng = np.random.default_rng(seed)
    a = float(rod.bend_modulus)
    t = np.array([1.0, 0.0, 0.0])
    ts = [t]
    for _ in range(rod.n_bonds - 1):
        u = -np.log(1 - rng.uniform() * (1 - np.exp(-2 * a))) / a
        cos, azimuth = 1 - u, rng.uniform(0, 2 * np.pi)
        e1 = np.cross(t, [0.0, 0.0, 1.0] if abs(t[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(t, e1)
        sin = np.sqrt(max(0.0, 1 - cos**2))
        t = cos * t + sin * (np.cos(azimuth) * e1 + np.sin(azimuth) * e2)
        ts.append(t)
    r = np.concatenate([np.zeros((1, 3)), np.cumsum(ts, axis=0)])
    return jnp.asarray(r)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return jnp.asarray(np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k)


def normals(rod, r):
    """The reference normals of `rod`'s twist angles at positions `r` (bonds, 3)."""
    return rod.frame.normals(rs.tangents(r))


def reexpress(rod_from, rod_to, r, theta, r_new=None):
    """Angles in `rod_to`'s reference frame for the material frames that `theta`
    describes in `rod_from`'s frame (optionally after moving the beads to `r_new`
    rigidly, i.e. with frames carried by the same rotation, see `rotate`)."""
    t = rs.tangents(r)
    d1, _ = rs.material_frames(t, normals(rod_from, r), theta)
    n_to = normals(rod_to, r)
    b_to = jnp.cross(t, n_to)
    new = jnp.arctan2(jnp.sum(d1 * b_to, -1), jnp.sum(d1 * n_to, -1))
    return same_branch(theta, new)


def same_branch(theta, new):
    """`new` shifted by multiples of 2 pi to follow `theta` smoothly along the chain."""
    shift = np.unwrap(np.angle(np.exp(1j * np.asarray(new - theta))))
    return theta + jnp.asarray(shift)


def rotate(rod, r, theta, q):
    """Rigidly rotate positions and material frames by `q`; return (r', theta')."""
    t = rs.tangents(r)
    d1, _ = rs.material_frames(t, normals(rod, r), theta)
    r2 = r @ q.T
    d1r = d1 @ q.T
    t2 = rs.tangents(r2)
    n2 = normals(rod, r2)
    b2 = jnp.cross(t2, n2)
    theta2 = jnp.arctan2(jnp.sum(d1r * b2, -1), jnp.sum(d1r * n2, -1))
    return r2, same_branch(theta, theta2)


STUDIES = pathlib.Path(__file__).resolve().parent.parent / "studies"


def load_study(name):
    """The study script `studies/<name>.py` as a module (with `studies/` on `sys.path`,
    as when it runs as a script, for its shared `_common`)."""
    if str(STUDIES) not in sys.path:
        sys.path.insert(0, str(STUDIES))
    spec = importlib.util.spec_from_file_location(name, STUDIES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@contextlib.contextmanager
def count_compiles():
    """Collects the durations of the programs compiled inside the block, by XLA or
    loaded from the persistent compilation cache (the test session keeps one)."""
    compiles = []
    events = (
        "/jax/core/compile/backend_compile_duration",
        "/jax/compilation_cache/cache_retrieval_time_sec",
    )

    def listen(event, duration, **kwargs):
        if event in events:
            compiles.append(duration)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield compiles
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


def thermal_steps(rod, y0, dt, keys, solver=None, t0=0.0):
    """One step of size `dt` of `rodsde.solve_thermal` from `y0` for each of `keys`
    (independent Brownian increments): the states after it, shape `(keys, state)`."""

    def step(key):
        sol = rs.solve_thermal(rod, y0, jnp.asarray(t0), 1, jnp.asarray(dt), key, solver=solver)
        return sol.ys[0]

    return eqx.filter_vmap(step)(keys)


# Position coordinates (flat index 3 i + alpha) each base holds: the clamp all of
# beads 0 and 1, the axial base their y and z.
HELD = {"clamped": [0, 1, 2, 3, 4, 5], "axial": [1, 2, 4, 5], "free": []}


def rotne_prager_matrix(r):
    """The Rotne-Prager-Yamakawa mobility (units mu0) of beads of diameter 1 at `r`,
    straight from the pair formula in numpy."""
    r = np.asarray(r, float)
    n = len(r)
    mu = np.zeros((3 * n, 3 * n))
    for i in range(n):
        for j in range(n):
            d = r[i] - r[j]
            x = np.linalg.norm(d)
            if i == j:
                block = np.eye(3)
            else:
                rr = np.outer(d, d) / x**2
                if x >= 1:
                    iso, aniso = 1 + 1 / (6 * x**2), 1 - 1 / (2 * x**2)
                    block = 3 / (8 * x) * (iso * np.eye(3) + aniso * rr)
                else:
                    block = (1 - 9 * x / 16) * np.eye(3) + 3 * x / 16 * rr
            mu[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] = block
    return mu


def schur_mobility(r, base):
    """Mobility of the free coordinates with the `base` coordinates held by virtual
    forces: mu_ff - mu_fc mu_cc^-1 mu_cf; returns (free indices, it, plain mu_ff)."""
    mu = rotne_prager_matrix(r)
    c = np.asarray(HELD[base], int)
    f = np.setdiff1d(np.arange(len(mu)), c)
    mff = mu[np.ix_(f, f)]
    if c.size == 0:
        return f, mff, mff
    coupling = mu[np.ix_(f, c)] @ np.linalg.solve(mu[np.ix_(c, c)], mu[np.ix_(c, f)])
    return f, mff - coupling, mff


def write_results(path, times, positions, psi, omega=0.0, base="free", frame="TransportFrame"):
    """A results file (`rodsde.ResultsFile`) holding the given frames, for the readers:
    `positions` (times, beads, 3) and co-rotating angles `psi` (times, bonds) under a
    constant drive `omega`. The twist density is computed from them, R, the end azimuth
    and chi from the free end; the other series are made up (M = 100 + t)."""
    times = np.asarray(times, float)
    positions = np.asarray(positions, float)
    psi = np.asarray(psi, float)
    n_bonds = positions.shape[1] - 1
    reference = {"TransportFrame": rs.TransportFrame, "LabFrame": rs.LabFrame}[frame]()
    theta = psi + omega * times[:, None]
    twist = jax.vmap(lambda r, th: rs.twist_density(r, th, reference))(
        jnp.asarray(positions), jnp.asarray(theta)
    )
    end = positions[:, -1]
    azimuth = np.unwrap(np.arctan2(end[:, 2], end[:, 1]))
    obs = {name: np.zeros(len(times)) for name in rs._io._TIME_SERIES}
    obs.update(
        end_radius=np.hypot(end[:, 1], end[:, 2]),
        end_azimuth=azimuth,
        chi=np.gradient(azimuth, times) if len(times) > 1 else np.zeros(1),
        base_torque=100.0 + times,
        omega=np.full(len(times), float(omega)),
        twist_density=np.asarray(twist),
    )
    results = rs.ResultsFile(path)
    reduced = dict(n_bonds=n_bonds, persistence_ratio=10.0, omega_ratio=1.0, omega_c_theory=3.0)
    results.create(n_bonds, dict(reduced=reduced, thermal=False, base=base, frame=frame))
    results.append(0, times, positions, psi, obs, dt_last=0.1)
    return path


def whirling_rod(n_frames=7, n_bonds=8, alpha=1.0, chi=0.5, omega=2.0):
    """(times, positions, psi) of an arc of bending angle `alpha` turning rigidly about x
    at `chi`, its angles psi growing linearly along the chain and in time."""
    times = 0.3 * np.arange(n_frames)
    rod = random_rod(n_bonds=n_bonds)
    r0, _ = rod.unpack(rs.arc(rod, alpha))
    positions = np.stack([np.asarray(r0) @ np.asarray(rotation([1, 0, 0], chi * t)).T
                          for t in times])  # fmt: skip
    psi = 0.05 * np.arange(n_bonds)[None, :] * (1 + times[:, None]) - omega * times[:, None]
    return times, positions, psi


def bend_and_twist_samples(rod, ys):
    """1 - cos(bend angle) at each interior bead and the twist strain Omega_3 there,
    from states `ys` of shape (runs, times, state)."""
    r = ys[..., : 3 * rod.n_beads].reshape(*ys.shape[:2], rod.n_beads, 3)
    psi = ys[..., 3 * rod.n_beads :]
    t = jax.vmap(jax.vmap(rs.tangents))(r)
    u = 1 - jnp.sum(t[..., :-1, :] * t[..., 1:, :], axis=-1)
    omega3 = jax.vmap(jax.vmap(lambda r, th: rs.strains(r, th, rod.frame).twist))(r, psi)
    return u, omega3


@dataclasses.dataclass(frozen=True)
class Echo(rs.AbstractProtocol):
    """A sweep protocol without physics, for tests of the sweep machinery (Dask, the
    store, killed processes): each point waits `delay` s and returns numbers made from
    its parameters (after the memory check of its rod), so that no worker compiles
    anything."""

    delay: float = 0.0
    frames: int = 3
    kind = "echo"
    batchable = True

    def outputs(self):
        return dict(
            state=rs.Output((), "str", "1", "the shape"),
            value=rs.Output((), "f8", "1", "omega_ratio * alpha"),
            series=rs.Output(("frame",), "f8", "rad", "alpha at each frame"),
        )

    def extra_dims(self):
        return {"frame": self.frames}

    def run(self, points):
        for p in points:
            rs.check_memory(p.bonds)  # as a rod would be: a point too large fails
        time.sleep(self.delay * len(points))
        return [
            dict(
                state=p.shape,
                value=p.omega_ratio * p.alpha,
                series=np.full(self.frames, p.alpha),
            )
            for p in points
        ]


def fake_outputs(protocol, value: int) -> dict:
    """Outputs of `protocol`'s names, types and shapes, every value made from `value`."""
    sizes = protocol.extra_dims()
    out = {}
    for name, o in protocol.outputs().items():
        scalar = {"f8": float(value), "i8": value, "bool": True, "str": f"s{value}"}[o.dtype]
        if o.dims:
            shape = tuple(sizes[d] for d in o.dims)
            out[name] = np.full(shape, scalar, dtype=object if o.dtype == "str" else None)
        else:
            out[name] = scalar
    return out


def synthetic_diagram(n_bonds=4, reference=2.0):
    """A `rodsde.BifurcationDiagram` made up by hand (no computation): a twirling branch
    of 5 points in omega, stable below its Hopf point at 3.5 (between points 2 and 3),
    and a whirling branch of 6 points that leaves it downwards and turns at a fold at
    2.2 (between points 2 and 3), stable after it. Every series is distinct per point."""
    state = 4 * n_bonds + 3

    def point(kind, branch, index, parameter, y):
        return rs.BifurcationPoint(
            kind=kind, branch=branch, index=index, parameter=parameter, chi=0.5 * parameter,
            eigenvalue=complex(0.0, 1.5 if kind == "hopf" else 0.0), velocity=0.0,
            base_torque=10 * parameter, end_radius=0.1 * parameter, extension=0.9, y=y,
            refined=True, bracket=(parameter - 0.1, parameter + 0.1),
        )  # fmt: skip

    def branch(name, values, stable, rotating, bifurcations):
        k = np.arange(len(values), dtype=float)
        sign = np.where(stable, -1.0, 1.0)  # Re of the leading eigenvalue
        eigenvalues = sign[:, None] * (1.0 + k[:, None]) + 1j * np.arange(8.0)[None, :]
        return rs.Branch(
            name=name, parameter="omega", rotating=rotating, values=np.asarray(values, float),
            chi=0.5 * k if rotating else np.zeros(len(k)), velocity=0.01 * k,
            base_torque=100.0 + k, end_radius=0.2 * k, extension=1.0 - 0.1 * k,
            ys=np.arange(len(k) * state, dtype=float).reshape(len(k), state),
            eigenvalues=eigenvalues, stable=np.asarray(stable), arclength=0.3 * k,
            stop="bounds", bifurcations=tuple(bifurcations), newton_iterations=7 * len(k),
        )  # fmt: skip

    hopf = point("hopf", "twirling", 2, 3.5, np.zeros(state))
    fold = point("fold", "whirling", 2, 2.2, np.ones(state))
    twirling = branch("twirling", [1, 2, 3, 4, 5], [1, 1, 1, 0, 0], False, [hopf])
    whirling = branch("whirling", [3.4, 3, 2.3, 2.4, 3, 4], [0, 0, 0, 1, 1, 1], True, [fold])
    direction = rs.HopfDirection(
        parameter=3.5, chi=1.5, rotation_sign=-1, growth_derivative=0.2, c2=-4.0,
        lyapunov=0.8, amplitudes=(0.005, 0.01),
    )  # fmt: skip
    return rs.BifurcationDiagram(twirling, whirling, direction, "omega", reference, 1.25)
