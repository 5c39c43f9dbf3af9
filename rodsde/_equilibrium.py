"""Equilibrium statistics of the undriven chain: exact, and as a fixed-step scheme samples
them in the linear-noise approximation."""

import equinox as eqx
import numpy as np
import scipy.linalg as sl
from jaxtyping import Array, Float

from ._diffusion import diffusion
from ._jacobian import stiff_jacobian
from ._rod import Rod


__all__ = ["clamped_chain_statistics", "stationary_covariance"]

SCHEMES = ("exact", "explicit", "implicit")


@eqx.filter_jit
def _linear_noise(rod: Rod, y):
    """J = `stiff_jacobian` and G G^T at `y` (t = 0)."""
    g = diffusion(rod, y)
    return stiff_jacobian(rod, 0.0, y), g @ g.T


def _bond_length_moments(stretch_modulus: float) -> tuple[float, float]:
    """<b>, <b^2> (a, a^2) for p(b) ~ b^2 exp(-K (b - 1)^2 / 2), b > 0 (k_BT = 1)."""
    width = 1 / np.sqrt(stretch_modulus)
    b = np.linspace(max(0.0, 1 - 40 * width), 1 + 40 * width, 200_001)
    # uniform grid, integrand negligible at both ends: plain sums are spectrally accurate
    w = b**2 * np.exp(-0.5 * stretch_modulus * (b - 1) ** 2)
    return float(np.sum(w * b) / np.sum(w)), float(np.sum(w * b**2) / np.sum(w))


def clamped_chain_statistics(
    n_bonds: int, bend_modulus: float, stretch_modulus: float, twist_modulus: float
) -> dict[str, float | np.ndarray]:
    """Exact Boltzmann averages of the undriven bead chain clamped at its base (beads 0
    and 1 held, first bond along +x), k_BT = 1, no intrinsic strain.

    The bend energy A (1 - cos phi) per interior bead makes the bond directions a Markov
    chain with E[t_k | t_j] = L^(k-j) t_j, L = coth A - 1/A; bond lengths and twists
    are independent of the directions. Returned (lengths in a, moduli in k_BT a):

    - `tangent_correlation` (bonds,): <t_0 . t_k> = L^k.
    - `bend`: <1 - cos phi> at each interior bead.
    - `end_tilt`: <1 - cos alpha>, alpha the angle of the last bond to the axis.
    - `end_extension`: <x_N - x_0>.
    - `end_transverse`: <(y_N - y_0)^2 + (z_N - z_0)^2>.
    - `twist`: <Omega_3^2> = 1/C (1/a^2) at each interior bead; <Omega_3> = 0.
    """
    if isinstance(n_bonds, bool) or int(n_bonds) != n_bonds or n_bonds < 2:
        raise ValueError(f"n_bonds must be an integer >= 2, got {n_bonds!r}.")
    n_bonds = int(n_bonds)
    for name, value in (
        ("bend_modulus", bend_modulus),
        ("stretch_modulus", stretch_modulus),
        ("twist_modulus", twist_modulus),
    ):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value}.")
    a = float(bend_modulus)
    if a < 1e-3:  # coth a - 1/a cancels: its series, to O(a^5)
        lang_over_a = 1 / 3 - a**2 / 45 + 2 * a**4 / 945
    else:
        lang_over_a = (1 / np.tanh(a) - 1 / a) / a
    lang = a * lang_over_a
    cos2 = 1 - 2 * lang_over_a  # <cos^2 phi> of the one-bead kernel
    p2 = (3 * cos2 - 1) / 2  # <P_2(cos phi)>, so <(t_k . x)^2> = (1 + 2 p2^k) / 3
    k = np.arange(n_bonds)
    corr = lang**k
    axial2 = (1 + 2 * p2**k) / 3
    b1, b2 = _bond_length_moments(float(stretch_modulus))
    mean_b = np.where(k == 0, 1.0, b1)  # the first bond is held at length a
    mean_b2 = np.where(k == 0, 1.0, b2)
    lag = k[None, :] - k[:, None]
    upper = lag > 0
    pair = np.where(upper, np.outer(mean_b, mean_b) * lang ** np.abs(lag), 0.0)
    r2 = np.sum(mean_b2) + 2 * np.sum(pair)
    rx2 = np.sum(mean_b2 * axial2) + 2 * np.sum(pair * axial2[:, None])
    return dict(
        tangent_correlation=corr,
        bend=float(1 - lang),
        end_tilt=float(1 - corr[-1]),
        end_extension=float(np.sum(mean_b * corr)),
        end_transverse=float(r2 - rx2),
        twist=1 / float(twist_modulus),
    )


def stationary_covariance(
    rod: Rod, y: Float[Array, " state"], dt: float | None = None, scheme: str = "exact"
) -> np.ndarray:
    """Stationary covariance (state, state) of the fluctuations about a fixed point `y`
    (an undriven rest state), in the linear-noise approximation dy = J dy dt + G dW,
    J = `rodsde.stiff_jacobian`, G = `rodsde.diffusion`.

    - `exact`: the SDE itself, J P + P J^T + G G^T = 0; equal to k_BT times the inverse
      of the elastic Hessian on the mobile coordinates (fluctuation-dissipation).
    - `explicit`: what `GeometricEulerMaruyama` samples at step `dt`,
      P = (I + dt J) P (I + dt J)^T + dt G G^T: a mode of rate lambda has its variance
      raised by 1 / (1 - lambda dt / 2).
    - `implicit`: what `LinearlyImplicitEulerMaruyama` samples, with M = (I - dt J)^-1,
      P = M P M^T + dt M G G^T M^T: variance lowered by 1 / (1 + lambda dt / 2).

    Rows and columns of held coordinates are zero.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}.")
    if scheme != "exact" and (dt is None or not np.isfinite(dt) or dt <= 0):
        raise ValueError(f"dt must be finite and > 0 for scheme {scheme!r}, got {dt}.")
    jac, q = map(np.asarray, _linear_noise(rod, y))
    active = np.nonzero(np.diag(q) > 0)[0]
    jac, q = jac[np.ix_(active, active)], q[np.ix_(active, active)]
    eye = np.eye(active.size)
    if scheme == "exact":
        p = sl.solve_continuous_lyapunov(jac, -q)
    elif scheme == "explicit":
        p = sl.solve_discrete_lyapunov(eye + dt * jac, dt * q)
    else:
        m = np.linalg.inv(eye - dt * jac)
        p = sl.solve_discrete_lyapunov(m, dt * m @ q @ m.T)
    out = np.zeros((rod.state_size, rod.state_size))
    out[np.ix_(active, active)] = 0.5 * (p + p.T)
    return out
