"""Fig. 2(b-d): propulsion of the overwhirling filament on an axially sliding base, T = 0.

The base beads slide freely along the rotation axis x (`base="axial"`); a force F_ext
can pull on the base bead along -x, against the propulsion. Zero temperature: the
overwhirling state is a rigidly rotating, non-planar shape, so its thrust is
deterministic.

- (b) inset: twirling at omega = 1.1 omega_c (eps = 0.1, omega_c from eq. 6) with a
  small kick; the base position x_1(t) stays put until the rod folds, then moves at a
  constant V_par. The full run repeats it from the mirror image at -omega.
- (b): V_par on the overwhirling branch against omega/omega_c, by continuation from
  eps = 0.1 up in omega, and down through the metastable part below omega_c until the
  rod unfolds back to twirling (then refined in smaller steps).
- (c), (d): V_par and the efficiency eta = F_ext V_par / (M omega) against F_ext at
  eps = 0.1, with a linear and a parabolic fit.
- Rotation sense: the motor is reversed on branch states, omega -> -omega.

Every steady value is the mean over the run at that point after discarding the
transient (`mser_truncation`), with a blocking standard error (`block_average`).
The runs integrate in a frame turning about x at the crankshaft frequency measured in
the previous chunk, where the overwhirling rod is nearly at rest.

    python studies/fig2_propulsion.py            # N = 30, L_p/L = 1e3
    python studies/fig2_propulsion.py --quick    # N = 15, coarse grids (tests)

Writes fig2_propulsion.json and fig2_propulsion.png to --out.
"""

import argparse
import dataclasses
import os
import time

import equinox as eqx
import jax.numpy as jnp
import matplotlib
import numpy as np


matplotlib.use("Agg")
import matplotlib.pyplot as plt

import rodsde as rs


SAVES = 50  # frames saved per chunk
EPS = 0.1  # supercriticality of panels (b) inset, (c), (d): omega = (1 + EPS) omega_c
SETTLED = 1e-4  # relative drift of V_par between the halves of the averaging window
SERIES = ("base_velocity", "base_torque", "chi_instantaneous", "end_radius", "extension")


@dataclasses.dataclass(frozen=True)
class Plan:
    """What to run. Times in chunks of `chunk` tau0; frequencies as omega/omega_c."""

    n_bonds: int
    persistence_ratio: float
    chunk: float  # tau0
    kick: float  # initial arc (rad)
    kick_chunks: int  # most chunks to wait for the fold
    settle_chunks: int  # chunks after the fold before measuring
    point_chunks: int  # chunks per steady-state point
    up: tuple[float, ...]  # branch above 1 + EPS, increasing
    down: tuple[float, ...]  # branch below 1 + EPS, decreasing, until it unfolds
    refine_step: float  # then from the last folded state in these steps
    forces_up: tuple[float, ...]  # F_ext / (estimated stall force), from 0 up
    forces_down: tuple[float, ...]  # and from 0 down
    reversals: tuple[float, ...]  # branch points where the motor is reversed
    mirror: bool  # also run the inset at -omega from the mirror-symmetric kick
    max_chunks: int  # most chunks per steady-state point


def make_plan(quick: bool) -> Plan:
    """The full study (N = 30) or the quick test version (N = 15, coarse grids)."""
    if quick:
        n, ratio = 15, 1e3
        down, up = (1.0, 0.85, 0.7, 0.55), ()
        point, refine, mirror = 4, 0.0, False
        forces_up, forces_down, reversals = (0.4, 0.8), (-0.4,), (1 + EPS,)
    else:
        n, ratio = 30, 1e3
        down = tuple(float(r) for r in np.round(np.arange(1.05, 0.39, -0.05), 2))
        up = (1.15, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0)
        point, refine, mirror = 6, 0.01, True
        forces_up, forces_down = (0.2, 0.4, 0.6, 0.8, 1.0), (-0.2, -0.4)
        reversals = (0.8, 1 + EPS, 1.5)
    # N^4 / A (tau0): the bending relaxation time of the rod with bead drag; the whirl
    # and fold time scales are fixed fractions of it at a given omega/omega_c.
    t_rod = n**3 / ratio
    return Plan(
        n_bonds=n,
        persistence_ratio=ratio,
        chunk=t_rod / 54,
        kick=0.05,
        kick_chunks=80,
        settle_chunks=4,
        point_chunks=point,
        up=up,
        down=down,
        refine_step=refine,
        forces_up=forces_up,
        forces_down=forces_down,
        reversals=reversals,
        mirror=mirror,
        max_chunks=(2 if quick else 4) * point,
    )


