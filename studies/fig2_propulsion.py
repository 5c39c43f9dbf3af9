"""Fig. 2(b-d): propulsion of the overwhirling filament on an axially sliding base, T = 0.

The base beads slide freely along the rotation axis x (`base="axial"`); a force F_ext
can pull on the base bead along -x, against the propulsion. Zero temperature: the
overwhirling state is a rigidly rotating, non-planar shape, so its thrust is
deterministic.

- (b) inset: twirling at omega = 1.1 omega_c (eps = 0.1, omega_c from eq. 6) on a
  small initial arc; the base position x_1(t) stays put until the rod folds, then moves at a
  constant V_par. The full run repeats it from the mirror image at -omega.
- (b): V_par on the overwhirling branch against omega/omega_c, by continuation from
  eps = 0.1 up in omega, and down through the metastable part below omega_c until the
  rod unfolds back to twirling (then refined in smaller steps).
- (c), (d): V_par and the efficiency eta = F_ext V_par / (M omega) against F_ext at
  eps = 0.1, with a linear and a parabolic fit.
- Rotation sense: the motor is reversed on branch states, omega -> -omega.

Every steady value is the mean over the run at that point after its transient, with a
blocking standard error (`rodsde.steady_point`); the continuations are `rodsde.sweep`.

    python studies/fig2_propulsion.py            # N = 30, L_p/L = 1e3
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
    refine_step: float  # then from the last folded state in these steps
    forces_up: tuple[float, ...]  # F_ext / (estimated stall force), from 0 up
    forces_down: tuple[float, ...]  # and from 0 down
    reversals: tuple[float, ...]  # branch points where the motor is reversed
    mirror: bool  # also run the inset at -omega from the mirror-symmetric arc
    max_chunks: int  # most chunks per steady-state point


def make_plan(quick: bool) -> Plan:
    """The full study (N = 30) or the quick test version (N = 15, coarse grids)."""
    if quick:
        down, up, point, refine, mirror = (0.85, 0.6), (), 4, 0.0, False
        forces, reversals = ((0.4, 0.8), (-0.4,)), (1 + EPS,)
    else:
        down = tuple(float(r) for r in np.round(np.arange(1.05, 0.39, -0.05), 2))
        up, point, refine, mirror = (1.15, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0), 6, 0.01, True
        forces, reversals = ((0.2, 0.4, 0.6, 0.8, 1.0), (-0.2, -0.4)), (0.8, 1 + EPS, 1.5)
    n, ratio = (15 if quick else 30), 1e3
    # N^4 / A (tau0): the bending relaxation time of the rod with bead drag; the whirl
    # and fold time scales are fixed fractions of it at a given omega/omega_c.
    t_rod = n**3 / ratio
    return Plan(
        n, ratio, t_rod / 54, 0.05, 80, 4, point, up, down, refine, *forces, reversals, mirror,
        max_chunks=(2 if quick else 4) * point,
    )  # fmt: skip


def onset_run(rod, omega, plan: Plan) -> tuple[rs.SteadyRun, dict]:
    """The inset: twirling at `omega` on an arc of `plan.alpha` rad in the x-y plane
    (a mirror plane of the initial shape), through the fold and `plan.settle_chunks`
    more chunks (`rodsde.onset_summary`)."""
    y0 = rs.twirling_state(rod, rs.arc(rod, plan.alpha), omega=omega)
    run = rs.SteadyRun(*rs.change_drive(rod, y0, 0.0, omega), plan.chunk)
    s = rs.run_until_folded(run, plan.fold_chunks, plan.settle_chunks)
    return run, dict(omega=omega, **rs.onset_summary(s, rod.n_bonds), steps=run.steps)


def run(quick: bool, out: str) -> dict:
    """Run the study (`quick`: the test version), write fig2_propulsion.json and .png to
    `out`, and return the results written to the JSON file."""
    plan = make_plan(quick)
    wall, cpu, timings = time.perf_counter(), time.process_time(), {}

    def log(msg, p=None):
        clock = f"{time.perf_counter() - wall:7.1f} s, cpu {time.process_time() - cpu:6.1f} s"
        if p is not None:
            msg += f": V = {p['velocity']:.5g}, folded = {p['folded']}, {p['wall_s']:.1f} s"
        print(f"[{clock}] {msg}", flush=True)

    def point(p):
        log(f"omega/omega_c = {p['omega'] / omega_c:.3f}, F_ext = {p['force']:.4g}", p)

    params = rs.ReducedParameters.from_omega_ratio(plan.n_bonds, plan.persistence_ratio, 1.0)
    omega_c = params.omega_c_theory
    rod = rs.Rod.from_reduced(params, base="axial")
    omega = (1 + EPS) * omega_c
    pc, mc = plan.point_chunks, plan.max_chunks
    each = dict(chunks=pc, max_chunks=mc, progress=point)  # per steady point

    # (b) inset and the mirror check: the twirling state on an arc at +omega and -omega.
    with _common.timer(timings, "inset"):
        folded, inset = onset_run(rod, omega, plan)
        log(f"inset: fold at t = {inset['fold_time']:.3g}, V = {inset['twirling_velocity']:.3g}")
        mirror = None
        if plan.mirror:
            mirror_run, mirror_inset = onset_run(rod, -omega, plan)
            m = rs.steady_point(mirror_run, pc, mc)
            x_plus, x_minus = np.asarray(inset["x1"]), np.asarray(mirror_inset["x1"])
            same = len(x_plus) == len(x_minus)
            mirror = dict(
                inset=mirror_inset,
                max_x1_difference=float(np.max(np.abs(x_plus - x_minus))) if same else None,
                **{k: m[k] for k in KEYS},
            )

    # (b): the branch.
    with _common.timer(timings, "branch"):
        points, branch_runs = rs.continue_branch(
            folded, omega_c, 1 + EPS, plan.up, plan.down, refine_step=plan.refine_step, **each
        )
    at_eps = next(p for p in points if p["omega_ratio"] == 1 + EPS)

    # Rotation sense: reverse the motor on branch states.
    with _common.timer(timings, "reversals"):
        reversals = []
        for ratio in plan.reversals:
            plus = next(p for p in points if p["omega_ratio"] == ratio)
            minus = rs.steady_point(
                branch_runs[ratio].copy().set(omega=-ratio * omega_c), 2 * pc, 2 * mc
            )
            reversal = dict(omega_ratio=ratio)
            for key in KEYS:  # velocity_plus, velocity_plus_stderr, ...
                name = key.removesuffix("_stderr")
                for sign, p in (("plus", plus), ("minus", minus)):
                    reversal[key.replace(name, f"{name}_{sign}")] = p[key]
            reversal.update(folded_minus=minus["folded"], transient_minus=minus["transient"])
            reversals.append(reversal)
            log(f"reversal at {ratio}: V(+) = {plus['velocity']:.6g}", minus)

    # (c), (d): the force sweep at eps = 0.1.
    with _common.timer(timings, "forces"):
        mu_straight = rs.axial_mobility(rod)
        stall_guess = at_eps["velocity"] / mu_straight
        sweep = [dict(at_eps, fraction=0.0)]
        for fractions in (plan.forces_up, plan.forces_down):
            forces = [fr * stall_guess for fr in fractions]
            pts, _ = rs.sweep(branch_runs[1 + EPS], forces, param="force", **each)
            sweep += [dict(p, fraction=fr) for p, fr in zip(pts, fractions)]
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
    run(**vars(_common.parser(__doc__).parse_args(argv)))


if __name__ == "__main__":
    main()
