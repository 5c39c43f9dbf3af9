"""Fig. 2(b-d): propulsion of the overwhirling filament on an axially sliding base, T = 0.

The base beads slide freely along the rotation axis x (`base="axial"`); a force F_ext
can pull on the base bead along -x, against the propulsion. Zero temperature: the
overwhirling state is a rigidly rotating, non-planar shape, so its thrust is
deterministic.

- (b) inset: twirling at omega = 1.1 omega_c (eps = 0.1, omega_c from eq. 6) on a
  small initial arc; the base position x_1(t) stays put until the rod folds, then moves at a
  constant V_par. The full run repeats it from the mirror image at -omega.
- (b): V_par on the overwhirling branch against omega/omega_c, by continuation from
  eps = 0.1 up in omega, and down through the metastable part below omega_c (in steps
  of 0.01 near its end) until the rod unfolds back to twirling.
- (c), (d): V_par and the efficiency eta = F_ext V_par / (M omega) against F_ext at
  eps = 0.1, with a linear and a parabolic fit.
- Rotation sense: the motor is reversed on branch states, omega -> -omega.

Every steady value is the mean over the run at that point after its transient, with a
blocking standard error (`rodsde.Steady`). The study is two sweeps (`rodsde.run_sweep`,
stored in `<out>/fig2_onset.zarr` and `<out>/fig2_branch.zarr`): the onsets at +omega
and -omega side by side, then one continuation from the folded rod (`carry`): each
point starts from the end state of its neighbour toward eps = 0.1, F_ext = 0, so the
branch up, the branch down, the reversals and the force ladder run side by side, and the
points below the one where the branch unfolds are skipped.

    python studies/fig2_propulsion.py            # N = 30, L_p/L = 1e3
    python studies/fig2_propulsion.py --workers 1 --store /tmp/fig2
    python studies/fig2_propulsion.py --quick    # N = 15, coarse grids (tests)

Writes fig2_propulsion.json and fig2_propulsion.png to --out.
"""

import dataclasses
import time

import _common
import numpy as np

import rodsde as rs


EPS = 0.1  # supercriticality of panels (b) inset, (c), (d): omega = (1 + EPS) omega_c
KEYS = ("velocity", "velocity_stderr", "torque", "chi", "helicity")  # mirror, reversal


@dataclasses.dataclass(frozen=True)
class Plan:
    """What to run. Times in chunks of `chunk` tau0; frequencies as omega/omega_c."""

    n_bonds: int
    persistence_ratio: float
    chunk: float  # tau0
    alpha: float  # initial arc (rad)
    fold_chunks: int  # most chunks to wait for the fold
    settle_chunks: int  # chunks after the fold before measuring
    point_chunks: int  # chunks per steady-state point
    up: tuple[float, ...]  # branch above 1 + EPS, increasing
    down: tuple[float, ...]  # branch below 1 + EPS, decreasing, until it unfolds
    forces_up: tuple[float, ...]  # F_ext / (estimated stall force), from 0 up
    forces_down: tuple[float, ...]  # and from 0 down
    reversals: tuple[float, ...]  # branch points where the motor is reversed
    mirror: bool  # also run the inset at -omega from the mirror-symmetric arc
    max_chunks: int  # most chunks per steady-state point


def make_plan(quick: bool) -> Plan:
    """The full study (N = 30) or the quick test version (N = 15, coarse grids)."""
    if quick:
        down, up, point, mirror = (0.85, 0.6), (), 4, False
        forces, reversals = ((0.4, 0.8), (-0.4,)), (1 + EPS,)
    else:
        # steps of 0.05, then of 0.01 where the branch ends (the points after the one
        # that unfolds are skipped)
        coarse, fine = np.arange(1.05, 0.749, -0.05), np.arange(0.74, 0.395, -0.01)
        down = tuple(float(r) for r in np.round(np.concatenate([coarse, fine]), 2))
        up, point, mirror = (1.15, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0), 6, True
        forces, reversals = ((0.2, 0.4, 0.6, 0.8, 1.0), (-0.2, -0.4)), (0.8, 1 + EPS, 1.5)
    n, ratio = (15 if quick else 30), 1e3
    # N^4 / A (tau0): the bending relaxation time of the rod with bead drag; the whirl
    # and fold time scales are fixed fractions of it at a given omega/omega_c.
    t_rod = n**3 / ratio
    return Plan(
        n, ratio, t_rod / 54, 0.05, 80, 4, point, up, down, *forces, reversals, mirror,
        max_chunks=(2 if quick else 4) * point,
    )  # fmt: skip


