"""omega_c / omega_c_theory and the overwhirled state against N, at L_p/L = 1e3.

omega_c is where the leading Hopf pair of the twirling state crosses zero (linear
stability, `rodsde.critical_frequency`); omega_c_theory is eq. (6), 8.9 mu_r A / L^2 with
the rotational mobility per length and L = N a (`rodsde.CriticalPoint.ratio`).
Slender-body theory is the limit of a thin filament, so the ratio should approach 1 as
N = L/a grows. With hydrodynamics the study also finds the overwhirled state at
omega = 1.2 omega_c_theory as a relative equilibrium (`rodsde.relative_equilibrium`):
from the bifurcation diagram at the smallest N, then at each N from the previous one
resampled (`rodsde.resample_state`) and relaxed for 10/omega_c (`relax_time`); and from
there the fold of its branch, the lower end of the bistable window, by continuation
down in omega (`rodsde.continuation`).

    python studies/omega_c_convergence.py            # N = 10 ... 300
    python studies/omega_c_convergence.py --quick    # N = 6, 10 (free draining 6),
                                                     # overwhirled 10, 14 (tests)

Writes omega_c_convergence.png and .json to --out.
"""

import os


# The study is compile-bound (two dense Jacobians compiled per N): XLA:CPU without
# the fusion emitters and at LLVM level 1 compiles them ~3x faster and runs them as fast
# (the test suite's settings, tests/conftest.py). Set before the CPU backend starts.
os.environ["XLA_FLAGS"] = (
    os.environ.get("XLA_FLAGS", "")
    + " --xla_cpu_use_fusion_emitters=false --xla_backend_optimization_level=1"
).strip()

import time

import _common
import numpy as np
import scipy.optimize

import rodsde as rs


OMEGA = 1.2  # omega / omega_c_theory of the overwhirled state
FOLD_UP_TO = 300  # the fold's continuation (16-44 points, up to ~200 Jacobians) up to this N
RELAX = 10.0  # time (1/omega_c) a resampled state relaxes before Newton


def critical(n, hydro, guess_ratio=None):
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.0)
    rod = rs.Rod.from_reduced(params, hydrodynamics=hydro)
    tick = time.perf_counter()
    guess = None if guess_ratio is None else guess_ratio * params.omega_c_theory
    cp = rs.critical_frequency(rod, rtol=1e-9, guess=guess)
    return dict(n_bonds=n, hydrodynamics=hydro, omega_c=cp.omega_c, ratio=cp.ratio,
                omega_c_theory=cp.omega_c_theory, chi_c=cp.chi_c,
                wall_s=time.perf_counter() - tick)  # fmt: skip


def _chi_guess(n, history):
    """chi at N = n from the sizes before it: chi ~ N^p with p the local exponent of the
    last two (it steepens from about -2 at small N to -2.9 at N = 300), or p = -2 from
    one."""
    m, last = history[-1]
    if len(history) < 2:
        return last.chi * (m / n) ** 2
    k, before = history[-2]
    p = np.log(last.chi / before.chi) / np.log(m / k)
    return last.chi * (n / m) ** p


def _resampled(rod, n, history):
    """Newton from the previous size's state resampled, with chi from `_chi_guess`, after
    `RELAX` / omega_c in the turning frame (its stiff modes relax); if it fails, through
    the size halfway (geometric mean)."""
    m, last = history[-1]
    relax = RELAX / rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.0).omega_c_theory
    y = rs.resample_state(last.y, rod)
    try:
        return rs.relative_equilibrium(rod, y, _chi_guess(n, history), relax_time=relax)
    except RuntimeError:
        mid = round((m * n) ** 0.5)
        if mid in (m, n):
            raise
        print(f"  N = {n}: Newton failed from N = {m}, going through N = {mid}", flush=True)
        between = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(mid, 1e3, OMEGA))
        return _resampled(rod, n, [*history, (mid, _resampled(between, mid, history))])


