import re

import pytest

import rodsde as rs
from rodsde import _memory
from rodsde._mobility import BLOCKED_FROM, ROWS_PER_BLOCK


def test_check_memory():
    need = rs.check_memory(30, available=2**40)
    assert 0 < need < 2**30
    with pytest.raises(ValueError, match=r"^n_bonds = 3000 needs about .* GiB .*; this machine "):
        rs.check_memory(3000, available=2**20)
    with pytest.raises(ValueError, match="n_bonds must be an integer >= 1"):
        rs.check_memory(0)
    # The largest N named is the largest that passes; without dense matrices (Lanczos
    # noise, explicit scheme) N = 3000 fits where the dense matrices do not.
    gib = 2**30
    with pytest.raises(
        ValueError, match=r"enough for n_bonds <= (\d+) \(n_bonds <= (\d+) run matrix-free"
    ) as e:
        rs.check_memory(3000, available=2 * gib)
    largest, matrix_free = map(
        int, re.search(r"<= (\d+) \(n_bonds <= (\d+)", str(e.value)).groups()
    )
    rs.check_memory(largest, available=2 * gib)
    with pytest.raises(ValueError):
        rs.check_memory(largest + 1, available=2 * gib)
    rs.check_memory(matrix_free, available=2 * gib, dense=False)
    with pytest.raises(ValueError, match=r"matrix-free step; .* enough for n_bonds <= \d+\.$"):
        rs.check_memory(matrix_free + 1, available=2 * gib, dense=False)
    assert rs.check_memory(3000, available=2 * gib, dense=False) < 2 * gib


def test_check_memory_without_a_known_limit_checks_nothing(monkeypatch):
    from rodsde import _memory

    assert _memory._available() > 0
    monkeypatch.setattr(_memory, "_available", lambda: None)
    assert rs.check_memory(100_000) > 2**40


def test_dense_estimate_counts_the_matrices_it_names():
    # _MATRICES float64 matrices of side m = 3 (N + 1), exactly; so doubling N + 1
    # quadruples it.
    for n in (1, 6, 30, 1000):
        m = 3 * (n + 1)
        assert rs.check_memory(n, available=2**60) == _memory._MATRICES * 8 * m * m
        assert rs.check_memory(2 * n + 1, available=2**60) == 4 * rs.check_memory(n, 2**60)


def test_matrix_free_estimate_grows_as_n():
    # Per bead a Krylov basis and state vectors, plus one (rows, N + 1) block of pair
    # arrays: all N + 1 rows below BLOCKED_FROM beads, ROWS_PER_BLOCK rows from there on.
    def need(n):
        return rs.check_memory(n, available=2**60, dense=False)

    per_bead = _memory._PER_BEAD
    for beads in (7, BLOCKED_FROM - 1):
        assert need(beads - 1) == beads * (per_bead + 8 * _memory._BLOCK_ARRAYS * beads)
    for beads in (BLOCKED_FROM, 10**5):
        rows = ROWS_PER_BLOCK
        assert need(beads - 1) == beads * (per_bead + 8 * _memory._BLOCK_ARRAYS * rows)
    # linear from there on: twice the beads, twice the bytes
    for beads in (BLOCKED_FROM, 10**5):
        assert need(2 * beads - 1) == 2 * need(beads - 1)
    # far below the dense matrices of the same rod
    assert need(3000) < rs.check_memory(3000, available=2**60) / 100


@pytest.mark.parametrize("dense", [True, False])
def test_refusal_names_the_largest_n_that_fits(dense):
    # With exactly the memory N = 40 needs, N = 40 passes and N = 41 is refused in one
    # line that names n_bonds, both sizes and n_bonds <= 40.
    fits = rs.check_memory(40, available=2**60, dense=dense)
    assert rs.check_memory(40, available=fits, dense=dense) == fits
    with pytest.raises(ValueError) as err:
        rs.check_memory(41, available=fits, dense=dense)
    line = str(err.value)
    assert "\n" not in line and line.startswith("n_bonds = 41 needs about ")
    assert re.search(r"enough for n_bonds <= 40\b", line)
    assert (" with LanczosNoise " in line) == dense


@pytest.mark.parametrize("n_bonds", [0, -3, True])
def test_bad_n_bonds_is_refused_with_one_line(n_bonds):
    with pytest.raises(ValueError, match=r"^n_bonds must be an integer >= 1, got .*\.$"):
        rs.check_memory(n_bonds, available=2**60)


def test_which_runs_form_dense_matrices():
    from rodsde._memory import forms_dense_matrices

    lanczos, cholesky = rs.LanczosNoise(), rs.CholeskyNoise()
    assert not forms_dense_matrices(True, "explicit", lanczos)
    assert not forms_dense_matrices(True, "implicit", lanczos, "gmres")
    assert forms_dense_matrices(True, "implicit", lanczos)  # the dense LU
    assert forms_dense_matrices(True, "implicit", cholesky, "gmres")  # the noise
    assert forms_dense_matrices(False, "explicit", lanczos)  # the deterministic solver ...
    assert not forms_dense_matrices(False, "explicit", cholesky, "gmres")  # ... unless GMRES
