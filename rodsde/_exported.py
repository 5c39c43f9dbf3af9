"""Compiled programs kept on disk as exported StableHLO (`jax.export`), so that a later
process calls them without tracing the Python that built them.

JAX's persistent compilation cache skips XLA's compilation, but every process still
traces the integrator in Python first, and for an adaptive solve of the rod that takes
longer than the run itself (about 7 s of a warm `rodsde run` of 10 tau0). A
`disk_cached` function exports its program once per static configuration and argument
shapes, and later calls, in any process, deserialise it and compile it through the
compilation cache.

Nothing is written unless `enable` named a folder (the command line, the workers of a
sweep do, beside their compilation cache). Calls with traced
arguments (inside `jit`, `vmap`, `grad`) and calls whose static part cannot be named
safely (a function, an object of an unknown type) take the ordinary jitted path.
"""

import functools
import hashlib
import importlib.metadata
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import numpy as np
from jax import export


__all__ = ["disk_cached", "enable", "folder"]

_FOLDER: list[str | None] = [None]
# Libraries whose node types may appear in a key: their repr is data, not an address.
_KNOWN_MODULES = ("rodsde", "diffrax", "equinox", "jax", "lineax", "optimistix", "builtins")
_PLAIN = (bool, int, float, complex, str, type(None))


def enable(path: str | os.PathLike | None) -> None:
    """Keep exported programs in `path` (created when first written); `None` stops."""
    _FOLDER[0] = None if path is None else os.fspath(path)


def folder() -> str | None:
    """The folder exported programs are kept in, or None where none was enabled."""
    return _FOLDER[0]


@functools.cache
def _libraries() -> str:
    """This package's source and the versions of the libraries that trace and lower it."""
    digest = hashlib.sha256()
    for source in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    for name in ("jax", "jaxlib", "diffrax", "equinox", "lineax", "optimistix"):
        try:
            digest.update(f"{name}={importlib.metadata.version(name)}".encode())
        except importlib.metadata.PackageNotFoundError:
            digest.update(f"{name}=-".encode())
    return digest.hexdigest()


_FLAGS = (
    "jax_enable_x64",
    "jax_default_matmul_precision",
    "jax_numpy_rank_promotion",
    "jax_numpy_dtype_promotion",
)


def _environment() -> str:
    """What every key shares: the libraries, the JAX settings that change the traced
    program, and the backend."""
    flags = ",".join(f"{flag}={getattr(jax.config, flag)}" for flag in _FLAGS)
    return f"{_libraries()};{flags};{jax.default_backend()}"


def _node_names(tree, out: list[str]) -> bool:
    """Append a name for every node of `tree`; False if a node cannot be named safely."""
    data = tree.node_data()
    if data is not None:
        kind, aux = data
        if kind.__module__.split(".")[0] not in _KNOWN_MODULES:
            return False
        text = repr(aux)
        if " at 0x" in text or "..." in text:  # an address, or an abbreviated array
            return False
        out.append(f"{kind.__module__}.{kind.__qualname__}{text}")
    return all(_node_names(child, out) for child in tree.children())


def _leaf_name(leaf) -> str | None:
    if eqx.is_array(leaf):
        return f"array{tuple(leaf.shape)}{leaf.dtype}{getattr(leaf, 'weak_type', False)}"
    if isinstance(leaf, _PLAIN):
        return f"{type(leaf).__name__}:{leaf!r}"
    return None


def _key(name: str, args: tuple) -> str | None:
    """A file name that determines the traced program of `name` at `args`, or None if
    some part of `args` has no safe name."""
    leaves, tree = jax.tree.flatten(args, is_leaf=lambda x: x is None)
    parts = [name, _environment()]
    if not _node_names(tree, parts):
        return None
    for leaf in leaves:
        text = _leaf_name(leaf)
        if text is None:
            return None
        parts.append(text)
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:32]


def _write(path: Path, blob: bytes) -> None:
    """Write atomically, so that concurrent processes never read half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as f:
            f.write(blob)
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise


_loaded: dict[str, Callable | None] = {}
_stats = {"exported": 0, "loaded": 0, "fallback": 0}


def _program(fn, key: str, leaves, tree, static) -> Callable | None:
    """The jitted call of the exported program for `key`: from memory, from disk, or
    exported now and written. None where it cannot be exported."""
    if key in _loaded:
        return _loaded[key]
    path = Path(_FOLDER[0]) / f"{key}.jaxexport"
    exported = None
    if path.exists():
        try:
            exported = export.deserialize(bytearray(path.read_bytes()))
            _stats["loaded"] += 1
        except Exception:  # written by another version, or damaged: export again
            exported = None
    if exported is None:

        def flat(*arrays):
            args, kwargs = eqx.combine(jax.tree.unflatten(tree, arrays), static)
            return jax.tree.leaves(fn(*args, **kwargs))

        shapes = [
            jax.ShapeDtypeStruct(np.shape(x), x.dtype, weak_type=getattr(x, "weak_type", False))
            for x in leaves
        ]
        try:
            exported = export.export(jax.jit(flat))(*shapes)
            blob = exported.serialize()
        except Exception:  # a host callback, an unstable custom call: not exportable
            _loaded[key] = None
            return None
        try:
            _write(path, bytes(blob))
        except OSError:
            pass  # a read-only folder costs this process's export only
        _stats["exported"] += 1
    call = jax.jit(exported.call)
    _loaded[key] = call
    return call


def disk_cached(fn: Callable, structure: Callable[..., Any]) -> Callable:
    """`fn` (a jitted function of pytrees), whose program is exported to and loaded from
    the folder given to `enable`.

    **Arguments:**

    - `fn`: called as `fn(*args, **kwargs)`; the array leaves of the arguments are the
      program's inputs and the rest is static (part of the key, with the array shapes
      and dtypes).
    - `structure`: `structure(*args, **kwargs)` gives the tree structure of `fn`'s
      output without tracing it (the output's leaves come back in that order).
    """
    inner = getattr(fn, "__wrapped__", fn)
    name = f"{inner.__module__}.{inner.__qualname__}"

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if _FOLDER[0] is None or jax.config.jax_disable_jit or jax.config.jax_debug_nans:
            return fn(*args, **kwargs)
        dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
        leaves, tree = jax.tree.flatten(dynamic)
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return fn(*args, **kwargs)
        key = _key(name, (args, kwargs))
        program = None if key is None else _program(fn, key, leaves, tree, static)
        if program is None:
            _stats["fallback"] += 1
            return fn(*args, **kwargs)
        return jax.tree.unflatten(structure(*args, **kwargs), program(*leaves))

    return call
