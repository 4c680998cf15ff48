"""Per-configuration ν-gap certificates (issue 17, item 3, at grid points) and what they promise.

The controllers are McFarlane-Glover central controllers (D = 0 formula, positive feedback) at
γ = 1.05 / b_opt designed on 6-state ncf_bt models of the report's radial model with 1 % modal
damping and outputs scaled by 0.01 (a constant output weight: the certificate is on that weighted
plant). Each certified claim is checked independently on the full model: the loop is internally
stable and b(G, K) >= sin(arcsin b(G_r, K) - arcsin δν(G, G_r)).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.errors import DimensionError
from flexred.reduction.algorithms.gap import stability_margin
from flexred.reduction.reductors.ncf import (
    ncf_balanced_truncation,
    normalized_coprime_factors,
    optimal_stability_margin,
)
from flexred.reduction.robust_certificate import certify_configuration, certify_grid

THETA3 = (30.0, 90.0, 150.0)


def _central_controller(P, gamma):
    f = normalized_coprime_factors(P)
    A, B, C, X, Z = f.A, f.B, f.C, f.X, f.Z
    L = (1 - gamma**2) * np.eye(A.shape[0]) + X @ Z
    gain = gamma**2 * np.linalg.solve(L.T, Z @ C.T)
    return (A - B @ B.T @ X + gain @ C, gain, B.T @ X, np.zeros((B.shape[1], C.shape[0])))


def _weighted(model, weight=0.01):
    ss = model.to_statespace()
    return (np.asarray(ss.A), np.asarray(ss.B), weight * np.asarray(ss.C), np.asarray(ss.D))


@pytest.fixture(scope="module")
def grid():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    radial = codegen.load("radial")
    undamped = [radial.second_order(np.radians([0.0, 0.0, t]), DEFAULT_NORMALIZED) for t in THETA3]
    models = [m.with_modal_damping(0.01) for m in undamped]
    full = [_weighted(m) for m in models]
    reduced = [ncf_balanced_truncation(P, 6).reduced for P in full]
    controllers = [_central_controller(r, 1.05 / optimal_stability_margin(r)) for r in reduced]
    return undamped, full, reduced, controllers


def test_grid_certificate_and_its_promise_on_the_full_model(grid):
    _, full, reduced, controllers = grid
    cert = certify_grid(full, reduced, controllers)
    assert cert.certified.all() and cert.certified_fraction == 1.0
    assert cert.min_stability_margin > cert.max_nu_gap
    for P, K, c in zip(full, controllers, cert.configurations):
        assert "certified by the nu-gap theorem" in c.reason
        actual = stability_margin(P, K)
        assert actual.internally_stable
        assert actual.value >= c.guaranteed_margin - 1e-9 > 0


def test_undamped_unweighted_low_order_is_not_certified_and_says_why(grid):
    """On the undamped arm without weights δν(G, G_r) at order 2 is 0.99: no certificate."""
    full = _weighted(grid[0][1], 1.0)
    reduced = ncf_balanced_truncation(full, 2).reduced
    K = _central_controller(reduced, 1.05 / optimal_stability_margin(reduced))
    c = certify_configuration(full, reduced, K)
    assert not c.certified and c.guaranteed_margin == 0.0
    assert c.nu_gap > 0.95 and "not certified" in c.reason


def test_controller_that_does_not_stabilize_the_reduced_model():
    import control

    c = certify_configuration(control.tf([1.0], [1.0, 0.0, 1.0]), control.tf([1.0], [1.0, 0.0]), np.array([[1.0]]))
    assert not c.certified and c.stability_margin == 0.0 and "does not stabilize the reduced model" in c.reason


def test_grid_bad_lengths(grid):
    _, full, reduced, controllers = grid
    with pytest.raises(DimensionError, match="one model per configuration"):
        certify_grid(full, reduced[:2], controllers)
    with pytest.raises(DimensionError, match="one per configuration"):
        certify_grid(full, reduced, controllers[:2])
    one = certify_grid(full, reduced, controllers[1])  # one controller (a tuple) for the whole grid
    assert one.stability_margin.shape == (3,)
