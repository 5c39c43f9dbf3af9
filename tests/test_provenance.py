import datetime
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import rodsde as rs


def test_provenance():
    record = rs.provenance()
    json.dumps(record)
    assert set(record) >= {"versions", "git_commit", "git_dirty", "date", "host", "command"}
    for name in ("rodsde", "jax", "jaxlib", "diffrax", "equinox", "numpy", "python"):
        assert record["versions"][name]
    assert record["date"].endswith("+00:00")
    assert record["command"] == sys.argv
    # a checkout has .git, a folder (or a file, in a git worktree)
    checkout = os.path.exists(os.path.join(os.path.dirname(rs.__file__), "..", ".git"))
    if checkout:
        assert len(record["git_commit"]) == 40 and isinstance(record["git_dirty"], bool)


def test_date_is_utc_now_and_versions_are_those_installed():
    import importlib.metadata
    import platform

    before = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    record = rs.provenance()
    after = datetime.datetime.now(datetime.UTC)
    assert before <= datetime.datetime.fromisoformat(record["date"]) <= after
    assert record["versions"]["rodsde"] == rs.__version__
    assert record["versions"]["jax"] == importlib.metadata.version("jax")
    assert record["versions"]["python"] == platform.python_version()
    assert record["host"] and record["platform"]
    top = os.path.dirname(os.path.dirname(os.path.abspath(rs.__file__)))
    if os.path.exists(os.path.join(top, ".git")):
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=top, capture_output=True)
        assert record["git_commit"] == head.stdout.decode().strip()


def test_save_json_adds_the_provenance_and_plain_numbers(tmp_path):
    path = tmp_path / "out.json"
    data = dict(
        omega=np.float64(2.5), n=np.int64(30), chi=np.arange(3.0), flag=np.bool_(True),
        nested=dict(values=np.ones((2, 2))), other=rs.ConstantDrive,
    )  # fmt: skip
    rs.save_json(path, data)
    saved = json.loads(path.read_text())
    assert saved["omega"] == 2.5 and saved["n"] == 30 and saved["flag"] is True
    assert saved["chi"] == [0.0, 1.0, 2.0] and saved["nested"]["values"] == [[1.0, 1.0]] * 2
    assert saved["other"] == str(rs.ConstantDrive)  # anything else by its str
    assert set(saved["provenance"]) == set(rs.provenance())
    assert saved["provenance"]["versions"]["rodsde"] == rs.__version__
    assert "provenance" not in data  # the caller's dict is left as it was
    assert os.listdir(tmp_path) == ["out.json"]


def test_save_json_replaces_a_file_whole_or_not_at_all(tmp_path, monkeypatch):
    # A write that fails half-way leaves the old file and no temporary file behind.
    path = tmp_path / "out.json"
    rs.save_json(path, dict(version=1))

    def broken_dump(obj, f, **kwargs):
        f.write('{"version": 2, "trunc')
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", broken_dump)
    with pytest.raises(OSError, match="disk full"):
        rs.save_json(path, dict(version=2))
    monkeypatch.undo()
    assert json.loads(path.read_text())["version"] == 1
    assert os.listdir(tmp_path) == ["out.json"]
    rs.save_json(path, dict(version=3))
    assert json.loads(path.read_text())["version"] == 3