def onset_spec(plan: Plan) -> rs.SweepSpec:
    """The inset: twirling at (1 + EPS) omega_c on an arc of `plan.alpha` rad in the x-y
    plane (a mirror plane of the initial shape), through the fold and
    `plan.settle_chunks` more chunks, then a steady point; with `plan.mirror` also at
    -(1 + EPS) omega_c, its mirror image."""
    ratios = [1 + EPS, -(1 + EPS)] if plan.mirror else [1 + EPS]
    grid = rs.Grid(
        axes=dict(omega_ratio=ratios),
        fixed=dict(bonds=plan.n_bonds, persistence=plan.persistence_ratio, base="axial",
                   shape="twirling_arc", alpha=plan.alpha),
    )  # fmt: skip
    protocol = rs.Steady(
        plan.chunk, plan.point_chunks, max_chunks=plan.max_chunks,
        onset_chunks=plan.fold_chunks, settle_chunks=plan.settle_chunks,
    )  # fmt: skip
    return rs.SweepSpec(grid, protocol, name="fig2_onset")


def branch_spec(plan: Plan, folded: np.ndarray, stall_guess: float) -> rs.SweepSpec:
    """From the `folded` state at (1 + EPS) omega_c: the branch up and down in omega (down
    until it unfolds), the motor reversed at `plan.reversals`, and F_ext from 0 in
    fractions of `stall_guess` (k_BT/a), as one carried sweep (`rodsde.Steady`)."""
    start = 1 + EPS
    ratios = [start, *plan.up, *plan.down, *(-r for r in plan.reversals)]
    forces = [fr * stall_guess for fr in (*plan.forces_up, *plan.forces_down)]
    grid = rs.Grid(
        points=dict(
            omega_ratio=ratios + [start] * len(forces),
            external_force=[0.0] * len(ratios) + [-f for f in forces],  # F_ext along -x
        ),
        fixed=dict(bonds=plan.n_bonds, persistence=plan.persistence_ratio, base="axial"),
    )
    protocol = rs.Steady(
        plan.chunk, plan.point_chunks, max_chunks=plan.max_chunks, stop_unfolded=True,
        initial=tuple(folded),
    )  # fmt: skip
    carry = {"omega_ratio": start, "external_force": 0.0}
    return rs.SweepSpec(grid, protocol, name="fig2_branch", carry=carry)


def _points(ds, omega_c: float) -> list[dict]:
    """The finished points of a `rodsde.Steady` sweep as `rodsde.steady_point` dicts, with
    `omega_ratio` (and `omega`, `force` = F_ext along -x)."""
    dim = ds.status.dims[0]
    out = []
    for k in range(ds.sizes[dim]):
        p = ds.isel({dim: k})
        if int(p.status) != 1:
            continue
        point = {
            name: p[name].item()
            for name, v in p.data_vars.items()
            if v.ndim == 0 and name not in ("provenance", "error", "end_state")
        }
        ratio = float(p.omega_ratio)
        force = -float(p.external_force) if "external_force" in p.coords else 0.0
        out.append(dict(point, omega_ratio=ratio, omega=ratio * omega_c, force=force))
    return out


def _inset(p: dict, ds_point) -> dict:
    keep = np.isfinite(ds_point.onset_t.values)
    series = {k: ds_point[f"onset_{k}"].values[keep].tolist() for k in
              ("t", "x1", "extension", "end_radius_over_length", "velocity")}  # fmt: skip
    fold = ("fold_time", "twirling_velocity", "twirling_velocity_stderr")
    return dict(omega=p["omega"], **series, **{k: p[k] for k in fold}, steps=p["steps"])


