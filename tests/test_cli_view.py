import os

import numpy as np
import pytest
from PIL import Image

import rodsde as rs
from rodsde._cli import main

from .helpers import whirling_rod, write_results


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "results.nc"
    return str(write_results(path, *whirling_rod(n_frames=5), omega=2.0))


def _one_error_line(capsys, command):
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"rodsde {command}: error: ")
    return lines[0]


def test_animate_writes_the_movie_and_one_line(results, tmp_path, capsys):
    out = str(tmp_path / "m.gif")
    assert main(["animate", results, "--out", out, "--every", "2", "--size", "320x240"]) == 0
    assert capsys.readouterr().out.strip() == (
        f"wrote {out} (GIF, 3 frames of 320x240 px at 20 fps)"
    )
    with Image.open(out) as gif:
        assert gif.n_frames == 3 and gif.size == (320, 240)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["nothere.nc"], "no such results file: nothere.nc"),
        (["FOREIGN"], "FOREIGN is not a rodsde results file (not a readable netCDF/HDF5 file"),
        (["ONE"], "ONE gives 1 frame; at least 2 are needed"),
        (["RESULTS", "--out", "m.avi"], "the movie's name must end in .mp4 or .gif, got 'm.avi'"),
    ],
)
def test_animate_names_the_problem_in_one_line(results, tmp_path, capsys, argv, message):
    foreign = tmp_path / "foreign.nc"
    foreign.write_text("a text file")
    one = write_results(tmp_path / "one.nc", *(a[:1] for a in whirling_rod(n_bonds=4)))
    names = dict(FOREIGN=str(foreign), ONE=str(one), RESULTS=results)
    argv = [names.get(a, a) for a in argv]
    message = message.replace("FOREIGN", str(foreign)).replace("ONE", str(one))
    assert main(["animate", *argv]) == 1
    assert _one_error_line(capsys, "animate").startswith(f"rodsde animate: error: {message}")


@pytest.mark.parametrize(
    "option, message",
    [
        (["--view", "sideways"], "argument --view: invalid choice: 'sideways'"),
        (["--fps", "0"], "argument --fps: must be > 0, got '0'"),
        (["--every", "0"], "argument --every: must be >= 1, got 0"),
        (["--size", "big"], "argument --size: expected WIDTHxHEIGHT in pixels, got 'big'"),
    ],
)
def test_animate_refuses_a_bad_option_in_one_line(results, capsys, option, message):
    with pytest.raises(SystemExit) as exit_:
        main(["animate", results, *option])
    assert exit_.value.code == 2
    assert message in _one_error_line(capsys, "animate")


def test_export_writes_a_collection_beside_the_results(results, capsys):
    assert main(["export", results, "--every", "2"]) == 0
    pvd = os.path.join(os.path.dirname(results), "trajectory.pvd")
    assert capsys.readouterr().out.strip() == f"wrote {pvd} and 3 .vtu frames beside it"
    assert os.path.exists(pvd.replace(".pvd", "_00002.vtu"))
    assert main(["export", "nothere.nc"]) == 1
    assert _one_error_line(capsys, "export").endswith("error: no such results file: nothere.nc")


def test_run_animate_writes_the_movie_beside_the_figure(results, tmp_path, capsys, monkeypatch):
    # The run itself is stood in for by a results file: this checks the command's wiring.
    def simulate(rod, y0, config, path, **kwargs):
        return rs.open_results(results)

    monkeypatch.setattr(rs, "simulate", simulate)
    out = tmp_path / "run"
    assert main(["run", "--bonds", "8", "--out", str(out), "--animate", "--quiet"]) == 0
    assert (out / "figure.png").exists()
    movies = sorted(p.name for p in out.iterdir() if p.stem == "movie")
    assert movies == (["movie.mp4"] if rs.ffmpeg_executable() else ["movie.gif"])
    assert capsys.readouterr().out == ""
    assert np.isfinite(os.path.getsize(out / movies[0]))
