"""Where a rod driven up a stepwise ramp first folds, and how that spreads over seeds.

Times in tau0, frequencies in rad/tau0, torques in k_BT.
"""

from collections.abc import Sequence

import numpy as np

from ._analysis import running_mean
from ._ensemble import FoldStop
from ._observables import Observables
from ._states import FOLD_EXTENSION


__all__ = ["ramp_levels", "ramp_transition", "transition_statistics"]


def ramp_levels(obs: Observables, hold: float, omega_c: float, n_bonds: int) -> list[dict]:
    """Means over the second half of each hold of `hold` tau0 (levels with at least two
    frames there): `omega_ratio` (the level's omega / `omega_c`), `extension`,
    `end_radius_over_length`, `chi` (rad/tau0) and `base_torque` (k_BT)."""
    t, omega = obs.time, obs.omega
    level = np.floor(t / hold + 1e-9).astype(int)
    levels = []
    for k in np.unique(level):
        sel = (level == k) & (t - k * hold > 0.5 * hold)
        if sel.sum() < 2:
            continue
        levels.append(
            dict(
                omega_ratio=float(omega[sel][0] / omega_c),
                extension=float(obs.extension[sel].mean()),
                end_radius_over_length=float(obs.end_radius[sel].mean() / n_bonds),
                chi=float(obs.chi[sel].mean()),
                base_torque=float(obs.base_torque[sel].mean()),
            )
        )
    return levels


def ramp_transition(obs: Observables, hold: float, omega_c: float, stop: FoldStop) -> dict:
    """The first fold on a ramp of holds of `hold` tau0 as `stop` sees it:
    `omega_star_ratio` (omega at the fold over `omega_c`, `None` if the ramp ended
    unfolded), `folded_at_start` (during the first hold: omega* is at or below the start
    of the ramp), `fold_time` (tau0) and `unfolded_after` (the fraction of frames after
    the fold whose smoothed extension is back above `rodsde.FOLD_EXTENSION`)."""
    t, ext = obs.time, obs.extension
    fold = stop.fold_frame(ext)
    if fold is None:
        return dict(
            omega_star_ratio=None, folded_at_start=False, fold_time=None, unfolded_after=None
        )
    smooth = running_mean(ext, stop.window)
    return dict(
        omega_star_ratio=float(obs.omega[fold] / omega_c),
        folded_at_start=bool(t[fold] < hold),
        fold_time=float(t[fold]),
        unfolded_after=float(np.mean(smooth[fold:] > FOLD_EXTENSION)),
    )


def transition_statistics(transitions: Sequence[dict]) -> dict:
    """omega*/omega_c over seeds (`ramp_transition` dicts): `seeds`, `censored` (never
    folded), `folded_at_start`, the mean, sample standard deviation and standard error
    of `omega_star_ratio` over the folded seeds (`None` where undefined), its values, and
    `unfolded_after_mean`."""
    w = np.array([j["omega_star_ratio"] for j in transitions if j["omega_star_ratio"] is not None])
    after = [j["unfolded_after"] for j in transitions if j["unfolded_after"] is not None]
    many = len(w) > 1
    return dict(
        seeds=len(transitions),
        censored=len(transitions) - len(w),
        folded_at_start=sum(bool(j["folded_at_start"]) for j in transitions),
        omega_star_ratio_mean=float(w.mean()) if len(w) else None,
        omega_star_ratio_std=float(w.std(ddof=1)) if many else None,
        omega_star_ratio_sem=float(w.std(ddof=1) / np.sqrt(len(w))) if many else None,
        omega_star_ratio_values=w.tolist(),
        unfolded_after_mean=float(np.mean(after)) if len(w) else None,
    )