def run(quick: bool, out: str, how: _common.Execution | None = None) -> dict:
    """Run the study (`quick`: the test version), write fig2_propulsion.json and .png to
    `out`, and return the results written to the JSON file."""
    plan = make_plan(quick)
    wall, timings = time.perf_counter(), {}
    params = rs.ReducedParameters.from_omega_ratio(plan.n_bonds, plan.persistence_ratio, 1.0)
    omega_c = params.omega_c_theory
    rod = rs.Rod.from_reduced(params, base="axial")
    omega = (1 + EPS) * omega_c

    # (b) inset and the mirror check: the twirling state on an arc at +omega and -omega.
    with _common.timer(timings, "inset"):
        spec = onset_spec(plan)
        ds = _common.sweep(spec, out, spec.name, quick, how)
        plus, *minus = _points(ds, omega_c)
        inset = _inset(plus, ds.sel(omega_ratio=1 + EPS))
        mirror = None
        if plan.mirror:
            mirror_inset = _inset(minus[0], ds.sel(omega_ratio=-(1 + EPS)))
            x_plus, x_minus = np.asarray(inset["x1"]), np.asarray(mirror_inset["x1"])
            same = len(x_plus) == len(x_minus)
            mirror = dict(
                inset=mirror_inset,
                max_x1_difference=float(np.max(np.abs(x_plus - x_minus))) if same else None,
                **{k: minus[0][k] for k in KEYS},
            )
        folded = ds.end_state.sel(omega_ratio=1 + EPS).values
    mu_straight = rs.axial_mobility(rod)
    stall_guess = plus["velocity"] / mu_straight

    # (b), the reversals, (c), (d): one continuation from the folded rod.
    with _common.timer(timings, "branch"):
        spec = branch_spec(plan, folded, stall_guess)
        ds = _common.sweep(spec, out, spec.name, quick, how)
        done = _points(ds, omega_c)
    at_eps = next(p for p in done if p["omega_ratio"] == 1 + EPS and p["force"] == 0)
    points = sorted(
        (p for p in done if p["force"] == 0 and p["omega_ratio"] > 0),
        key=lambda p: p["omega_ratio"],
    )
    reversals = []
    for ratio in plan.reversals:
        on = [p for p in done if p["force"] == 0 and p["omega_ratio"] in (ratio, -ratio)]
        if len(on) < 2:  # the branch had unfolded there: the reversal was skipped
            continue
        pos, neg = sorted(on, key=lambda p: -p["omega_ratio"])
        reversal = dict(omega_ratio=ratio)
        for key in KEYS:  # velocity_plus, velocity_plus_stderr, ...
            name = key.removesuffix("_stderr")
            for sign, p in (("plus", pos), ("minus", neg)):
                reversal[key.replace(name, f"{name}_{sign}")] = p[key]
        reversal.update(folded_minus=neg["folded"], transient_minus=neg["transient"])
        reversals.append(reversal)
    fractions = {round(-fr * stall_guess, 12): fr for fr in (*plan.forces_up, *plan.forces_down)}
    sweep = [dict(at_eps, fraction=0.0)]
    for p in done:
        if p["omega_ratio"] == 1 + EPS and p["force"] != 0:
            sweep.append(dict(p, fraction=fractions[round(-p["force"], 12)]))
    sweep.sort(key=lambda p: p["force"])
    for p in sweep:
        p["efficiency"], p["efficiency_stderr"] = rs.efficiency(p)
    used = [p for p in sweep if p["folded"]]
    response = rs.force_response(used, omega)
    vfit = dict(dataclasses.asdict(response.velocity), stall_force=response.stall_force)
    mobilities = rs.propulsion_mobilities(at_eps, response)
    result = dict(
        reduced=params.as_dict(),
        plan=dataclasses.asdict(plan),
        omega_c_theory=omega_c,
        eps=EPS,
        conventions=dict(
            velocity="V_par: velocity of the base bead along +x (a/tau0); the rod starts "
            "along +x from its base",
            force="F_ext: force on the base bead along -x (k_BT/a), against the propulsion",
            efficiency="eta = F_ext V_par / (M omega)",
        ),
        inset=inset,
        **{k: inset[k] for k in ("twirling_velocity", "twirling_velocity_stderr")},
        overwhirling_velocity=at_eps["velocity"],
        overwhirling_velocity_stderr=at_eps["velocity_stderr"],
        branch=points,
        branch_lowest_folded=min(p["omega_ratio"] for p in points if p["folded"]),
        branch_unfolded_at=[p["omega_ratio"] for p in points if not p["folded"]],
        mirror=mirror,
        reversals=reversals,
        forces=sweep,
        stall_force_guess=stall_guess,
        velocity_fit=vfit,
        torque_fit=dataclasses.asdict(response.torque),
        efficiency_fit=dataclasses.asdict(response.efficiency),
        efficiency_max_measured=max(p["efficiency"] for p in used),
        mobilities=dict(mobilities, straight_rod_axial_mobility=mu_straight),
        timings_s=timings,
        wall_time_s=time.perf_counter() - wall,
    )
    return _common.finish(out, "fig2_propulsion", result, plot)


