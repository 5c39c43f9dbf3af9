"""Linear stability of the twirling state: spectrum, omega_c, Gamma(eps) and chi(eps).

In the co-rotating variables of `Rod` (positions and psi = theta - Theta(t)) the
twirling state of an isotropic rod is a fixed point, so its stability is the spectrum of
the drift Jacobian there. The driven state is not an equilibrium: the Jacobian is not
symmetric and the instability is a Hopf pair, Gamma +- i chi.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from jaxtyping import Array, Float

from ._drive import ConstantDrive
from ._exported import disk_cached
from ._frames import LabFrame
from ._rod import Rod
from ._shapes import twirling_state


__all__ = [
    "twirling_fixed_point",
    "stability_jacobian",
    "spectrum",
    "leading_eigenvalue",
    "critical_frequency",
    "CriticalPoint",
    "growth_rate",
]


def _with_omega(rod: Rod, omega) -> Rod:
    return eqx.tree_at(lambda m: m.drive, rod, ConstantDrive(omega))


def _check(rod: Rod):
    if rod.base != "clamped":
        raise ValueError(
            f"stability analysis needs base='clamped' (got {rod.base!r}): a sliding or "
            "free base adds neutral rigid-body modes."
        )
    if not isinstance(rod.drive, ConstantDrive):
        raise ValueError("stability analysis needs a ConstantDrive.")
    strain = np.asarray(rod.intrinsic_strain)
    if np.any(strain[:2] != 0):
        raise ValueError(
            "intrinsic_strain: the twirling state is a fixed point only without intrinsic "
            "curvature (Omega^0_1 = Omega^0_2 = 0)."
        )


def _analysis_rod(rod: Rod) -> Rod:
    # The twirling state lies on the x axis, far from the lab frame's singular +-z, and
    # the spectrum does not depend on the reference frame (a change of variables), so
    # use the lab frame: its Jacobian compiles several times faster.
    return eqx.tree_at(lambda m: m.frame, rod, LabFrame())


_NEWTON_ITERATIONS = 8


def _tridiagonal_seeds(n: int) -> np.ndarray:
    # On the straight shape a twist angle acts only on its own bond and its two
    # neighbours (the twist strains of its two joints; no force, so no velocity), so
    # the Jacobian is tridiagonal and three products with the columns of every third
    # bond give all of it: 3 instead of N - 1 forward passes.
    return (np.arange(n)[None, :] % 3 == np.arange(3)[:, None]).astype(float)


def _tridiagonal(products, n: int):
    """The tridiagonal (n, n) matrix from its products (3, n) with `_tridiagonal_seeds`."""
    k = np.arange(n)
    # entry (i, j), |i - j| <= 1, sits in row i of the product of colour j % 3
    rows = np.concatenate([k, k[1:], k[:-1]])
    columns = np.concatenate([k, k[:-1], k[1:]])
    values = products[columns % 3, rows]
    return jnp.zeros((n, n), products.dtype).at[rows, columns].set(values)


def _twist_newton(psi, residual, products):
    """One Newton step of the twist angles `psi` on the straight shape, from the twist
    `residual` there and its products with `_tridiagonal_seeds` (3, bonds - 1)."""
    return psi - jnp.linalg.solve(_tridiagonal(products, psi.shape[0]), residual)


def _twist_indices(rod: Rod) -> np.ndarray:
    """Where psi_2 ... psi_N sit in the state (psi_1 is driven)."""
    return 3 * rod.n_beads + np.arange(1, rod.n_bonds)


@eqx.filter_jit
def twirling_fixed_point(rod: Rod) -> Float[Array, " state"]:
    """The twirling state as a root of the co-rotating drift: Newton from the analytic
    linear twist profile (the straight shape is exact by symmetry), a fixed 8
    iterations. The profile is within round-off of the root for a uniform rod, and
    Newton converges quadratically from it, so 8 iterations reach round-off whenever
    the start is within the basin; a stopping test at round-off level never fires.
    The Jacobian of the twist residual on the straight shape is tridiagonal and is
    built from three forward passes (were a coupling wider, the iteration would
    still converge from round-off, linearly)."""
    y0 = twirling_state(rod)
    idx = _twist_indices(rod)
    seeds = jnp.asarray(_tridiagonal_seeds(idx.size))

    def residual(psi):
        return rod.drift(0.0, y0.at[idx].set(psi))[idx]

    def newton(_, psi):
        _, products = jax.vmap(lambda v: jax.jvp(residual, (psi,), (v,)))(seeds)
        return _twist_newton(psi, residual(psi), products)

    return y0.at[idx].set(jax.lax.fori_loop(0, _NEWTON_ITERATIONS, newton, y0[idx]))


@eqx.filter_jit
def stability_jacobian(rod: Rod) -> Float[Array, "dof dof"]:
    """Jacobian of the drift at the twirling fixed point, on the free coordinates
    (free positions, then psi_2 ... psi_N), in 1/tau0.

    The fixed point is `twirling_fixed_point`'s, and the Jacobian is the same to the
    bit, but one loop computes both: each pass is one batch of `b` forward products of
    the drift, first the Newton iterations' three tridiagonal seeds (padded with zeros)
    and then the columns, `b` at a time. XLA compiles that one product instead of two
    (the Newton's and the full Jacobian's): half the compile time (4.7 against 9.2 s at
    N = 30, 100 and 300); the run time is 14 against 10 ms at N = 30, 1.1 against 1.7 s
    at N = 300."""
    rod = _analysis_rod(rod)
    y0 = twirling_state(rod)
    size, idx = y0.shape[0], _twist_indices(rod)
    b = 3 * math.ceil(math.sqrt(size) / 3)  # products per pass
    chunks = -(-size // b)
    newton = np.zeros((b, size))
    newton[:3, idx] = _tridiagonal_seeds(idx.size)

    def one_pass(i, carry):
        y, jac = carry
        # the columns' seeds are made here, not stored: (8 + chunks) b x size constants
        # would make the program grow as N^2 (14 MB at N = 200)
        first = (i - _NEWTON_ITERATIONS) * b
        columns = (first + jnp.arange(b)[:, None] == jnp.arange(size)[None, :]).astype(y.dtype)
        seeds = jnp.where(i < _NEWTON_ITERATIONS, jnp.asarray(newton, y.dtype), columns)
        drift, products = jax.vmap(lambda v: jax.jvp(lambda z: rod.drift(0.0, z), (y,), (v,)))(
            seeds
        )

        def newton_step(y, jac):
            return y.at[idx].set(_twist_newton(y[idx], drift[0, idx], products[:3, idx])), jac

        def store_columns(y, jac):
            return y, jax.lax.dynamic_update_slice(jac, products.T, (0, first))

        return jax.lax.cond(i < _NEWTON_ITERATIONS, newton_step, store_columns, y, jac)

    jac = jnp.zeros((size, chunks * b), y0.dtype)
    _, jac = jax.lax.fori_loop(0, _NEWTON_ITERATIONS + chunks, one_pass, (y0, jac))
    free = rod.layout.free_state
    return jac[np.ix_(free, free)]


# Loaded from disk by a later process, where a folder for it is enabled.
_stability_jacobian_cached = disk_cached(
    stability_jacobian, lambda *args, **kwargs: jax.tree.structure(0)
)


def spectrum(rod: Rod) -> np.ndarray:
    """Eigenvalues of `stability_jacobian`, sorted by decreasing real part (1/tau0)."""
    _check(rod)
    ev = np.linalg.eigvals(np.asarray(_stability_jacobian_cached(rod)))
    return ev[np.argsort(-ev.real)]


def leading_eigenvalue(rod: Rod) -> complex:
    """The eigenvalue with the largest real part, with Im >= 0 (Gamma + i chi)."""
    ev = spectrum(rod)
    lead = ev[0]
    return complex(lead.real, abs(lead.imag))


def growth_rate(rod: Rod, omega) -> tuple[float, float]:
    """(Gamma, chi) of the leading mode at drive `omega` (reduced units, 1/tau0)."""
    lam = leading_eigenvalue(_with_omega(rod, jnp.asarray(omega, dtype=float)))
    return lam.real, lam.imag


@dataclasses.dataclass(frozen=True)
class CriticalPoint:
    """Result of `critical_frequency`.

    - `omega_c`: drive frequency at which the leading pair crosses Re = 0 (1/tau0).
    - `chi_c`: its imaginary part there, the whirl frequency at onset (rad/tau0).
    - `tolerance`: absolute tolerance on `omega_c` of the root finder (1/tau0).
    - `residual`: Re(lambda) at `omega_c` (1/tau0).
    - `omega_c_theory`: eq. (6) for the same rod, `critical_frequency_theory` (1/tau0).
    """

    omega_c: float
    chi_c: float
    tolerance: float
    residual: float
    omega_c_theory: float

    @property
    def ratio(self) -> float:
        """omega_c / omega_c_theory: the bead model's critical frequency over eq. (6)."""
        return self.omega_c / self.omega_c_theory


