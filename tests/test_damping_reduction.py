"""Every reduction method on damped models and velocity / acceleration outputs (issue 9 item 4).

Invariants, each with its tolerance:
* the damped code with ``D = 0`` is the undamped code (same transfer function, 1e-9);
* rigid modes exact: with the DC correction the error ``G - G_r`` vanishes at ``s -> 0`` while
  ``G`` grows like ``1/s²`` (position) or ``1/s`` (velocity);
* the structure-preserving reductions are stable (poles in the closed left half plane, open for
  the flexible part when its damping is definite) with ``M_r = I``, ``D_r >= 0``, ``K_r >= 0``;
* modal truncation of modally damped models keeps poles of the full model (1e-9);
* the horizon certificate is never below the sampled step and impulse errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.errors import FlexredValueError
from flexred.models.second_order import SecondOrderModel
from flexred.reduction.certificate import horizon_certificate
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.algorithms.metrics import impulse_error, step_error
from flexred.reduction.reductors.structure import (
    rigid_modal_truncation,
    rigid_shifted_balanced_truncation,
    structure_preserving_second_order,
)
from flexred.reduction.reductors.structure_damped import (
    GRAMIAN_VARIANTS,
    damped_rigid_modal_truncation,
    damped_rigid_shifted_balanced_truncation,
    damped_structure_preserving_second_order,
)
from _structure_models import random_model  # tests/ is on sys.path under pytest

SHIFT = 0.1
#: the methods of issues 4 and 9 (an explicit list: other modules register more methods when
#: they are imported, so METHODS depends on what ran before)
METHOD_NAMES = ("rigid_modal", "rigid_shifted_bt", "shifted_bt", "structure_bt", "structure_bt_free")
SAMPLES = (0.3j, 1.1j, 0.5 + 2.0j, 4.0j)


def tf(sys, s):
    return np.asarray(sys(s)).reshape(sys.noutputs, sys.ninputs)


def with_sensors(model: SecondOrderModel, seed: int = 0) -> SecondOrderModel:
    rng = np.random.default_rng(seed + 100)
    n = model.n
    return model.with_outputs(
        C_velocity=rng.standard_normal((2, n)),
        C_acceleration=rng.standard_normal((1, n)),
        outputs=("y1", "y2", "y3", "v1", "v2", "a1"),
    )


def deflection_damping(model: SecondOrderModel, seed: int = 0) -> np.ndarray:
    """Non-proportional damping that leaves the rigid modes uncoupled (Φ_rᵀ D = 0)."""
    rng = np.random.default_rng(seed + 7)
    r = model.n_rigid
    Phi_f = model.mode_shapes()[:, r:]
    G = rng.standard_normal((model.n - r, model.n - r))
    G = 0.05 * G @ G.T + 0.01 * np.eye(model.n - r)
    MPhi = model.M @ Phi_f
    D = MPhi @ G @ MPhi.T
    return (D + D.T) / 2


def damped_models():
    base = random_model(3, n=7, n_rigid=1)
    return {
        "rayleigh": base.with_rayleigh_damping(0.02, 0.004),
        "modal": base.with_modal_damping(np.linspace(0.01, 0.1, base.n - 1)),
        "deflection": base.with_damping(deflection_damping(base)),
        "modal+sensors": with_sensors(base.with_modal_damping(0.03)),
    }


MODELS = damped_models()


@pytest.mark.parametrize(
    "damped,undamped",
    [
        (damped_rigid_modal_truncation, rigid_modal_truncation),
        (damped_rigid_shifted_balanced_truncation, rigid_shifted_balanced_truncation),
        (
            lambda *a: damped_structure_preserving_second_order(*a).result,
            lambda *a: structure_preserving_second_order(*a, modal_scaling="mass").result,
        ),  # M-orthonormal Galerkin, as the damped code
    ],
)
def test_damped_code_without_damping_is_the_undamped_code(damped, undamped):
    # (structure_bt is not in this list: the undamped form balances in per-mode rescaled modal
    # coordinates and projects Petrov-Galerkin; the damped form projects Galerkin in M-orthonormal
    # coordinates, which keeps D_r >= 0 for every damping matrix. See the next test.)
    model = random_model(5, n=6, n_rigid=1)
    a, b = damped(model, 6, SHIFT).reduced, undamped(model, 6, SHIFT).reduced
    for s in SAMPLES:
        np.testing.assert_allclose(tf(a, s), tf(b, s), rtol=1e-9, atol=1e-12 * np.abs(tf(b, s)).max())


def test_damped_structure_bt_without_damping_is_close_to_the_undamped_one():
    model = random_model(5, n=6, n_rigid=1)
    a = damped_structure_preserving_second_order(model, 6, SHIFT).result.reduced
    b = structure_preserving_second_order(model, 6, SHIFT).result.reduced
    full = model.to_statespace()
    for s in SAMPLES:
        # the two projections differ by less than either one's error
        difference = np.abs(tf(a, s) - tf(b, s)).max()
        assert difference <= 2.0 * max(np.abs(tf(full, s) - tf(x, s)).max() for x in (a, b))
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(a.A).real)), 0.0, atol=1e-12)  # undamped: on the axis


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("method", METHOD_NAMES)
def test_every_method_reduces_damped_models(name, method):
    model = MODELS[name]
    full = model.to_statespace()
    order = 8 if method != "shifted_bt" else 9
    result = get_method(method)(model, order, SHIFT)
    reduced = result.reduced
    assert reduced.nstates == order and reduced.noutputs == model.n_outputs
    if method in ("structure_bt", "structure_bt_free", "rigid_modal"):
        assert np.linalg.eigvals(reduced.A).real.max() <= 1e-9  # Galerkin projections: stable
    if method in ("rigid_modal", "rigid_shifted_bt", "structure_bt"):
        # rigid modes exact: G grows like 1/s² or 1/s at s -> 0, the error stays bounded
        p = model.C.shape[0]
        s = 1e-4j
        G, E = tf(full, s), tf(full, s) - tf(reduced, s)
        assert np.abs(G[:p]).max() > 1e3  # 1/s² or, with alpha M damping, 1/(alpha s)
        assert np.abs(E[:p]).max() <= 1e-6 * np.abs(G[:p]).max()  # the rigid 1/s² (or 1/(alpha s)) part is exact
        assert np.abs(E).max() <= 1e-3 * np.abs(G).max()
    # a reduction, not junk: keeping more modes gives a smaller error on the line Re s = shift
    grid = SHIFT + 1j * np.linspace(0.0, 8.0, 41)
    larger = get_method(method)(model, order + 4, SHIFT).reduced
    error = max(np.abs(tf(full, s) - tf(reduced, s)).max() for s in grid)
    assert max(np.abs(tf(full, s) - tf(larger, s)).max() for s in grid) < error


@pytest.mark.parametrize("gramians", GRAMIAN_VARIANTS)
@pytest.mark.parametrize("name", ["modal", "deflection", "modal+sensors"])
def test_second_order_bt_is_stable_with_definite_reduced_matrices(name, gramians):
    model = MODELS[name]
    out = damped_structure_preserving_second_order(model, 8, SHIFT, gramians=gramians)
    k = out.M.shape[0]
    np.testing.assert_array_equal(out.M, np.eye(k))
    assert np.linalg.eigvalsh(out.D).min() >= -1e-12 * np.abs(out.D).max()
    assert np.linalg.eigvalsh(out.K).min() >= -1e-12 * np.abs(out.K).max()
    np.testing.assert_array_equal(out.K[:1], 0.0)
    poles = np.linalg.eigvals(out.result.reduced.A)
    flexible = poles[np.abs(poles) > 1e-8]
    assert flexible.size == 2 * k - 2 and flexible.real.max() < 0  # flexible damping definite here
    assert np.count_nonzero(np.abs(poles) <= 1e-8) == 2  # the rigid double pole at 0
    assert out.gramians == gramians


def test_errors_decrease_with_order_for_every_gramian_variant():
    model = MODELS["modal+sensors"]
    full = model.to_statespace()
    for gramians in GRAMIAN_VARIANTS:
        errors = []
        for order in (4, 8, 12):
            reduced = damped_structure_preserving_second_order(model, order, SHIFT, gramians=gramians).result.reduced
            grid = SHIFT + 1j * np.linspace(0.0, 8.0, 81)
            errors.append(max(np.abs(tf(full, s) - tf(reduced, s)).max() for s in grid))
        assert errors[2] < errors[0], (gramians, errors)


def test_modal_truncation_of_modal_damping_keeps_full_poles():
    model = MODELS["modal"]
    full_poles = np.linalg.eigvals(model.to_statespace().A)
    reduced_poles = np.linalg.eigvals(damped_rigid_modal_truncation(model, 8, SHIFT).reduced.A)
    for pole in reduced_poles[np.abs(reduced_poles) > 1e-6]:  # the rigid Jordan block: exact 0 vs O(sqrt(eps))
        assert np.abs(full_poles - pole).min() <= 1e-9 * max(1.0, abs(pole))


def test_rayleigh_alpha_damps_the_rigid_mode_and_it_stays_exact():
    model = MODELS["rayleigh"]  # alpha = 0.02: rigid poles 0 and -0.02
    for method in ("rigid_modal", "rigid_shifted_bt", "structure_bt"):
        poles = np.linalg.eigvals(get_method(method)(model, 6, SHIFT).reduced.A)
        assert np.abs(poles).min() <= 1e-12
        assert np.abs(poles + 0.02).min() <= 1e-10


def test_velocity_outputs_of_rigid_modes_are_accepted_by_every_method():
    base = random_model(8, n=6, n_rigid=2, m=2, p=2)
    model = base.with_outputs(C=np.zeros((0, base.n)), C_velocity=np.asarray(base.C), outputs=("v1", "v2"))
    full = model.to_statespace()
    for method in METHOD_NAMES:
        order = 8 if method != "shifted_bt" else 7
        reduced = get_method(method)(model, order, SHIFT).reduced
        s = 1e-4j
        if method in ("rigid_modal", "rigid_shifted_bt", "structure_bt"):  # the 1/s part exact
            assert np.abs(tf(full, s) - tf(reduced, s)).max() <= 1e-3 * np.abs(tf(full, s)).max()
        # every method names its outputs (the old "... or method == 'shifted_bt'" could not fail for it)
        assert reduced.noutputs == 2 and reduced.output_labels == ["v1", "v2"], (method, reduced.output_labels)


def test_coupled_damping_is_refused_by_the_rigid_methods_and_reduced_by_the_others():
    base = random_model(4, n=6, n_rigid=1)
    rng = np.random.default_rng(1)
    R = rng.standard_normal((6, 6))
    coupled = base.with_damping(0.01 * R @ R.T)  # a generic PSD damping couples the rigid mode
    for method in ("rigid_modal", "rigid_shifted_bt", "structure_bt"):
        with pytest.raises(FlexredValueError, match="couples the rigid-body modes"):
            get_method(method)(coupled, 6, SHIFT)
    for method in ("structure_bt_free", "shifted_bt"):
        reduced = get_method(method)(coupled, 6, SHIFT).reduced
        assert reduced.nstates == 6


def test_unknown_gramian_variant():
    with pytest.raises(FlexredValueError, match="gramians must be one of"):
        damped_structure_preserving_second_order(MODELS["modal"], 6, SHIFT, gramians="energy")


@pytest.mark.parametrize("method", ["rigid_modal", "structure_bt", "rigid_shifted_bt", "shifted_bt"])
def test_certificate_holds_on_damped_models_with_sensors(method):
    model = MODELS["modal+sensors"]
    order = 8 if method != "shifted_bt" else 9
    reduced = get_method(method)(model, order, SHIFT).reduced
    full = model.to_statespace()
    horizon = 20.0
    cert = horizon_certificate(full, reduced, horizon)
    step = step_error(full, reduced, horizon, n_samples=2001)
    impulse = impulse_error(full, reduced, horizon, n_samples=2001)
    assert np.all(step.channel_max_abs_error <= cert.step_bound + 1e-9 * max(step.full_peak, 1.0))
    assert np.all(impulse.channel_max_abs_error <= cert.impulse_bound + 1e-9 * max(impulse.full_peak, 1.0))
    assert np.isfinite(cert.step_bound).all()