def plot(result: dict, path: str):
    """(b) V_par along the branch with the inset x_1(t); (c) V_par and (d) eta against
    F_ext, with their fits."""
    fig, axes = _common.pyplot().subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    ax_b, ax_c, ax_d = axes
    fold = [p for p in result["branch"] if p["folded"]]
    x, v, e = np.array([[p["omega_ratio"], p["velocity"], p["velocity_stderr"]] for p in fold]).T
    for sel, label, mfc in ((x >= 1, "overwhirling", None), (x < 1, "metastable", "none")):
        ax_b.errorbar(x[sel], v[sel], e[sel], fmt="o", color="C0", ms=4, mfc=mfc, label=label)
    rev = [(r["omega_ratio"], r["velocity_minus"]) for r in result["reversals"]]
    ax_b.plot(*zip(*rev), "x", color="C3", ms=7, label="motor reversed, $-\\omega$")
    # twirling: the rods that unfolded, and the rod on its arc before its whirl grew
    twirl = [(p["omega_ratio"], p["velocity"]) for p in result["branch"] if not p["folded"]]
    twirl.append((1 + result["eps"], result["twirling_velocity"]))
    ax_b.plot(*zip(*twirl), "s", color="0.4", ms=4, mfc="none", label="twirling")
    ax_b.axvline(1.0, color="0.6", ls=":", lw=1)
    left = min(x.min(), *(t[0] for t in twirl)) - 0.05
    if result["branch_unfolded_at"]:
        edge = max(result["branch_unfolded_at"])
        ax_b.axvspan(left, edge, color="0.92", zorder=-1)
        ax_b.text(edge - 0.01, 0.15 * v.max(), "unfolds", rotation=90, ha="right", fontsize=8)
    ax_b.set(xlim=(left, x.max() + 0.05), xlabel="$|\\omega|/\\omega_c$")
    ax_b.legend(loc="lower right", fontsize=8)
    ins = ax_b.inset_axes([0.1, 0.62, 0.3, 0.32])
    ins.plot(result["inset"]["t"], result["inset"]["x1"], "-", lw=1.2, label="$+\\omega$")
    if result["mirror"] is not None:
        mirror = result["mirror"]["inset"]
        ins.plot(mirror["t"], mirror["x1"], "--", lw=1.2, label="$-\\omega$")
    ins.axvline(result["inset"]["fold_time"], color="0.6", ls=":", lw=1)
    ins.set_title(f"$\\varepsilon$ = {result['eps']}", fontsize=8)
    ins.set_xlabel("$t/\\tau_0$", fontsize=8)
    ins.set_ylabel("$\\tilde x_1$", fontsize=8)
    ins.tick_params(labelsize=7)
    ins.legend(fontsize=7, frameon=False)

    sw = [p for p in result["forces"] if p["folded"]]
    f = np.array([p["force"] for p in sw])
    vf, ef = result["velocity_fit"], result["efficiency_fit"]
    fl = np.linspace(min(f.min(), 0), max(f.max(), vf["stall_force"]), 100)
    eta = (ef["a"] * fl**2 + ef["b"] * fl) / result["forces"][0]["omega"] ** 2
    line = f"$V_\\parallel$ = {vf['intercept']:.3g} {vf['slope']:+.3g} $F_{{ext}}$"
    for ax, key, scale, model, label in (
        (ax_c, "velocity", 1, vf["intercept"] + vf["slope"] * fl, line),
        (ax_d, "efficiency", 100, eta, f"parabola, max {100 * ef['eta_max']:.3g} %"),
    ):
        y = [scale * p[key] for p in sw]
        ax.errorbar(f, y, [scale * p[f"{key}_stderr"] for p in sw], fmt="o", ms=4)
        ax.plot(fl, scale * model, "--", color="0.3", lw=1, label=label)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel("$\\tilde F_{ext}$ (along $-x$)")
        ax.legend(fontsize=8)
    v_par = "$\\tilde V_\\parallel$"
    for ax, label, ylabel in zip(axes, "bcd", (v_par, v_par, "efficiency $\\eta$ (%)")):
        ax.set_title(f"({label})", loc="left")
        ax.set_ylabel(ylabel)
    red = result["reduced"]
    title = f"N = {red['n_bonds']}, $L_p/L$ = {red['persistence_ratio']:g}"
    fig.suptitle(f"{title}, axially sliding base, T = 0", fontsize=10)
    _common.save(fig, path)


def main(argv=None):
    return _common.main(__doc__, run, argv, sweep=True)


if __name__ == "__main__":
    main()