def _bracket(f, guess, width=0.5):
    lo, hi = (1 - width) * guess, (1 + width) * guess
    for _ in range(20):
        if f(lo) < 0 < f(hi):
            return lo, hi
        step = hi - lo  # move past the end that failed, by twice the width
        if f(lo) >= 0:
            lo, hi = max(lo - 2 * step, lo / 2), lo
        else:
            lo, hi = hi, min(hi + 2 * step, 2 * hi)
    raise RuntimeError("could not bracket the critical frequency")


def _critical_point(rod: Rod, rtol: float, guess: float | None = None) -> CriticalPoint:
    _check(rod)
    from ._units import critical_frequency_theory

    theory = critical_frequency_theory(
        rod.n_bonds,
        float(rod.bend_modulus) / rod.n_bonds,
        float(rod.rotational_mobility),
    )
    if guess is not None and not (np.isfinite(guess) and guess > 0):
        raise ValueError(f"guess must be a finite omega_c > 0 (1/tau0), got {guess!r}.")
    seen = {}  # each spectrum is one dense Jacobian and eigensolve: never twice

    def rate(omega):
        if omega not in seen:
            seen[omega] = growth_rate(rod, omega)
        return seen[omega]

    lo, hi = _bracket(lambda w: rate(w)[0], theory if guess is None else guess,
                      0.5 if guess is None else 0.02)  # fmt: skip
    tol = rtol * theory
    omega_c = scipy.optimize.brentq(
        lambda w: rate(w)[0], lo, hi, xtol=tol, rtol=4 * np.finfo(float).eps
    )
    gamma, chi = rate(omega_c)
    return CriticalPoint(
        omega_c=omega_c, chi_c=chi, tolerance=tol, residual=gamma, omega_c_theory=theory
    )


