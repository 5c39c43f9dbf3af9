"""Strong and weak convergence order of the thermal scheme(s), measured on the rod itself.

A clamped, driven rod (N = 6, A = 5, C = 10 k_BT a, K = 16 A, Rotne-Prager, k_BT = 1,
omega = 2 rad/tau0) starts in its twirling state and is integrated to T = 1/8 tau0 with
constant steps dt = 2^-k tau0, every step size on the same Brownian paths: one
`diffrax.VirtualBrownianTree` per path, resolved to half the reference step. All the step
grids are dyadic, so every run sees exactly the tree's values of W at its grid points. The
reference is the same path at a step 8 times finer than the finest tested one.

- strong error: sqrt(E |y_h(T) - y_ref(T)|^2) over the paths, for the positions (a) and
  the twist angles (rad) separately, and for the whole state;
- weak error: |E f(y_h(T)) - E f(y_ref(T))| for f = the elastic energy (k_BT) and
  f = R^2 = y_end^2 + z_end^2 (a^2). With common random numbers this is the bias of the
  discretisation at fixed noise: the sampling noise of E f itself cancels, what is left
  is that of the difference f_h - f_ref, which shrinks with dt like the strong error.

Each order is the least-squares slope of log error against log dt. Its 95 % interval comes
from a bootstrap over the paths (resample the ensemble, recompute the errors, refit).
The full run adds a control: the same rod free-draining, where the position noise is
additive.

    python studies/sde_convergence.py            # 128 paths, dt = 2^-7 ... 2^-12 tau0
    python studies/sde_convergence.py --quick    # 24 paths, dt = 2^-7 ... 2^-10 (tests)

Any solver that `rodsde.solve_thermal` takes (terms `MultiTerm(RodDrift(rod),
RodNoise(rod, path))`) can be measured (`convergence`); `--schemes` names `rodsde` solver
classes, constructed with no arguments. Writes sde_convergence.png and .json to --out.
"""

import time
from collections.abc import Callable, Sequence

import _common
import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, PRNGKeyArray

import rodsde as rs


T_END = 2.0**-3  # tau0; a power of two, so every step grid below is exact in floating point
REFINE = 8  # dt_ref = dt_min / REFINE
N_BOOT = 2000


def default_schemes() -> tuple[str, ...]:
    """Names of the `rodsde` thermal solvers to measure: `GeometricEulerMaruyama`, and
    `LinearlyImplicitEulerMaruyama` where the package provides it."""
    names = ("GeometricEulerMaruyama", "LinearlyImplicitEulerMaruyama")
    return tuple(name for name in names if hasattr(rs, name))


def model(hydrodynamics: bool = True) -> tuple[rs.Rod, Float[Array, " state"]]:
    """The rod (N = 6, A = 5, C = 10, clamped, k_BT = 1, omega = 2 rad/tau0; Rotne-Prager,
    or free-draining) and its twirling state, shape `(4N + 3,)`."""
    rod = rs.Rod(
        n_bonds=6,
        bend_modulus=5.0,
        twist_modulus=10.0,
        temperature=1.0,
        drive=2.0,
        mobility=rs.RotnePrager() if hydrodynamics else rs.FreeDraining(),
    )
    return rod, rs.twirling_state(rod)


@eqx.filter_jit
def endpoints(
    solver: dfx.AbstractSolver,
    rod: rs.Rod,
    y0: Float[Array, " state"],
    dt: Float[Array, ""],
    keys: PRNGKeyArray,
    *,
    t1: float,
    tol: float,
    n_steps: int,
) -> Float[Array, "paths state"]:
    """y(t1) from y(0) = `y0` by `n_steps` constant steps `dt` = t1 / n_steps (tau0),
    one path per key (`keys` of shape `(paths,)`), with `rs.solve_thermal`.

    Path i is `VirtualBrownianTree(0, t1, tol, (rod.noise_size,), keys[i])`, so the same
    keys give the same Brownian paths at every `dt`. `t1`, `tol` and `n_steps` are
    static: one compilation per step size.
    """

    def one(key):
        bm = dfx.VirtualBrownianTree(0.0, t1, tol=tol, shape=(rod.noise_size,), key=key)
        t0 = jnp.asarray(0.0)
        sol = rs.solve_thermal(
            rod, y0, t0, n_steps, dt, None, save_every=n_steps, solver=solver, path=bm
        )
        return sol.ys[-1]

    return jax.vmap(one)(keys)


