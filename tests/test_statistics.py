"""Blocking and transient removal on AR(1) series, whose standard error is known exactly."""

import numpy as np
import pytest
import scipy.signal

from rodsde._statistics import (
    block_average,
    blocking_curve,
    mser_truncation,
    steady_state_average,
)


def ar1(rng, n, phi):
    """Stationary AR(1), x_i = phi x_(i-1) + e_i with unit Gaussian e_i; shape (n,)."""
    x = scipy.signal.lfilter([1.0], [1.0, -phi], rng.standard_normal(n))
    x0 = rng.standard_normal() / np.sqrt(1 - phi**2)
    return x + x0 * phi ** np.arange(1, n + 1)


def ar1_stderr(n, phi):
    """Exact standard error of the mean of n consecutive stationary AR(1) samples:
    Var = (g0/n) [(1+phi)/(1-phi) - 2 phi (1 - phi^n) / (n (1-phi)^2)], g0 = 1/(1-phi^2)."""
    g0 = 1 / (1 - phi**2)
    ratio = (1 + phi) / (1 - phi) - 2 * phi * (1 - phi**n) / (n * (1 - phi) ** 2)
    return np.sqrt(g0 / n * ratio)


@pytest.mark.parametrize("phi, n", [(0.9, 2**16), (0.5, 2**14), (0.0, 2**14)])
def test_block_average_matches_exact_ar1_stderr(phi, n):
    rng = np.random.default_rng(11)
    exact = ar1_stderr(n, phi)
    ratios, naive, covered = [], [], 0
    for _ in range(100):
        x = ar1(rng, n, phi)
        b = block_average(x)
        assert b.converged and b.n_blocks >= 8
        ratios.append(b.stderr / exact)
        naive.append(np.std(x) / np.sqrt(n) / exact)
        covered += abs(b.mean) < 2 * b.stderr  # the true mean is 0
    ratios = np.asarray(ratios)
    # Each estimate has a relative error ~ 1/sqrt(2 n_blocks) <~ 9 %, and blocking
    # underestimates by ~ tau/B (~2 % here): the average over 100 series is within 5 %,
    # every single one within 35 %, and the 2-sigma interval covers the mean ~95 % of
    # the time (at least 85 of 100 is 4 binomial deviations below that).
    assert abs(ratios.mean() - 1) < 0.05
    assert ratios.min() > 0.65 and ratios.max() < 1.35
    assert covered >= 85
    if phi > 0.3:
        # the naive error bar ignores the correlations and would fail the same check
        assert abs(np.mean(naive) - 1) > 0.3


def test_block_size_follows_correlation_time():
    rng = np.random.default_rng(3)
    n = 2**16
    sizes = {phi: block_average(ar1(rng, n, phi)).block_size for phi in (0.0, 0.9, 0.98)}
    # 2 tau_int = (1 + phi)/(1 - phi) = 1, 19, 99 samples: the plateau starts later
    assert sizes[0.0] <= 64 < sizes[0.9] < sizes[0.98] <= n // 8


def test_blocking_curve_shapes_and_plateau():
    rng = np.random.default_rng(4)
    x = ar1(rng, 4096, 0.9)
    sizes, errs, err_errs = blocking_curve(x)
    assert sizes.tolist() == [2**k for k in range(12)]
    assert errs.shape == err_errs.shape == sizes.shape
    # correlated data: the estimate grows from the naive value towards the plateau
    assert errs[6] > 3 * errs[0]


def test_constant_and_short_series():
    b = block_average(np.full(100, 2.5))
    assert b.mean == 2.5 and b.stderr == 0.0 and b.converged
    # far too short for its correlation time: flagged, and the error is a lower bound
    rng = np.random.default_rng(5)
    b = block_average(ar1(rng, 256, 0.995))
    assert not b.converged
    assert b.stderr < ar1_stderr(256, 0.995)


def test_mser_removes_transient():
    rng = np.random.default_rng(6)
    n, tau, amplitude = 20000, 500.0, 20.0
    cuts, kept, whole, stationary = [], [], [], []
    for _ in range(20):
        transient = amplitude * np.exp(-np.arange(n) / tau)
        x = ar1(rng, n, 0.9) + transient
        d = mser_truncation(x)
        cuts.append(d)
        kept.append(np.mean(x[d:]))
        whole.append(np.mean(x))
        stationary.append(mser_truncation(ar1(rng, n, 0.9)))
    cuts = np.asarray(cuts)
    # the cut lies past the decay time and well inside the series
    assert np.all(cuts >= tau) and np.all(cuts <= 5 * tau)
    # the transient's bias on the mean (amplitude tau / n = 0.5) drops at least 4-fold
    assert abs(np.mean(kept)) < 0.25 * np.mean(whole)
    # a stationary series loses little
    assert np.median(stationary) <= 0.05 * n


def test_steady_state_average():
    rng = np.random.default_rng(7)
    x = 3.0 + ar1(rng, 8192, 0.5) + 50 * np.exp(-np.arange(8192) / 100)
    start, b = steady_state_average(x)
    assert 100 <= start <= 1000
    assert abs(b.mean - 3.0) < 4 * b.stderr


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: block_average(np.zeros((4, 4))), "1-D"),
        (lambda: block_average(np.zeros(10)), "at least 16"),
        (lambda: block_average(np.r_[np.zeros(20), np.nan]), "finite"),
        (lambda: block_average(np.zeros(100), min_blocks=1), "min_blocks"),
        (lambda: mser_truncation(np.zeros(100), batch=0), "batch"),
        (lambda: mser_truncation(np.zeros(100), max_fraction=1.0), "max_fraction"),
        (lambda: mser_truncation(np.zeros(10)), "at least 20"),
    ],
)
def test_bad_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()