@eqx.filter_custom_jvp
def _omega_c(rod, *, rtol):
    return jnp.asarray(_critical_point(rod, rtol).omega_c)


@_omega_c.def_jvp
def _omega_c_jvp(primals, tangents, *, rtol):
    # Implicit function theorem on Re lambda(omega, p) = 0, with the eigenvalue
    # derivative d lambda = u^H dJ v / (u^H v) from the left and right eigenvectors.
    (rod,) = primals
    (rod_dot,) = tangents
    omega_c = _critical_point(rod, rtol).omega_c
    jac = np.asarray(stability_jacobian(_with_omega(rod, jnp.asarray(omega_c))))
    ev, left, right = _eig_left_right(jac)
    k = int(np.argmax(ev.real))
    u, v = left[:, k], right[:, k]
    norm = np.vdot(u, v)

    def re_lambda(omega, r):
        # u^H J v with J v by forward mode through the fixed point and the drift, so no
        # reverse pass through a Jacobian is ever compiled.
        r = _analysis_rod(_with_omega(r, omega))
        y = twirling_fixed_point(r)
        idx = r.layout.free_state

        def drift(z):
            return r.drift(0.0, y.at[idx].set(z))[idx]

        _, jv_re = jax.jvp(drift, (y[idx],), (jnp.asarray(v.real),))
        _, jv_im = jax.jvp(drift, (y[idx],), (jnp.asarray(v.imag),))
        return jnp.real(jnp.vdot(jnp.asarray(u), jax.lax.complex(jv_re, jv_im)) / norm)

    omega0 = jnp.asarray(omega_c)
    _, d_omega = jax.jvp(lambda w: re_lambda(w, rod), (omega0,), (jnp.ones(()),))
    rod_dot = jax.tree_util.tree_map(
        lambda t, p: jnp.zeros_like(p) if t is None else t,
        rod_dot,
        rod,
        is_leaf=lambda x: x is None,
    )
    _, d_param = jax.jvp(lambda r: re_lambda(omega0, r), (rod,), (rod_dot,))
    return omega0, -d_param / d_omega


def _eig_left_right(a):
    ev, right = np.linalg.eig(a)
    evl, left = np.linalg.eig(a.conj().T)
    # pair left eigenvectors with the right ones: eigenvalues of A^H are conjugates
    order = [int(np.argmin(np.abs(evl.conj() - e))) for e in ev]
    return ev, left[:, order], right


def critical_frequency(
    rod: Rod, rtol: float = 1e-10, *, guess: float | None = None
) -> CriticalPoint:
    """omega_c of `rod` (its drive frequency is ignored): where the leading Hopf pair of
    the twirling state crosses zero, by Brent's method to `rtol` relative to eq. (6).

    Each evaluation is a dense Jacobian and its eigenvalues, O(N^3): the root is first
    bracketed from eq. (6) by +-50 %, or with `guess` (an estimate of omega_c in
    1/tau0, e.g. from a shorter rod) by +-2 %, widened until it changes sign, which
    saves a few evaluations for a long rod.

    `critical_frequency_value(rod)` is the differentiable form (`jax.grad` with respect
    to any array field of `rod`, e.g. the twist modulus), not jittable.
    """
    return _critical_point(rod, rtol, guess)


def critical_frequency_value(rod: Rod, rtol: float = 1e-10) -> Float[Array, ""]:
    """omega_c as a JAX scalar, differentiable with respect to the rod's parameters."""
    return _omega_c(rod, rtol=rtol)
