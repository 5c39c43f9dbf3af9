import os
import re

import rodsde as rs


def test_the_default_folder_is_per_cpu_type_under_the_home_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("RODSDE_COMPILATION_CACHE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    folder = rs.compilation_cache_dir()
    parent, tag = os.path.split(folder)
    assert parent == os.path.join(str(tmp_path), ".cache", "rodsde", "jax")
    assert re.fullmatch(r"[0-9a-f]{12}", tag) and rs.compilation_cache_dir() == folder
    assert not os.path.exists(folder)  # not made until used
    monkeypatch.setenv("RODSDE_COMPILATION_CACHE", "")  # empty: the default
    assert rs.compilation_cache_dir() == folder


def test_the_variable_names_the_folder_as_it_is(monkeypatch):
    monkeypatch.setenv("RODSDE_COMPILATION_CACHE", "relative/jax-cache")
    assert rs.compilation_cache_dir() == "relative/jax-cache"
