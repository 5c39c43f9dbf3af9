"""One rule for the state of a driven rod: twirling, overwhirling or in between.

Thresholds (dimensionless; R is the end radius, L = N a, extension (x_end - x_base)/L):

- **twirling**: straight along the axis, extension > `STRAIGHT_EXTENSION` = 0.95 and
  R/L < `STRAIGHT_RADIUS` = 0.05;
- **overwhirling**: folded, the free end behind the base plane, extension <
  `FOLD_EXTENSION` = 0. Every steady overwhirled state found here (N = 15-30,
  0.7-2 omega_c) has extension between -0.3 and -0.7, and its R/L can be as small as
  0.02 at 2 omega_c, so the extension, not the radius, tells it apart;
- **transient**: anything else, a rod on its way between the two (a growing or
  decaying bend, a fold in progress).
"""

import numpy as np
from jaxtyping import ArrayLike


__all__ = [
    "classify",
    "is_folded",
    "is_straight",
    "TWIRLING",
    "OVERWHIRLING",
    "TRANSIENT",
    "STRAIGHT_EXTENSION",
    "STRAIGHT_RADIUS",
    "FOLD_EXTENSION",
]

TWIRLING = "twirling"
OVERWHIRLING = "overwhirling"
TRANSIENT = "transient"
STRAIGHT_EXTENSION = 0.95
STRAIGHT_RADIUS = 0.05
FOLD_EXTENSION = 0.0


def is_folded(extension: ArrayLike) -> np.bool_ | np.ndarray:
    """Whether the free end is behind the base plane (extension < `FOLD_EXTENSION`)."""
    return np.asarray(extension) < FOLD_EXTENSION


def is_straight(
    extension: ArrayLike, end_radius_over_length: ArrayLike, tolerance: float | None = None
) -> np.bool_ | np.ndarray:
    """Whether the rod is straight along the axis: extension > `STRAIGHT_EXTENSION` and
    R/L < `STRAIGHT_RADIUS`, or, with a `tolerance`, extension > 1 - `tolerance` and
    R/L < `tolerance`."""
    floor, radius = (
        (STRAIGHT_EXTENSION, STRAIGHT_RADIUS) if tolerance is None else (1 - tolerance, tolerance)
    )
    return (np.asarray(extension) > floor) & (np.asarray(end_radius_over_length) < radius)


def classify(extension: float, end_radius_over_length: float) -> str:
    """The state of a rod with this extension (x_end - x_base)/L and end radius R/L:
    `"twirling"`, `"overwhirling"` or `"transient"` (see the module's thresholds)."""
    if is_folded(extension):
        return OVERWHIRLING
    if is_straight(extension, end_radius_over_length):
        return TWIRLING
    return TRANSIENT