def elastic_energy(rod: rs.Rod, t: float, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Total elastic energy (k_BT) of the state `y` at time `t` (tau0)."""
    return rod.energy(*rod.configuration(t, y)).total


def end_radius_squared(rod: rs.Rod, t: float, y: Float[Array, " state"]) -> Float[Array, ""]:
    """R^2 = y_end^2 + z_end^2 (a^2), the squared distance of the end bead from the axis."""
    r, _ = rod.unpack(y)
    return r[-1, 1] ** 2 + r[-1, 2] ** 2


OBSERVABLES: dict[str, tuple[Callable, str]] = {
    "elastic_energy": (elastic_energy, "k_BT"),
    "end_radius_squared": (end_radius_squared, "a^2"),
}


def fit_slopes(dts: Float[np.ndarray, " steps"], errors: Float[np.ndarray, "*batch steps"]):
    """Least-squares slopes of log(error) against log(dt), shape `(*batch,)`."""
    x = np.log(dts) - np.mean(np.log(dts))
    y = np.log(errors)
    return np.sum((y - np.mean(y, axis=-1, keepdims=True)) * x, axis=-1) / np.sum(x**2)


def _order(dts, errors, boot):
    """Slope of the whole ensemble; median and 95 % interval of the bootstrap's slopes."""
    lo, med, hi = (float(x) for x in np.percentile(fit_slopes(dts, boot), [2.5, 50.0, 97.5]))
    return dict(slope=float(fit_slopes(dts, errors)), median=med, ci95=[lo, hi])


def _summary(dts, errors, boot):
    """Errors with their bootstrap 95 % intervals, the order fitted on all the steps, and
    on the three smallest (closest to the asymptotic order)."""
    return dict(
        errors=errors.tolist(),
        errors_ci95=np.percentile(boot, [2.5, 97.5], axis=0).T.tolist(),
        order=_order(dts, errors, boot),
        order_fine=_order(dts[-3:], errors[-3:], boot[:, -3:]),
    )


def convergence(
    solver: dfx.AbstractSolver,
    rod: rs.Rod,
    y0: Float[Array, " state"],
    dts: Sequence[float],
    dt_ref: float,
    keys: PRNGKeyArray,
    *,
    t1: float = T_END,
    n_boot: int = N_BOOT,
    seed: int = 0,
) -> dict:
    """Strong and weak errors of `solver` on `rod` at the steps `dts` (tau0), against the
    same paths (one per key) at `dt_ref`; their orders with bootstrap intervals.

    `t1` and every step must be exact binary fractions with `t1 / dt` integer (powers of
    two), so that all grids hit nodes of the Brownian tree."""
    run = lambda dt: np.asarray(
        endpoints(
            solver, rod, y0, jnp.asarray(dt), keys, t1=t1, tol=dt_ref / 2, n_steps=round(t1 / dt)
        )
    )
    timer = time.perf_counter()
    y_ref = run(dt_ref)
    ys = np.stack([run(dt) for dt in dts], axis=1)  # (paths, steps, state)
    solve_wall = time.perf_counter() - timer
    if not (np.all(np.isfinite(ys)) and np.all(np.isfinite(y_ref))):
        raise RuntimeError("non-finite states: a step is beyond the scheme's stability limit")

    dts = np.asarray(dts, dtype=float)
    paths = len(keys)
    resample = np.random.default_rng(seed).integers(0, paths, (n_boot, paths))
    n3 = 3 * rod.n_beads
    diff = ys - y_ref[:, None]
    strong = {}
    for part, cut in (("positions", slice(None, n3)), ("twists", slice(n3, None))):
        sq = np.sum(diff[..., cut] ** 2, axis=-1)  # (paths, steps)
        strong[part] = _summary(
            dts, np.sqrt(np.mean(sq, axis=0)), np.sqrt(np.mean(sq[resample], axis=1))
        )
    sq = np.sum(diff**2, axis=-1)
    strong["state"] = _summary(
        dts, np.sqrt(np.mean(sq, axis=0)), np.sqrt(np.mean(sq[resample], axis=1))
    )
    weak = {}
    for name, (f, unit) in OBSERVABLES.items():
        fy = jax.jit(jax.vmap(lambda y: f(rod, t1, y)))
        f_ref = np.asarray(fy(jnp.asarray(y_ref)))
        f_h = np.asarray(fy(jnp.asarray(ys.reshape(-1, ys.shape[-1])))).reshape(ys.shape[:2])
        d = f_h - f_ref[:, None]  # (paths, steps)
        bias = np.mean(d, axis=0)
        standard_error = np.std(d, axis=0, ddof=1) / np.sqrt(paths)
        weak[name] = dict(
            unit=unit,
            mean_ref=float(np.mean(f_ref)),
            bias=bias.tolist(),
            standard_error=standard_error.tolist(),
            # the slope means something only where the bias stands out of the noise
            resolved=bool(np.all(np.abs(bias) > 2 * standard_error)),
            **_summary(dts, np.abs(bias), np.abs(np.mean(d[resample], axis=1))),
        )
    return dict(strong=strong, weak=weak, solve_wall_time_s=solve_wall)


def _measure(name, solver, rod, y0, dts, keys, check_step=True):
    dt_stable = None
    if check_step:
        dt_stable = rs.max_stable_step(rod, y0)
        if max(dts) > 0.5 * dt_stable:
            raise ValueError(f"dt = {max(dts)} is above half the largest stable step {dt_stable}")
    timer = time.perf_counter()
    res = convergence(solver, rod, y0, dts, dts[-1] / REFINE, keys)
    res.update(
        dts=list(dts),
        dt_ref=dts[-1] / REFINE,
        paths=len(keys),
        max_stable_step=dt_stable,
        wall_time_s=time.perf_counter() - timer,
    )
    entries = [(f"strong, {p}", e) for p, e in res["strong"].items()]
    entries += [(f"weak, {o}", e) for o, e in res["weak"].items()]
    for label, entry in entries:
        text = ", ".join(
            f"{entry[k]['slope']:.3f} [{entry[k]['ci95'][0]:.3f}, {entry[k]['ci95'][1]:.3f}]"
            for k in ("order", "order_fine")
        )
        print(f"{name}: order ({label}), all steps / finest three: {text}")
    print(f"{name}: {res['wall_time_s']:.1f} s", flush=True)
    return res


def run(quick: bool, out: str, schemes: Sequence[str] | None = None) -> dict:
    """Measure every scheme in `schemes` (names of `rodsde` solver classes;
    `default_schemes()` if `None`) and write the JSON and the figure to `out`."""
    schemes = default_schemes() if schemes is None else tuple(schemes)
    paths, exponents = (24, range(7, 11)) if quick else (128, range(7, 13))
    dts = [2.0**-k for k in exponents]
    keys = jax.random.split(jax.random.PRNGKey(0), paths)
    rod, y0 = model()
    wall = time.perf_counter()
    # The quick ladder is the top of the full one, which checks the stability limit (the
    # check compiles for ~10 s; the quick mode skips it).
    results = {
        name: _measure(name, getattr(rs, name)(), rod, y0, dts, keys, check_step=not quick)
        for name in schemes
    }
    control = None
    if not quick:
        # Free-draining, mu_eff is constant: the position noise is additive. Stiffer (the
        # stretch mode is not slowed by hydrodynamics), so smaller steps, fewer paths.
        rod_fd, y0_fd = model(hydrodynamics=False)
        dts_fd = [2.0**-k for k in range(9, 14)]
        control = _measure(
            "free-draining control",
            rs.GeometricEulerMaruyama(),
            rod_fd,
            y0_fd,
            dts_fd,
            keys[:48],
        )
        control["scheme"] = "GeometricEulerMaruyama"
    wall = time.perf_counter() - wall
    print(f"wall time {wall:.1f} s")
    result = dict(
        model=dict(
            n_bonds=rod.n_bonds,
            bend_modulus=float(rod.bend_modulus),
            twist_modulus=float(rod.twist_modulus),
            stretch_modulus=float(rod.stretch_modulus),
            rotational_mobility=float(rod.rotational_mobility),
            omega=float(rod.drive(0.0)),
            temperature=float(rod.temperature),
            mobility="RotnePrager",
            base=rod.base,
            initial_state="twirling_state",
        ),
        t_end=T_END,
        refine=REFINE,
        bootstrap_resamples=N_BOOT,
        schemes=results,
        free_draining_control=control,
        wall_time_s=wall,
        quick=quick,
    )
    return _common.finish(out, "sde_convergence", result, _plot)


def _series(ax, dts, entry, label, marker, **kwargs):
    """Errors with bootstrap bars and the fitted line through their centroid; for a weak
    error lost in the noise, its two standard errors instead of the line."""
    dts = np.asarray(dts)
    errors = np.asarray(entry["errors"])
    ci = np.asarray(entry["errors_ci95"]).T
    order = entry["order"]
    lo, hi = order["ci95"]
    resolved = entry.get("resolved", True)
    if resolved:
        label = f"{label}: {order['slope']:.2f} [{lo:.2f}, {hi:.2f}]"
    else:
        label = f"{label}: not resolved (dotted: 2 standard errors)"
    bars = ax.errorbar(
        dts,
        errors,
        yerr=[np.maximum(errors - ci[0], 0), np.maximum(ci[1] - errors, 0)],
        fmt=marker,
        mfc="none",
        capsize=2,
        label=label,
        **kwargs,
    )
    color = bars.lines[0].get_color()
    if resolved:
        x = np.log(dts)
        fit = np.mean(np.log(errors)) + order["slope"] * (x - np.mean(x))
        ax.plot(dts, np.exp(fit), "-", lw=1, color=color)
    else:
        ax.plot(dts, 2 * np.asarray(entry["standard_error"]), ":", lw=1, color=color)


def _guide(ax, dts, reference, slope, style):
    """A grey dt^slope line, a third of `reference` at the smallest dt."""
    dts = np.asarray(dts)
    ax.plot(
        dts,
        reference / 3 * (dts / dts[-1]) ** slope,
        style,
        color="0.5",
        lw=1,
        label=f"$\\propto \\Delta t^{{{slope:g}}}$",
    )


def _plot(result, path):
    fig, (strong, weak) = _common.pyplot().subplots(
        1, 2, figsize=(10, 5.8), constrained_layout=True
    )
    markers = iter("osD^v<>ph*")
    for name, res in result["schemes"].items():
        for part, unit in (("positions", "a"), ("twists", "rad")):
            entry = res["strong"][part]
            _series(strong, res["dts"], entry, f"{name}, {part} ({unit})", next(markers))
        for obs, entry in res["weak"].items():
            _series(weak, res["dts"], entry, f"{name}, {obs} ({entry['unit']})", next(markers))
    control = result["free_draining_control"]
    dts = {dt for res in result["schemes"].values() for dt in res["dts"]}
    if control is not None:
        label = f"{control['scheme']}, free-draining"
        marker = next(markers)
        entry = control["strong"]["positions"]
        _series(strong, control["dts"], entry, f"{label}, positions (a)", marker, color="0.3")
        entry = control["weak"]["elastic_energy"]
        _series(weak, control["dts"], entry, f"{label}, elastic_energy (k_BT)", marker, color="0.3")
        dts |= set(control["dts"])
    first = next(iter(result["schemes"].values()))
    lowest = min(e["errors"][-1] for e in first["strong"].values())
    _guide(strong, first["dts"], lowest, 0.5, ":")
    _guide(strong, first["dts"], lowest, 1.0, "--")
    _guide(weak, first["dts"], first["weak"]["elastic_energy"]["errors"][-1], 1.0, "--")
    dts = sorted(dts)
    for ax in (strong, weak):
        ax.set(xscale="log", yscale="log", xlabel=r"$\Delta t$ ($\tau_0$)")
        ax.set_xticks(dts, [f"$2^{{{round(np.log2(dt))}}}$" for dt in dts])
        ax.minorticks_off()
        ax.legend(
            fontsize=7,
            title="fitted order [95 % interval]",
            title_fontsize=7,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
        )
    strong.set(ylabel=r"$(E|y_h(T) - y_{ref}(T)|^2)^{1/2}$", title="strong error")
    weak.set(ylabel=r"$|E f(y_h(T)) - E f(y_{ref}(T))|$", title="weak error, same paths")
    _common.save(fig, path)


def main(argv=None):
    parser = _common.parser(__doc__)
    parser.add_argument(
        "--schemes",
        nargs="+",
        default=None,
        help="rodsde solver classes to measure (default: every thermal scheme it provides)",
    )
    args = parser.parse_args(argv)
    run(args.quick, args.out, args.schemes)


if __name__ == "__main__":
    main()
