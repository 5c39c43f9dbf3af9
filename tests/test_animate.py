import numpy as np
import pytest
from PIL import Image

import rodsde as rs
from rodsde import _animate

from .helpers import whirling_rod, write_results


@pytest.fixture(scope="module")
def whirl(tmp_path_factory):
    path = tmp_path_factory.mktemp("whirl") / "results.nc"
    return write_results(path, *whirling_rod(n_frames=7), omega=2.0)


def test_gif_has_the_frames_and_size_asked_for(whirl, tmp_path):
    movie = rs.animate(whirl, tmp_path / "m.gif", every=2, size=(320, 240), fps=10.0)
    assert (movie.format, movie.frames, movie.width, movie.height) == ("gif", 4, 320, 240)
    assert movie.note is None
    with Image.open(movie.path) as gif:
        assert gif.format == "GIF" and gif.size == (320, 240)
        assert gif.n_frames == 4  # ceil(7 / 2)
        assert gif.info["duration"] == 100  # ms, 10 fps
    assert movie.describe().startswith(f"wrote {movie.path} (GIF, 4 frames of 320x240 px")


# JAX warns of any fork; ffmpeg's is followed at once by an exec.
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_mp4_has_the_frames_and_size_asked_for(whirl, tmp_path):
    if rs.ffmpeg_executable() is None:
        pytest.skip("no ffmpeg")
    import imageio_ffmpeg

    movie = rs.animate(whirl, tmp_path / "m.mp4", size=(320, 240), view="co-rotating")
    assert (movie.format, movie.frames, movie.path) == ("mp4", 7, str(tmp_path / "m.mp4"))
    reader = imageio_ffmpeg.read_frames(movie.path)
    meta = next(reader)
    frames = list(reader)
    assert tuple(meta["size"]) == (320, 240) and meta["fps"] == 20
    assert len(frames) == 7
    with pytest.raises(ValueError, match="an MP4 needs an even width and height, got 321x240"):
        rs.animate(whirl, tmp_path / "odd.mp4", size=(321, 240))


def test_without_ffmpeg_an_mp4_request_writes_a_gif_and_says_so(whirl, tmp_path, monkeypatch):
    monkeypatch.setattr(_animate, "ffmpeg_executable", lambda: None)
    movie = rs.animate(whirl, tmp_path / "m.mp4", every=3, size=(240, 160))
    assert movie.format == "gif" and movie.path == str(tmp_path / "m.gif")
    assert not (tmp_path / "m.mp4").exists()
    assert "no ffmpeg was found" in movie.describe()
    with Image.open(movie.path) as gif:
        assert gif.n_frames == 3 and gif.size == (240, 160)


def test_frames_differ_as_the_rod_turns(whirl, tmp_path):
    movie = rs.animate(whirl, tmp_path / "m.gif", size=(240, 160))
    with Image.open(movie.path) as gif:
        images = []
        for k in range(gif.n_frames):
            gif.seek(k)
            images.append(np.asarray(gif.convert("RGB"), dtype=float))
    assert all(np.abs(a - b).max() > 0 for a, b in zip(images, images[1:]))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(path="m.avi"), "the movie's name must end in .mp4 or .gif"),
        (dict(fps=0.0), "fps must be a number in \\(0, 120\\]"),
        (dict(every=7), "gives 1 frame \\(every 7 of its 7 frames\\); at least 2 are needed"),
        (dict(size=(100, 100)), "size must be two whole numbers of pixels"),
        (dict(view="sideways"), "view must be one of lab, co-rotating"),
    ],
)
def test_bad_options_are_refused_by_name(whirl, tmp_path, kwargs, message):
    path = tmp_path / kwargs.pop("path", "m.gif")
    with pytest.raises(ValueError, match=message):
        rs.animate(whirl, path, **kwargs)
