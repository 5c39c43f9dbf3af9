"""Where and how a result was made: package versions, git commit, date, host, command."""

import datetime
import importlib.metadata
import os
import platform
import socket
import subprocess
import sys


__all__ = ["provenance", "save_json"]

_PACKAGES = ("rodsde", "jax", "jaxlib", "diffrax", "equinox", "lineax", "numpy")


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> str | None:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        proc = subprocess.run(
            ["git", *args], cwd=here, capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.strip()


def _git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout this package runs from, or (None, None)."""
    here = os.path.dirname(os.path.abspath(__file__))
    top = _git("rev-parse", "--show-toplevel")
    # Only a checkout of rodsde itself, not some repository it is installed inside.
    if top is None or os.path.realpath(top) != os.path.realpath(os.path.dirname(here)):
        return None, None
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return commit, None if status is None else status != ""


def provenance() -> dict:
    """A JSON-able record of this process: `versions` (rodsde, its numerical
    dependencies and python), `git_commit` and `git_dirty` when rodsde runs from a git
    checkout (else None), the UTC `date` (ISO 8601), `host`, `platform` and `command`
    (`sys.argv`)."""
    commit, dirty = _git_state()
    versions = {name: _version(name) for name in _PACKAGES}
    versions["python"] = platform.python_version()
    return dict(
        versions=versions,
        git_commit=commit,
        git_dirty=dirty,
        date=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        host=socket.gethostname(),
        platform=platform.platform(),
        command=list(sys.argv),
    )


def _plain(x):
    """JSON form of NumPy scalars and arrays (and `str` of anything else)."""
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def save_json(path: str | os.PathLike, data: dict, *, indent: int = 1) -> None:
    """Write `data` as JSON to `path` with a `provenance` entry (see `provenance`) added,
    atomically: a file of that name is either the old one or the complete new one."""
    import json

    out = dict(data, provenance=provenance())
    path = os.fspath(path)
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w") as f:
            json.dump(out, f, indent=indent, default=_plain)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