def overwhirled(n, history):
    """The overwhirled relative equilibrium at OMEGA, and its fold if n <= FOLD_UP_TO;
    `history`: the (N, relative equilibrium) of the sizes before, in order."""
    tick = time.perf_counter()
    rod = rs.Rod.from_reduced(rs.ReducedParameters.from_omega_ratio(n, 1e3, OMEGA))
    oc = rs.ReducedParameters.from_omega_ratio(n, 1e3, 1.0).omega_c_theory
    bounds = (0.5 * oc, 1.25 * oc)
    if not history:  # the stable branch above the fold, from the diagram
        w = rs.bifurcation_diagram(rod, bounds=bounds).whirling
        upper = np.flatnonzero((np.arange(len(w)) > w.folds()[0].index) & w.stable)
        i = upper[np.argmin(np.abs(w.values[upper] - OMEGA * oc))]
        re = rs.relative_equilibrium(rod, w.ys[i], w.chi[i])
    else:
        re = _resampled(rod, n, history)
    row = dict(n_bonds=n, chi=re.chi, chi_over_omega_c=re.chi / oc, stable=re.stable,
               end_radius_over_length=re.end_radius / n, base_torque=re.base_torque,
               newton_iterations=re.iterations, residual=re.residual,
               chi_guess=_chi_guess(n, history) if history else None)  # fmt: skip
    if n <= FOLD_UP_TO:
        branch = rs.continuation(rod, re.y, chi0=re.chi, bounds=bounds, direction=-1,
                                 stop_on=("fold",), name="overwhirled")  # fmt: skip
        (fold,) = branch.folds()
        row.update(omega_fold_over_omega_c=fold.parameter / oc, chi_fold=fold.chi,
                   fold_points=len(branch), fold_refined=fold.refined)  # fmt: skip
    row["wall_s"] = time.perf_counter() - tick
    return (n, re), row


def run(quick: bool, out: str) -> dict:
    sizes = [6, 10] if quick else [10, 20, 30, 60, 100, 150, 200, 300]
    free = [6] if quick else [10, 15, 20, 30, 40, 60, 80]
    wall = time.perf_counter()
    rows, whirl, history = [], [], []
    for n in sizes:
        guess = rows[-1]["ratio"] if rows and n >= 60 else None
        rows.append(critical(n, True, guess))
        print(rows[-1], flush=True)
    for n in [10, 14] if quick else sizes:
        try:
            found, row = overwhirled(n, history)
            history.append(found)
        except RuntimeError as err:  # Newton failed even through the sizes between
            print(f"N = {n}: {err}", flush=True)
            break
        whirl.append(row)
        print(row, flush=True)
    for n in free:
        rows.append(critical(n, False))
        print(rows[-1], flush=True)
    return _common.finish(out, "omega_c_convergence", dict(rows=rows, overwhirled=whirl,
                          omega_ratio=OMEGA, fits=fits(rows, whirl)), plot, wall)  # fmt: skip


def fits(rows, whirl):
    """ratio = r_inf + b N^-p (Rotne-Prager) and chi/omega_c ~ N^chi_exponent, N >= 60."""
    big = [r for r in rows if r["hydrodynamics"] and r["n_bonds"] >= 60]
    out = {}
    if len(big) >= 4:
        n, ratio = (np.array([r[k] for r in big], float) for k in ("n_bonds", "ratio"))
        (r_inf, b, p), _ = scipy.optimize.curve_fit(
            lambda n, r_inf, b, p: r_inf + b * n**-p, n, ratio, p0=(ratio[-1], 1.0, 1.5)
        )
        out.update(ratio_limit=float(r_inf), ratio_coefficient=float(b), ratio_exponent=float(p))
    w = [r for r in whirl if r["n_bonds"] >= 60]
    if len(w) >= 3:
        slope, _ = np.polyfit(np.log([r["n_bonds"] for r in w]),
                              np.log([r["chi_over_omega_c"] for r in w]), 1)  # fmt: skip
        out["chi_exponent"] = float(slope)
    return out


def plot(result: dict, path: str):
    rows, whirl = result["rows"], result["overwhirled"]
    fig, axes = _common.pyplot().subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for hydro, style in ((True, "o-"), (False, "s--")):
        sel = [r for r in rows if r["hydrodynamics"] == hydro]
        label = "Rotne-Prager" if hydro else "free draining"
        axes[0].plot([r["n_bonds"] for r in sel], [r["ratio"] for r in sel], style, label=label)
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set(xlabel="N = L / a", ylabel=r"$\omega_c / (8.9\, \mu_r A / L^2)$", xscale="log")
    axes[0].legend()
    n = np.array([r["n_bonds"] for r in whirl], dtype=float)
    chi = np.array([r["chi_over_omega_c"] for r in whirl])
    axes[1].loglog(n, chi, "o-", label=rf"overwhirled, $\omega = {OMEGA}\,\omega_c$")
    axes[1].loglog(n, chi[0] * (n / n[0]) ** -2.0, "k:", label=r"$\propto N^{-2}$")
    axes[1].set(xlabel="N = L / a", ylabel=r"$\chi / \omega_c$ (eq. 6)")
    axes[1].legend()
    fold = [r for r in whirl if "omega_fold_over_omega_c" in r]
    axes[2].plot([r["n_bonds"] for r in fold], [r["omega_fold_over_omega_c"] for r in fold], "o-")
    axes[2].set(xlabel="N = L / a", ylabel=r"fold $\omega_\downarrow / \omega_c$ (eq. 6)",
                xscale="log")  # fmt: skip
    _common.save(fig, path)


def main(argv=None):
    _common.main(__doc__, run, argv)


if __name__ == "__main__":
    main()
