import subprocess
import sys
import textwrap

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

import rodsde as rs


def _dataset(n_frames=12, n_bonds=5):
    t = np.linspace(0.0, 1.0, n_frames)
    x = np.arange(n_bonds + 1, dtype=float)
    positions = np.stack(
        [np.stack([x, 0.1 * np.cos(s) * x, 0.1 * np.sin(s) * x], axis=-1) for s in t]
    )
    return xr.Dataset(
        dict(
            positions=(("time", "bead", "xyz"), positions),
            end_radius=(("time",), 0.1 * n_bonds * np.ones(n_frames)),
            chi=(("time",), np.ones(n_frames)),
            base_torque=(("time",), np.linspace(1.0, 2.0, n_frames)),
        ),
        coords=dict(time=t),
    )


def test_plot_run_returns_figure_and_writes_png(tmp_path):
    fig = rs.plot_run(_dataset(), tmp_path / "f.png", n_snapshots=4, omega_c=3.0)
    assert isinstance(fig, Figure)
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


_SCRIPT = """
import sys

import matplotlib

matplotlib.use("svg")
import rodsde as rs

sys.path.insert(0, {tests!r})
from test_plot import _dataset

rs.plot_run(_dataset(), {path!r})
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def test_plotting_keeps_the_matplotlib_backend(tmp_path):
    import os

    path = tmp_path / "f.png"
    script = _SCRIPT.format(tests=os.path.dirname(__file__), path=str(path))
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
