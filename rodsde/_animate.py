"""Movies of a results file: the frames of `rodsde.render_frame`, as an MP4 where ffmpeg
is present and as a GIF (through Pillow) everywhere."""

import dataclasses
import os
import pathlib
import shutil

import xarray as xr

from ._trajectory import read_trajectory
from ._view import Scene


__all__ = ["animate", "Movie", "ffmpeg_executable", "FORMATS"]

FORMATS = (".mp4", ".gif")


@dataclasses.dataclass(frozen=True)
class Movie:
    """A movie that `rodsde.animate` wrote: its `path`, `format` (`"mp4"` or `"gif"`),
    number of `frames`, `width` and `height` in pixels, `fps`, and a `note` saying why
    the format differs from the one asked for (`None` if it does not)."""

    path: str
    format: str
    frames: int
    width: int
    height: int
    fps: float
    note: str | None = None

    def describe(self) -> str:
        """One line: what was written where."""
        line = (
            f"wrote {self.path} ({self.format.upper()}, {self.frames} frames of "
            f"{self.width}x{self.height} px at {self.fps:g} fps)"
        )
        return f"{line}; {self.note}" if self.note else line


def ffmpeg_executable() -> str | None:
    """The ffmpeg program that MP4 movies are written with: matplotlib's
    `animation.ffmpeg_path` where it is found on the PATH, else the one that the
    `imageio-ffmpeg` package ships (if installed), else `None`."""
    import matplotlib as mpl

    found = shutil.which(mpl.rcParams["animation.ffmpeg_path"])
    if found:
        return found
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError, OSError):
        return None


def animate(
    results: "str | os.PathLike | xr.Dataset",
    path: str | os.PathLike,
    *,
    view: str = "lab",
    fps: float = 20.0,
    every: int = 1,
    size: tuple[int, int] = (720, 400),
    elevation: float = 20.0,
    azimuth: float = 35.0,
    ribbon: bool = True,
    omega_c: float | None = None,
) -> Movie:
    """A movie of a results file: the rod in 3-D with its material frame as a ribbon
    coloured by the twist density, the rotation axis and a time stamp in tau0 and in
    1/omega_c, beside R/L, chi and M against time with a moving cursor (the frames of
    `rodsde.render_frame`).

    **Arguments:**

    - `results`: a results file or its `xarray.Dataset`, with at least two frames left
      after `every`.
    - `path`: the movie, ending in `.mp4` or `.gif`. An MP4 needs ffmpeg (see
      `ffmpeg_executable`); without it a GIF is written beside it (`path` with the
      suffix `.gif`), and the returned `Movie` says so.
    - `view`: `"lab"` or `"co-rotating"` (turning with the free end at chi, where the
      overwhirled state stands still).
    - `fps`: frames per second of the movie, > 0.
    - `every`: show every `every`-th saved frame (the movie has ceil(frames / every)).
    - `size`: (width, height) in pixels, even for an MP4.
    - `elevation`, `azimuth`, `ribbon`, `omega_c`: as for `rodsde.render_frame`.

    **Returns:** a `Movie` describing the file written.
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"the movie's name must end in .mp4 or .gif, got {os.fspath(path)!r}")
    if not (isinstance(fps, int | float) and 0 < fps <= 120):
        raise ValueError(f"fps must be a number in (0, 120], got {fps!r}")
    ds = read_trajectory(results, min_frames=2, every=every)
    scene = Scene(
        ds,
        view=view,
        size=size,
        elevation=elevation,
        azimuth=azimuth,
        ribbon=ribbon,
        omega_c=omega_c,
    )
    width, height = scene.fig.canvas.get_width_height()
    note, ffmpeg = None, None
    if suffix == ".mp4":
        ffmpeg = ffmpeg_executable()
        if ffmpeg is None:
            path = path.with_suffix(".gif")
            note = "no ffmpeg was found, so a GIF instead of an MP4"
        elif width % 2 or height % 2:
            raise ValueError(f"an MP4 needs an even width and height, got {width}x{height}")
    path.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib as mpl
    from matplotlib.animation import FFMpegWriter, PillowWriter

    if ffmpeg is not None:
        # H.264 in yuv420p plays in browsers and presentation software.
        with mpl.rc_context({"animation.ffmpeg_path": ffmpeg}):
            writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
            _write(scene, writer, path)
        fmt = "mp4"
    else:
        _write(scene, PillowWriter(fps=fps), path)
        fmt = "gif"
    return Movie(os.fspath(path), fmt, scene.n_frames, width, height, float(fps), note)


def _write(scene: Scene, writer, path: pathlib.Path) -> None:
    with writer.saving(scene.fig, os.fspath(path), dpi=scene.fig.dpi):
        for i in range(scene.n_frames):
            scene.show(i)
            writer.grab_frame()
