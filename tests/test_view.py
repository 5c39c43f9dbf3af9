import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rodsde as rs
from rodsde._view import BEAD_COLOUR

from .helpers import random_rod, whirling_rod, write_results


N = 10


def _bead_pixels(fig):
    """Bounding box (left, right, top, bottom) in image pixels of the pixels drawn in the
    beads' colour (their fill or their edge) inside the 3-D view, rows from the top."""
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0
    colours = np.array([BEAD_COLOUR, 0.8 * np.array(BEAD_COLOUR)])
    near = np.min(np.max(np.abs(image[:, :, None] - colours), axis=-1), axis=-1) < 0.03
    box = fig.axes[0].get_window_extent()
    height = image.shape[0]
    inside = np.zeros_like(near)
    inside[int(height - box.y1) : int(height - box.y0), int(box.x0) : int(box.x1)] = True
    rows, cols = np.nonzero(near & inside)
    return cols.min(), cols.max() + 1, rows.min(), rows.max() + 1


def _expected(fig, lo, hi):
    """The image-pixel box of the view's data box [lo, hi] (screen coordinates, a)."""
    ax = fig.axes[0]
    (x0, y0), (x1, y1) = ax.transData.transform([lo, hi])
    height = fig.canvas.get_width_height()[1]
    return x0, x1, height - y1, height - y0


def _render(tmp_path, r, **kwargs):
    path = write_results(tmp_path / "one.nc", [0.0], r[None], np.zeros((1, len(r) - 1)))
    return rs.render_frame(path, 0, size=(480, 320), ribbon=False, **kwargs)


def _check(fig, lo, hi):
    got = np.array(_bead_pixels(fig), float)
    want = np.array(_expected(fig, lo, hi))
    assert np.all(np.abs(got - want) <= 1.5), (got, want)


def test_a_straight_rod_along_x_spans_its_length_in_pixels(tmp_path):
    r = np.stack([np.arange(N + 1.0), np.zeros(N + 1), np.zeros(N + 1)], axis=-1)
    fig = _render(tmp_path, r, elevation=0.0, azimuth=0.0)
    # Looking down -z: x to the right, y up; beads of diameter a.
    _check(fig, (-0.5, -0.5), (N + 0.5, 0.5))
    # The rod spans N + 1 bead diameters at the view's scale.
    left, right, top, bottom = _bead_pixels(fig)
    scale = np.diff(fig.axes[0].transData.transform([(0, 0), (1, 0)])[:, 0])[0]
    assert abs((right - left) / scale - (N + 1)) < 0.2
    assert abs((bottom - top) / scale - 1) < 0.2


def test_a_known_arc_is_where_it_is_from_the_side_and_end_on(tmp_path):
    rod = random_rod(n_bonds=N)
    r, _ = rod.unpack(rs.arc(rod, 2.0))  # in the x-y plane, bending towards +y
    r = np.asarray(r)
    rho = 1 / (2 * np.sin(2.0 / (2 * (N - 1))))  # every bead on one circle
    centre = (0.5, np.sqrt(rho**2 - 0.25))
    np.testing.assert_allclose(np.hypot(r[:, 0] - centre[0], r[:, 1] - centre[1]), rho)
    np.testing.assert_allclose(r[:, 2], 0.0)
    fig = _render(tmp_path, r, elevation=0.0, azimuth=0.0)
    _check(fig, r[:, :2].min(0) - 0.5, r[:, :2].max(0) + 0.5)
    # Looking along -x: the arc is a vertical line of beads, y up, from 0 to max y.
    fig = _render(tmp_path, r, elevation=0.0, azimuth=90.0)
    _check(fig, (-0.5, -0.5), (0.5, r[:, 1].max() + 0.5))


def test_view_basis_is_a_rotation_with_x_horizontal():
    for elevation, azimuth in [(0.0, 0.0), (20.0, 35.0), (-60.0, 120.0), (89.0, -10.0)]:
        basis = rs.view_basis(elevation, azimuth)
        np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(basis) == pytest.approx(1.0)
        assert abs(basis[1, 0]) < 1e-12  # the rotation axis is horizontal on screen
    np.testing.assert_allclose(rs.view_basis(0.0, 0.0), np.eye(3), atol=1e-15)


def test_co_rotating_view_holds_a_rigidly_whirling_rod_still(tmp_path):
    times, positions, psi = whirling_rod(n_frames=5)
    path = write_results(tmp_path / "w.nc", times, positions, psi, omega=2.0)
    boxes = []
    for view in ("co-rotating", "lab"):
        boxes.append([_bead_pixels(rs.render_frame(path, i, size=(480, 320), view=view,
                                                   ribbon=False)) for i in (0, 4)])  # fmt: skip
    still, lab = boxes
    assert still[0] == still[1]
    assert lab[0] != lab[1]
    with pytest.raises(ValueError, match="view must be one of lab, co-rotating"):
        rs.render_frame(path, view="sideways")


_SCRIPT = """
import sys

import matplotlib

matplotlib.use("svg")
import jax
import numpy as np
import rodsde as rs

jax.config.update("jax_enable_x64", True)
sys.path.insert(0, {root!r})
from tests.helpers import whirling_rod, write_results

path = write_results({path!r}, *whirling_rod(n_frames=3))
rs.render_frame(path, 1, {png!r}, size=(320, 240))
rs.animate(path, {gif!r}, size=(320, 240))
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def test_rendering_and_animating_keep_the_matplotlib_backend(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    script = _SCRIPT.format(
        root=root,
        path=str(tmp_path / "r.nc"),
        png=str(tmp_path / "f.png"),
        gif=str(tmp_path / "m.gif"),
    )
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "m.gif").read_bytes()[:6] == b"GIF89a"
