"""H∞ loop shaping (issue 17, item 4): the central controller, weights by signal, the certificate.

References, independent of the module's formula:
* γ_min of the double integrator 1/s² in closed form: X = Z = [[√2, 1], [1, √2]] solve the two
  Riccati equations, λ_max(XZ) = 3 + 2√2, γ_min = √(4 + 2√2) = 2.6131259... (b_opt = sin 22.5°
  is *not* it: b_opt = 1/γ_min = 0.38268... = sin 22.5°, the same number);
* the achieved margin b(G_s, K∞) >= 1/γ checked by a dense frequency grid of the four-block
  transfer function (numpy), not by the module's own H∞ norm call;
* the shaped plant against python-control's series connection, and the final controller
  K = W1 K∞ W2 against the frequency responses of its factors.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.reduction.loopshape import diagonal_weight, loop_shaping_design, roll_off, shaped_plant


def _response(sys, s):
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.size == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def _four_block_peak(P, K, omegas) -> float:
    p = P.noutputs
    peak = 0.0
    for w in omegas:
        Pw, Kw = _response(P, 1j * w), _response(K, 1j * w)
        S = np.linalg.inv(np.eye(p) - Pw @ Kw)  # positive feedback u = K y
        T = np.vstack([np.eye(p), Kw]) @ S @ np.hstack([np.eye(p), Pw])
        peak = max(peak, np.linalg.svd(T, compute_uv=False)[0])
    return peak


def test_double_integrator_gamma_min_closed_form():
    design = loop_shaping_design(control.tf([1.0], [1.0, 0.0, 0.0]), gamma_factor=1.05)
    np.testing.assert_allclose(design.gamma_min, np.sqrt(4.0 + 2.0 * np.sqrt(2.0)), rtol=1e-10)
    np.testing.assert_allclose(design.optimal_margin, np.sin(np.pi / 8), rtol=1e-10)
    assert design.margin >= 1.0 / design.gamma * (1 - 1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("feedthrough", [False, True])
def test_the_central_controller_reaches_1_over_gamma_on_a_frequency_grid(seed, feedthrough):
    """Random unstable MIMO plants, with and without D: the closed loop is internally stable
    (closed-loop poles computed here) and 1/peak of the four-block response >= 1/γ."""
    rng = np.random.default_rng(seed)
    n, m, p = 5, 2, 3
    A, B, C = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    P = control.ss(A, B, C, D)
    design = loop_shaping_design(P, gamma_factor=1.2)
    K = design.controller
    # internal stability of u = K y, y = P u (static loop I - D D_K invertible)
    E = np.linalg.inv(np.eye(p) - D @ K.D)
    Acl = np.block([[A + B @ K.D @ E @ C, B @ (np.eye(m) + K.D @ E @ D) @ K.C], [K.B @ E @ C, K.A + K.B @ E @ D @ K.C]])
    assert np.linalg.eigvals(Acl).real.max() < 0
    omegas = np.concatenate([np.geomspace(1e-3, 1e3, 2001), [0.0]])
    b_grid = 1.0 / _four_block_peak(P, K, omegas)
    assert b_grid >= 1.0 / design.gamma * (1 - 1e-9)
    assert b_grid <= design.optimal_margin * (1 + 1e-9)  # nothing beats b_opt
    np.testing.assert_allclose(design.margin, b_grid, rtol=1e-3)  # the grid misses the exact peak by little


def test_weights_by_signal_shape_the_plant_and_the_controller():
    G = control.ss(
        [[0.0, 1.0], [0.0, 0.0]],
        [[0.0, 0.0], [1.0, 0.5]],
        [[1.0, 0.0], [0.0, 1.0]],
        np.zeros((2, 2)),
        inputs=["tau1", "tau2"],
        outputs=["q1", "tip"],
    )
    W1 = {"tau1": roll_off(10.0), "tau2": roll_off(5.0, order=1)}
    W2 = {"tip": 2.0}
    Gs = shaped_plant(G, W1, W2)
    assert Gs.input_labels == ["tau1", "tau2"] and Gs.output_labels == ["q1", "tip"] and Gs.nstates == 2 + 3
    design = loop_shaping_design(G, W1=W1, W2=W2)
    w1, w2 = diagonal_weight(W1, ["tau1", "tau2"], "W1"), diagonal_weight(W2, ["q1", "tip"], "W2")
    for w in (0.3, 3.0, 30.0):
        s = 1j * w
        np.testing.assert_allclose(_response(Gs, s), _response(w2, s) @ _response(G, s) @ _response(w1, s), rtol=1e-10)
        np.testing.assert_allclose(
            _response(design.controller, s),
            _response(w1, s) @ _response(design.shaped_controller, s) @ _response(w2, s),
            rtol=1e-8,
        )
    np.testing.assert_allclose(_response(w1, 0.0), np.eye(2), atol=1e-12)  # unit DC gain roll-offs
    assert design.controller.input_labels == ["q1", "tip"] and design.controller.output_labels == ["tau1", "tau2"]


def test_bad_input_is_named():
    G = control.tf([1.0], [1.0, 0.0, 0.0])
    with pytest.raises(FlexredValueError, match="gamma_factor must be a finite number > 1, got gamma_factor=1.0"):
        loop_shaping_design(G, gamma_factor=1.0)
    with pytest.raises(FlexredValueError, match=r"W1 names signals \['torque'\] .* allowed: \['u\[0\]'\]"):
        loop_shaping_design(G, W1={"torque": 2.0})
    with pytest.raises(FlexredValueError, match=r"W1\['u\[0\]'\] must be stable"):
        loop_shaping_design(G, W1={"u[0]": control.tf([1.0], [1.0, -1.0])})
    with pytest.raises(DimensionError, match="must be a SISO weight"):
        loop_shaping_design(G, W1={"u[0]": control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))})
    with pytest.raises(FlexredTypeError, match="W2 must be a mapping"):
        loop_shaping_design(G, W2=[1.0])
    with pytest.raises(FlexredValueError, match="bandwidth must be a finite number > 0"):
        roll_off(0.0)
    # an ill-posed weight: its zero at s = 0 cancels the rigid-body pole, nothing controls it
    from flexred.models.errors import StabilityError

    with pytest.raises(StabilityError, match=r"shaped plant: .*\(A, B\) is not stabilizable"):
        loop_shaping_design(G, W1={"u[0]": control.tf([1.0, 0.0], [1.0, 1.0])})


def test_certified_without_a_servo_on_the_damped_radial_arm():
    """Issue 17, item 5, at one configuration (θ = (0, 60, 90) deg, 1 % modal damping, no servo):
    the 6 + 4-state NCF truncation of the shaped plant (second-order roll-off at 10 rad/s per
    torque) carries a controller with b(G_s,r, K∞) > δν(G_s, G_s,r), so it stabilizes the full
    8 + 4-state shaped plant; measured b = 0.341, δν = 0.071 (ncf bound 0.118)."""
    from flexred import codegen
    from flexred.reduction.reductors.methods import METHODS
    from flexred.reduction.robust_certificate import certify_configuration
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    generated = codegen.load("radial")
    full = generated.second_order(theta_rad=np.radians([0.0, 60.0, 90.0]), params=DEFAULT_NORMALIZED)
    G = full.with_modal_damping(0.01).to_statespace()
    W1 = {u: roll_off(10.0) for u in G.input_labels}
    Gs = shaped_plant(G, W1)
    reduction = METHODS["ncf_bt"](Gs, Gs.nstates - 2, 0.0)
    design = loop_shaping_design(reduction.reduced, gamma_factor=1.1)
    certificate = certify_configuration(Gs, reduction.reduced, design.shaped_controller)
    assert certificate.certified, certificate.reason
    assert certificate.nu_gap <= reduction.gap_bound * (1 + 1e-6)
    assert design.margin > reduction.gap_bound  # certified by the a-priori bound alone
    # the loop on the full shaped plant, closed here: internally stable
    K = design.shaped_controller
    A, B, C = Gs.A, Gs.B, Gs.C
    Acl = np.block([[A + B @ K.D @ C, B @ K.C], [K.B @ C, K.A]])
    assert np.linalg.eigvals(Acl).real.max() < 0
