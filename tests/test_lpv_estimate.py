"""The large route of lpv reports the error estimate of its modal pre-truncation (issue 16 item 1).

Model: the finite-element arm with 25 elements per link, n = 102 coordinates, the smallest above
``LARGE_N = 100`` where the local bases keep only the lowest modes.
"""

import json

import numpy as np
import pytest
import scipy.linalg as sla

from flexred.errors import BoundViolationError
from flexred.reduction.parametric import AngleBox, build_parametric
from flexred.reduction.parametric.build import model_for_box
from flexred.reduction.parametric.local import LARGE_N, local_basis_large

BOX = AngleBox.from_degrees({"theta2": (0.0, 180.0, 2)})
THETA = np.array([0.7])
SHIFT = 0.2


@pytest.fixture(scope="module")
def fe_arm():
    model = model_for_box("fe_arm", BOX, {"n_elements": 25})
    assert model.n == 102 > LARGE_N
    return model


def _measured_dropped(model, n_modes, band, points=60):
    """``max ||G - G_k||`` on ``a + jω``, ``0 <= ω <= band``: dense solves and the dense eigh of all modes."""
    M, K, _ = (x[0] for x in model.evaluate(THETA[None]))
    C, B = model.C_at(THETA[None])[0], model.B
    w2, Phi = sla.eigh((K + K.T) / 2, (M + M.T) / 2)
    w2[:2] = 0.0
    Phi = Phi[:, :n_modes]
    worst = 0.0
    for s in SHIFT + 1j * np.linspace(0.0, band, points):
        G = C @ np.linalg.solve(s * s * M + K, B)
        Gk = (C @ Phi) @ ((Phi.T @ B) / (s * s + w2[:n_modes, None]))
        worst = max(worst, float(np.linalg.norm(G - Gk, 2)))
    return worst


def test_large_local_basis_carries_a_bound_that_holds_and_shrinks(fe_arm):
    """The dropped modes' bound is above an independent measurement in its band and falls as modes are added."""
    dropped = {}
    for n_flexible in (20, 40):
        est = local_basis_large(fe_arm, THETA, 4, SHIFT, 2, n_modes=n_flexible).error_estimate
        assert est.n_modes == 2 + n_flexible and est.estimate.is_bound
        assert 0 < est.estimate.band < np.inf and est.estimate.truncation > 0
        measured = _measured_dropped(fe_arm, est.n_modes, est.estimate.band)
        assert measured <= est.estimate.dropped, (n_flexible, measured, est.estimate.dropped)
        assert measured > 0.1 * est.estimate.dropped  # the bound is not vacuous (measured 0.79x, 0.79x)
        assert est.measured_dropped == pytest.approx(measured, rel=0.05)  # the module's own check agrees
        dropped[n_flexible] = est.estimate.dropped
    assert dropped[40] < 0.5 * dropped[20]  # measured 2.2e-4 vs 4.7e-4


def test_a_measurement_above_the_bound_raises(fe_arm, monkeypatch):
    """A measured error above a proven bound is a defect: it raises, it is not reported as fine."""
    import flexred.reduction.reductors.large as large

    original = large.dropped_modes_bound

    def too_small(*args, **kwargs):
        from dataclasses import replace

        return replace(original(*args, **kwargs), dropped=1e-12)

    monkeypatch.setattr(large, "dropped_modes_bound", too_small)
    with pytest.raises(BoundViolationError, match="exceeds its proven bound"):
        local_basis_large(fe_arm, THETA, 4, SHIFT, 2, n_modes=20)


def test_modes_above_the_residual_tolerance_make_it_an_estimate(fe_arm, monkeypatch):
    """The bound assumes exact modes: pairs above the nominal residual turn is_bound off (measured 7e-10 here)."""
    import flexred.reduction.reductors.large_modes as large_modes

    monkeypatch.setattr(large_modes, "RESIDUAL_RTOL", 1e-12)
    est = local_basis_large(fe_arm, THETA, 4, SHIFT, 2, n_modes=20).error_estimate.estimate
    assert not est.is_bound and "not a bound: mode residuals up to" in est.note


def test_build_report_states_the_largest_estimate(fe_arm):
    built = build_parametric(fe_arm, BOX, order=8, n_check=2, n_validation=3, max_samples=1)
    est = built.report.summary()["error_estimate"]
    assert est["applies"] is True and est["dropped_is_bound"] is True and est["is_bound"] is False
    assert 0 < est["max_measured_relative_dropped"] <= est["max_relative_dropped"]
    assert est["max_relative_total"] >= est["max_relative_truncation"] > 0
    assert est["max_validation_error"] == pytest.approx(float(built.report.parametric.max()))
    json.dumps(est)


@pytest.mark.slow  # ~6 s: the CLI's greedy build uses its 32 check configurations
def test_cli_report_carries_the_estimate(tmp_path):
    """``flexred lpv`` on the large route: report.json has the estimate; on the dense route it says not applicable."""
    from flexred.reduction.cli import main

    base = ["lpv", "--order", "8", "--angle", "theta2=0:180:2", "--n-validation", "2", "--quiet"]
    out = tmp_path / "fe"
    assert main(base + ["--model", "fe_arm", "--elements", "25", "--out", str(out)]) == 0
    est = json.loads((out / "report.json").read_text())["error_estimate"]
    assert est["applies"] is True and est["dropped_is_bound"] is True
    assert est["max_measured_relative_dropped"] <= est["max_relative_dropped"]
    assert est["n_modes"] == 62  # 2 rigid + the default 60 flexible modes
