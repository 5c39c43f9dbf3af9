"""The boundary between the twirling and the overwhirling basin on an (omega, alpha) grid.

Runs from arcs of bending angle alpha, each labelled by its final state
(`rodsde.classify`), bracket the separatrix: in every omega column, the largest alpha
that still twirls below the smallest that overwhirls.
"""

import dataclasses
from collections.abc import Sequence

import numpy as np

from ._states import OVERWHIRLING


__all__ = ["Separatrix", "separatrix"]


@dataclasses.dataclass(frozen=True)
class Separatrix:
    """Brackets of the separatrix on a grid of runs.

    - `omega_ratios`: the grid's drive frequencies (any unit, increasing), shape
      `(omegas,)`.
    - `alpha_low`, `alpha_high`: per omega, the largest twirling alpha below the smallest
      overwhirling one (rad); `(0, alpha_min)` where every run overwhirls and
      `(alpha_max, inf)` where none does.
    - `monotone`: per omega, whether every run above `alpha_high` overwhirls (a single
      boundary in that column).
    - `end_low`, `end_high`: at the smallest alpha, the largest omega still twirling and
      the smallest overwhirling above it (NaN where there is none): the bracket of the
      separatrix's end on the omega axis, the instability of the straight rod.
    """

    omega_ratios: np.ndarray
    alpha_low: np.ndarray
    alpha_high: np.ndarray
    monotone: np.ndarray
    end_low: float
    end_high: float

    @property
    def end(self) -> float:
        """Middle of the end bracket."""
        return 0.5 * (self.end_low + self.end_high)


def separatrix(
    omega_ratios: Sequence[float] | np.ndarray,
    alphas: Sequence[float] | np.ndarray,
    labels: Sequence[Sequence[str]] | np.ndarray,
) -> Separatrix:
    """Bracket the separatrix from `labels[i][j]`, the final state of the run at
    `omega_ratios[i]` from the arc of angle `alphas[j]` (both increasing)."""
    omega_ratios, alphas = np.asarray(omega_ratios, float), np.asarray(alphas, float)
    over = np.asarray(labels) == OVERWHIRLING
    if over.shape != (len(omega_ratios), len(alphas)):
        raise ValueError(
            f"labels must have shape (omegas, alphas) = {(len(omega_ratios), len(alphas))}, "
            f"got {over.shape}."
        )
    for name, values in (("omega_ratios", omega_ratios), ("alphas", alphas)):
        if len(values) == 0 or np.any(np.diff(values) <= 0):
            raise ValueError(f"{name} must be increasing and not empty, got {values.tolist()}.")
    low, high, monotone = [], [], []
    for column in over:
        first = int(np.argmax(column)) if column.any() else len(alphas)
        low.append(alphas[first - 1] if first > 0 else 0.0)
        high.append(alphas[first] if first < len(alphas) else np.inf)
        monotone.append(bool(column[first:].all()))
    first = int(np.argmax(over[:, 0])) if over[:, 0].any() else len(omega_ratios)
    return Separatrix(
        omega_ratios,
        np.asarray(low),
        np.asarray(high),
        np.asarray(monotone),
        float(omega_ratios[first - 1]) if first > 0 else np.nan,
        float(omega_ratios[first]) if first < len(omega_ratios) else np.nan,
    )