class Run:
    """A zero-temperature trajectory, integrated chunk by chunk with `rodsde.follow`
    (each chunk in the frame turning with the rod, the sliding base shifted back to
    x = 0 before it; the saved states are in the lab)."""

    def __init__(self, rod, y, chunk):
        self.rod, self.y, self.chunk = rod, jnp.asarray(y), chunk
        self.t, self.azimuth, self.dt0, self.steps = 0.0, None, None, 0

    def copy(self) -> "Run":
        other = Run.__new__(Run)
        other.__dict__.update(self.__dict__)
        return other

    def set(self, *, omega=None, force=None):
        """Change the drive omega (rad/tau0) or the force F_ext (k_BT/a, applied along
        -x), keeping the absolute twist angles continuous."""
        if omega is not None:
            self.rod, self.y = rs.change_drive(self.rod, self.y, self.t, omega)
        if force is not None:
            self.rod = eqx.tree_at(lambda m: m.external_force, self.rod, jnp.asarray(-force))
        return self

    def advance(self, chunks: int) -> dict[str, np.ndarray]:
        """Integrate `chunks` chunks; the saved series (without the start frame), keys
        `t` (tau0), `x1` (lab x of the base bead, a) and `SERIES`."""
        parts = rs.follow(
            self.rod,
            self.y,
            duration=chunks * self.chunk,
            chunk_time=self.chunk,
            saves_per_chunk=SAVES,
            t0=self.t,
            first_chunk=1,
            end_azimuth=self.azimuth,
            dt0=self.dt0,
        )
        out = []
        for c in parts:
            if c.failed:
                raise RuntimeError(
                    f"the solver stopped in the chunk from t = {self.t:.4g} tau0 "
                    f"(omega = {float(self.rod.drive(0.0)):.5g}, F_ext = "
                    f"{-float(self.rod.external_force):.5g}): {c.result}."
                )
            keep = {k: getattr(c.observables, k) for k in SERIES}
            keep["t"], keep["x1"] = c.ts, c.ys[:, 0]
            out.append(keep)
            self.y, self.t = jnp.asarray(c.ys[-1]), float(c.ts[-1])
            self.azimuth, self.dt0 = float(c.observables.end_azimuth[-1]), c.dt_next
            self.steps += c.num_steps
        return {k: np.concatenate([o[k] for o in out]) for k in out[0]}


