"""The quick mode of studies/sde_convergence.py: the thermal schemes converge on the rod
at the orders they claim (strong 1/2 to 1 in the measured range, weak 1)."""

import numpy as np
import pytest

from .helpers import load_study


study = load_study("sde_convergence")


# The linearly implicit scheme compiles its 20-JVP Jacobian once per step size (about two
# minutes on two cores), the explicit scheme's study takes about one: both run with the
# slow tests (the default run checks the order of convergence in test_convergence.py).
_SLOW = {"LinearlyImplicitEulerMaruyama", "GeometricEulerMaruyama"}


@pytest.mark.parametrize(
    "scheme",
    [pytest.param(s, marks=pytest.mark.slow) if s in _SLOW else s for s in study.default_schemes()],
)
def test_sde_convergence_quick(tmp_path, scheme):
    result = study.run(quick=True, out=str(tmp_path), schemes=[scheme])["schemes"][scheme]
    assert (tmp_path / "sde_convergence.png").exists()
    # Strong order. On dt = 2^-7 ... 2^-10 tau0 the error is a sqrt(dt) + b dt: a from the
    # multiplicative, non-commuting position noise sqrt(2) chol(mu_eff(r)) (asymptotic
    # order 1/2), b from the drift of the stiff modes (lambda dt up to 0.9 at the
    # coarsest step), so the fitted slope lies between 1/2 and 1 (0.71 [0.62, 0.80] for
    # the positions with GeometricEulerMaruyama, 0.75 [0.69, 0.82] with the linearly
    # implicit scheme; 24 paths). The band adds about 1.5 bootstrap half-widths (~0.09)
    # on either side of [0.5, 1]; a scheme that stopped converging (slope ~0) or whose
    # noise no longer followed the path (errors that do not shrink) fails.
    for part in ("positions", "twists", "state"):
        entry = result["strong"][part]
        order = entry["order"]
        assert 0.35 < order["slope"] < 1.15, (part, order)
        lo, hi = order["ci95"]
        assert lo < 1.0 and hi > 0.5, (part, order)  # the interval meets [1/2, 1]
        assert np.all(np.diff(entry["errors"]) < 0), (part, entry["errors"])
    # Weak order, on the mean elastic energy (the bias of the stiff modes' temperature):
    # measured 1.10 [0.99, 1.23] and 1.06 [0.93, 1.23]. The bias is resolved (5 to 10
    # standard errors of the common-random-number difference at every step; we ask for
    # 3), so the slope means something; > 0.7 leaves 2-3 half-widths below order 1.
    energy = result["weak"]["elastic_energy"]
    assert np.all(np.abs(energy["bias"]) > 3 * np.asarray(energy["standard_error"]))
    assert energy["order"]["slope"] > 0.7, energy["order"]
    assert energy["order"]["ci95"][0] > 0.5, energy["order"]