def steady(run: Run, chunks: int, max_chunks: int) -> dict:
    """Run at least `chunks` chunks and average the steady part.

    The transient is the longest MSER truncation of V_par, M and chi. For a monotone
    deterministic relaxation MSER discards the most it may, half the series, so the
    window is the second half; while the means of V_par over the two halves of that
    window differ by more than `SETTLED` (relative), the run is extended by
    `chunks // 2` chunks, up to `max_chunks` in all. The result holds the mean of each
    series over the window, with its blocking standard error."""
    steps, wall = run.steps, time.perf_counter()
    s, done = run.advance(chunks), chunks

    def window(s):
        start = max(rs.mser_truncation(s[k]) for k in SERIES[:3])
        kept = s["base_velocity"][start:]
        half = len(kept) // 2
        drift = abs(kept[:half].mean() - kept[half:].mean())
        return start, bool(drift <= SETTLED * max(abs(kept.mean()), 1e-12))

    start, settled = window(s)
    while not settled and done < max_chunks:
        more = run.advance(max(1, chunks // 2))
        s = {k: np.concatenate([s[k], more[k]]) for k in s}
        done += max(1, chunks // 2)
        start, settled = window(s)
    n = run.rod.n_bonds
    stats = {k: rs.block_average(s[k][start:]) for k in SERIES}
    v = stats["base_velocity"]
    omega = float(run.rod.drive(0.0))
    return dict(
        omega=omega,
        force=-float(run.rod.external_force),
        velocity=v.mean,
        velocity_stderr=v.stderr,
        velocity_block_size=v.block_size,
        velocity_blocks_converged=v.converged,
        # V_par from the displacement of the base over the same window (a/tau0)
        velocity_from_displacement=float(
            (s["x1"][-1] - s["x1"][start]) / (s["t"][-1] - s["t"][start])
        ),
        torque=stats["base_torque"].mean,
        torque_stderr=stats["base_torque"].stderr,
        chi=stats["chi_instantaneous"].mean,
        chi_stderr=stats["chi_instantaneous"].stderr,
        end_radius_over_length=stats["end_radius"].mean / n,
        extension=stats["extension"].mean,
        helicity=float(rs.helicity(run.rod.unpack(run.y)[0])),
        # the free end behind the base at the end: the folded, overwhirling shape
        folded=bool(np.all(s["extension"][-SAVES:] < 0)),
        settled=settled,
        samples=len(s["t"]) - start,
        transient=float(s["t"][start] - s["t"][0]) if start else 0.0,
        duration=float(s["t"][-1] - s["t"][0]),
        steps=run.steps - steps,
        chunks=done,
        wall_s=time.perf_counter() - wall,
    )


def fold(rod, y0, plan: Plan) -> tuple[Run, dict]:
    """From `y0`, run until the free end has swung behind the base (extension < 0),
    then `plan.settle_chunks` more. Returns the run and its series."""
    run, parts = Run(rod, y0, plan.chunk), []
    for _ in range(plan.kick_chunks):
        parts.append(run.advance(1))
        if parts[-1]["extension"][-1] < 0:
            break
    else:
        raise RuntimeError(
            f"the rod did not fold within {plan.kick_chunks} chunks "
            f"({plan.kick_chunks * plan.chunk:.3g} tau0)."
        )
    parts.append(run.advance(plan.settle_chunks))
    return run, {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def kick_run(rod, omega, plan: Plan) -> tuple[Run, dict]:
    """The inset: twirling at `omega` on an arc of `plan.kick` rad in the x-y plane
    (a mirror plane of the initial shape), through the fold."""
    rod, _ = rs.change_drive(rod, rs.straight(rod), 0.0, omega)
    y0 = rs.twirling_state(rod, rs.arc(rod, plan.kick), omega=omega)
    run, s = fold(rod, y0, plan)
    n = rod.n_bonds
    # twirling: the frames before R/L first reaches 0.05 (the kick has not yet grown)
    twirling = np.arange(len(s["t"])) < np.argmax(s["end_radius"] / n >= 0.05)
    v_twirl = rs.block_average(s["base_velocity"][twirling])
    t_fold = float(s["t"][np.argmax(s["extension"] < 0)])
    return run, dict(
        omega=omega,
        t=s["t"].tolist(),
        x1=s["x1"].tolist(),
        end_radius_over_length=(s["end_radius"] / n).tolist(),
        extension=s["extension"].tolist(),
        velocity=s["base_velocity"].tolist(),
        twirling_velocity=v_twirl.mean,
        twirling_velocity_stderr=v_twirl.stderr,
        twirling_window=float(s["t"][twirling][-1]),
        fold_time=t_fold,
        steps=run.steps,
    )


def efficiency_fit(force, eta, omega) -> dict:
    """eta omega^2 = a F^2 + b F (`rodsde.parabola_fit`), its maximum at F* = -b / (2a)
    and eta_max."""
    fit = rs.parabola_fit(force, eta * omega**2)
    return dict(
        a=fit.a,
        b=fit.b,
        a_stderr=fit.a_stderr,
        b_stderr=fit.b_stderr,
        rms_residual=fit.rms_residual / omega**2,
        force_at_max=fit.x_extremum,
        eta_max=float(-(fit.b**2) / (4 * fit.a) / omega**2),
    )


def branch(start: Run, plan: Plan, omega_c: float, log) -> tuple[list, dict]:
    """Continuation of the overwhirling state in omega from `start` (at 1 + EPS): up,
    then down until it unfolds, then down again from the last folded state in steps of
    `plan.refine_step`. Returns the points and the final runs keyed by omega/omega_c."""
    points, runs = [], {}

    def visit(run, ratio, chunks):
        p = steady(run.set(omega=ratio * omega_c), chunks, max(chunks, plan.max_chunks))
        p["omega_ratio"] = float(ratio)
        points.append(p)
        runs[float(ratio)] = run.copy()
        log(
            f"branch omega/omega_c = {ratio:.3f}: V = {p['velocity']:.5g}, "
            f"folded = {p['folded']}, {p['wall_s']:.1f} s"
        )
        return p

    visit(start.copy(), 1 + EPS, plan.point_chunks)
    run = runs[1 + EPS].copy()
    for ratio in plan.up:
        visit(run, ratio, plan.point_chunks)
    run, last = runs[1 + EPS].copy(), 1 + EPS
    unfolded = None
    for ratio in plan.down:
        if not visit(run, ratio, plan.point_chunks)["folded"]:
            unfolded = ratio
            break
        last = ratio
    if unfolded is not None and plan.refine_step > 0:
        run = runs[last].copy()
        step = plan.refine_step
        for ratio in np.arange(last - step, unfolded + step / 2, -step):
            if not visit(run, round(float(ratio), 4), 2 * plan.point_chunks)["folded"]:
                break
    points.sort(key=lambda p: p["omega_ratio"])
    return points, runs


def run(quick: bool, out: str) -> dict:
    """Run the study (`quick`: the test version), write fig2_propulsion.json and .png to
    `out`, and return the results written to the JSON file."""
    plan = make_plan(quick)
    wall = time.perf_counter()
    timings = {}

    cpu = time.process_time()

    def log(msg):
        print(
            f"[{time.perf_counter() - wall:7.1f} s, cpu {time.process_time() - cpu:6.1f} s] {msg}",
            flush=True,
        )

    params = rs.ReducedParameters.from_omega_ratio(plan.n_bonds, plan.persistence_ratio, 1.0)
    omega_c = params.omega_c
    rod = rs.Rod.from_reduced(params, base="axial")
    omega = (1 + EPS) * omega_c

    # (b) inset and the mirror check: the kicked twirling state at +omega and -omega.
    tick = time.perf_counter()
    folded, inset = kick_run(rod, omega, plan)
    log(
        f"inset: fold at t = {inset['fold_time']:.3g}, twirling V = "
        f"{inset['twirling_velocity']:.3g}"
    )
    mirror = None
    if plan.mirror:
        mirror_run, mirror_inset = kick_run(rod, -omega, plan)
        mirror_steady = steady(mirror_run, plan.point_chunks, plan.max_chunks)
        x_plus, x_minus = np.asarray(inset["x1"]), np.asarray(mirror_inset["x1"])
        mirror = dict(
            inset=mirror_inset,
            max_x1_difference=float(np.max(np.abs(x_plus - x_minus)))
            if len(x_plus) == len(x_minus)
            else None,
            velocity=mirror_steady["velocity"],
            velocity_stderr=mirror_steady["velocity_stderr"],
            torque=mirror_steady["torque"],
            chi=mirror_steady["chi"],
            helicity=mirror_steady["helicity"],
        )
    timings["inset_s"] = time.perf_counter() - tick

    # (b): the branch.
    tick = time.perf_counter()
    points, branch_runs = branch(folded, plan, omega_c, log)
    timings["branch_s"] = time.perf_counter() - tick
    at_eps = next(p for p in points if p["omega_ratio"] == 1 + EPS)
    on_branch = [p for p in points if p["folded"]]
    lowest = min(p["omega_ratio"] for p in on_branch)
    below = [p["omega_ratio"] for p in points if not p["folded"]]

    # Rotation sense: reverse the motor on branch states.
    tick = time.perf_counter()
    reversals = []
    for ratio in plan.reversals:
        plus = next(p for p in points if p["omega_ratio"] == ratio)
        r = branch_runs[ratio].copy()
        minus = steady(r.set(omega=-ratio * omega_c), 2 * plan.point_chunks, 2 * plan.max_chunks)
        reversals.append(
            dict(
                omega_ratio=ratio,
                velocity_plus=plus["velocity"],
                velocity_plus_stderr=plus["velocity_stderr"],
                velocity_minus=minus["velocity"],
                velocity_minus_stderr=minus["velocity_stderr"],
                torque_plus=plus["torque"],
                torque_minus=minus["torque"],
                chi_plus=plus["chi"],
                chi_minus=minus["chi"],
                helicity_plus=plus["helicity"],
                helicity_minus=minus["helicity"],
                folded_minus=minus["folded"],
                transient_minus=minus["transient"],
            )
        )
        log(f"reversal at {ratio}: V(+) = {plus['velocity']:.6g}, V(-) = {minus['velocity']:.6g}")
    timings["reversals_s"] = time.perf_counter() - tick

    # (c), (d): the force sweep at eps = 0.1.
    tick = time.perf_counter()
    mu_straight = rs.axial_mobility(rod)
    stall_guess = at_eps["velocity"] / mu_straight
    sweep = [dict(at_eps, fraction=0.0)]
    for fractions in (plan.forces_up, plan.forces_down):
        r = branch_runs[1 + EPS].copy()
        for fr in fractions:
            p = steady(r.set(force=fr * stall_guess), plan.point_chunks, plan.max_chunks)
            p["fraction"] = fr
            sweep.append(p)
            log(f"force {p['force']:.4g}: V = {p['velocity']:.5g}, folded = {p['folded']}")
    sweep.sort(key=lambda p: p["force"])
    for p in sweep:
        p["efficiency"] = p["force"] * p["velocity"] / (p["torque"] * p["omega"])
        p["efficiency_stderr"] = abs(p["efficiency"]) * float(
            np.hypot(p["velocity_stderr"] / p["velocity"], p["torque_stderr"] / p["torque"])
        )
    timings["forces_s"] = time.perf_counter() - tick
    used = [p for p in sweep if p["folded"]]
    force = np.array([p["force"] for p in used])
    velocity = np.array([p["velocity"] for p in used])
    torque = np.array([p["torque"] for p in used])
    eta = np.array([p["efficiency"] for p in used])
    vfit = dataclasses.asdict(rs.linear_fit(force, velocity))
    vfit["stall_force"] = -vfit["intercept"] / vfit["slope"]
    mfit = dataclasses.asdict(rs.linear_fit(force, torque))
    efit = efficiency_fit(force, eta, omega)
    m0, v0 = at_eps["torque"], at_eps["velocity"]
    mobilities = dict(
        mu_rr=omega / m0,  # omega / M at F_ext = 0 (1/(tau0 k_BT))
        mu_tr=v0 / m0,  # V_par / M at F_ext = 0 (a/(tau0 k_BT))
        mu_tt=vfit["slope"],  # dV_par/dF_ext ((a/tau0)/(k_BT/a)); F_ext along -x
        mu_rt=-(omega / m0) * mfit["slope"],  # from dM/dF_ext at fixed omega
        mu_rr_mu_tt=(omega / m0) * vfit["slope"],  # compare the parabola's a
        mu_tr_omega=v0 / m0 * omega,  # compare the parabola's b
        straight_rod_axial_mobility=mu_straight,
    )

    wall = time.perf_counter() - wall
    result = dict(
        reduced=params.as_dict(),
        plan=dataclasses.asdict(plan),
        omega_c=omega_c,
        eps=EPS,
        conventions=dict(
            velocity="V_par: velocity of the base bead along +x (a/tau0); the rod starts "
            "along +x from its base",
            force="F_ext: force on the base bead along -x (k_BT/a), against the propulsion",
            efficiency="eta = F_ext V_par / (M omega)",
        ),
        inset=inset,
        twirling_velocity=inset["twirling_velocity"],
        twirling_velocity_stderr=inset["twirling_velocity_stderr"],
        overwhirling_velocity=v0,
        overwhirling_velocity_stderr=at_eps["velocity_stderr"],
        branch=points,
        branch_lowest_folded=lowest,
        branch_unfolded_at=below,
        mirror=mirror,
        reversals=reversals,
        forces=sweep,
        stall_force_guess=stall_guess,
        velocity_fit=vfit,
        torque_fit=mfit,
        efficiency_fit=efit,
        efficiency_max_measured=float(eta.max()),
        mobilities=mobilities,
        timings_s=timings,
        wall_time_s=wall,
    )
    os.makedirs(out, exist_ok=True)
    rs.save_json(os.path.join(out, "fig2_propulsion.json"), result)
    plot(result, os.path.join(out, "fig2_propulsion.png"))
    return result


def _plain(x):
    """NumPy scalars and arrays as plain JSON values."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def plot(result: dict, path: str):
    fig, (ax_b, ax_c, ax_d) = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    pts = result["branch"]
    fold = [p for p in pts if p["folded"]]
    x = np.array([p["omega_ratio"] for p in fold])
    v = np.array([p["velocity"] for p in fold])
    e = np.array([p["velocity_stderr"] for p in fold])
    meta = x < 1
    style = dict(fmt="o", color="C0", ms=4)
    ax_b.errorbar(x[~meta], v[~meta], e[~meta], label="overwhirling", **style)
    ax_b.errorbar(x[meta], v[meta], e[meta], mfc="none", label="metastable overwhirling", **style)
    rev = result["reversals"]
    ax_b.plot(
        [r["omega_ratio"] for r in rev],
        [r["velocity_minus"] for r in rev],
        "x",
        color="C3",
        ms=7,
        label="motor reversed, $-\\omega$",
    )
    # twirling: the rods that unfolded, and the kicked rod before its whirl grew
    twirl = [(p["omega_ratio"], p["velocity"]) for p in pts if not p["folded"]]
    twirl.append((1 + result["eps"], result["twirling_velocity"]))
    ax_b.plot(*zip(*twirl), "s", color="0.4", ms=4, mfc="none", label="twirling")
    ax_b.axvline(1.0, color="0.6", ls=":", lw=1)
    left = min(x.min(), *(t[0] for t in twirl)) - 0.05
    if result["branch_unfolded_at"]:
        edge = max(result["branch_unfolded_at"])
        ax_b.axvspan(left, edge, color="0.92", zorder=-1)
        ax_b.text(edge - 0.01, 0.15 * v.max(), "unfolds", rotation=90, ha="right", fontsize=8)
    ax_b.set_xlim(left, x.max() + 0.05)
    ax_b.set(xlabel="$|\\omega|/\\omega_c$", ylabel="$\\tilde V_\\parallel$")
    ax_b.legend(loc="lower right", fontsize=8)
    ins = ax_b.inset_axes([0.1, 0.62, 0.3, 0.32])
    runs = [(result["inset"], "-", "$+\\omega$")]
    if result["mirror"] is not None:
        runs.append((result["mirror"]["inset"], "--", "$-\\omega$"))
    for d, style, label in runs:
        ins.plot(d["t"], d["x1"], style, lw=1.2, label=label)
    ins.axvline(result["inset"]["fold_time"], color="0.6", ls=":", lw=1)
    ins.set_xlabel("$t/\\tau_0$", fontsize=8)
    ins.set_ylabel("$\\tilde x_1$", fontsize=8)
    ins.tick_params(labelsize=7)
    ins.legend(fontsize=7, frameon=False)
    ins.set_title(f"$\\varepsilon$ = {result['eps']}", fontsize=8)

    sw = [p for p in result["forces"] if p["folded"]]
    f = np.array([p["force"] for p in sw])
    fl = np.linspace(min(f.min(), 0), max(f.max(), result["velocity_fit"]["stall_force"]), 100)
    vf = result["velocity_fit"]
    ax_c.errorbar(f, [p["velocity"] for p in sw], [p["velocity_stderr"] for p in sw], fmt="o", ms=4)
    ax_c.plot(
        fl,
        vf["intercept"] + vf["slope"] * fl,
        "--",
        color="0.3",
        lw=1,
        label=f"$V_\\parallel$ = {vf['intercept']:.3g} {vf['slope']:+.3g} $F_{{ext}}$",
    )
    ax_c.axhline(0, color="0.6", lw=0.8)
    ax_c.set(xlabel="$\\tilde F_{ext}$ (along $-x$)", ylabel="$\\tilde V_\\parallel$")
    ax_c.legend(fontsize=8)
    ef = result["efficiency_fit"]
    omega = result["forces"][0]["omega"]
    ax_d.errorbar(
        f,
        [100 * p["efficiency"] for p in sw],
        [100 * p["efficiency_stderr"] for p in sw],
        fmt="o",
        ms=4,
    )
    ax_d.plot(
        fl,
        100 * (ef["a"] * fl**2 + ef["b"] * fl) / omega**2,
        "--",
        color="0.3",
        lw=1,
        label=f"parabola, max {100 * ef['eta_max']:.3g} %",
    )
    ax_d.axhline(0, color="0.6", lw=0.8)
    ax_d.set(xlabel="$\\tilde F_{ext}$ (along $-x$)", ylabel="efficiency $\\eta$ (%)")
    ax_d.legend(fontsize=8)
    for ax, label in ((ax_b, "(b)"), (ax_c, "(c)"), (ax_d, "(d)")):
        ax.set_title(label, loc="left")
    n = result["reduced"]["n_bonds"]
    fig.suptitle(
        f"N = {n}, $L_p/L$ = {result['reduced']['persistence_ratio']:g}, "
        "axially sliding base, T = 0",
        fontsize=10,
    )
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small, fast version")
    parser.add_argument("--out", default=os.path.join("docs", "studies", "data"))
    args = parser.parse_args(argv)
    run(args.quick, args.out)


if __name__ == "__main__":
    main()
