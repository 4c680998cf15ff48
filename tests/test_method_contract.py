"""What every registered reduction method promises its caller (issue 8, item 7).

* no feedthrough added to a strictly proper plant unless asked for (``dc_correction=False`` by
  default: an LQG loop designed on a model with the DC correction's ``D != 0`` was unstable on
  the full plant);
* the full model's input and output names, and reduced state names that say what the states are;
* the same reduced model from a :class:`SecondOrderModel` and from its ``to_statespace()``;
* the projection (``V``, ``W`` with ``Wᵀ V = I``) on every result, in the full model's states;
* order errors that list the allowed orders.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.second_order import SecondOrderModel
from flexred.reduction.reductors.methods import METHODS
from flexred.reduction.result import Projection

from _structure_models import random_model  # noqa: E402  (tests/ is on sys.path under pytest)

#: the methods of this contract (the registry may hold more, registered by other modules)
CORE_METHODS = ("rigid_modal", "rigid_shifted_bt", "shifted_bt", "structure_bt", "structure_bt_free", "ncf_bt")
SECOND_ORDER = ("rigid_modal", "structure_bt", "structure_bt_free")
DC_METHODS = ("rigid_modal", "structure_bt", "rigid_shifted_bt")


def _named_model(seed: int = 3, n_rigid: int = 1) -> SecondOrderModel:
    base = random_model(seed, n=5, n_rigid=n_rigid, m=2, p=3)
    return SecondOrderModel(
        M=base.M,
        K=base.K,
        B=base.B,
        C=base.C,
        coordinates=("th1", "w1", "w2", "w3", "w4"),
        inputs=("tau1", "tau2"),
        outputs=("th1", "tip", "w2"),
    )


def _order(method: str, model) -> int:
    return 6 if method in SECOND_ORDER else 5


@pytest.mark.parametrize("method", DC_METHODS)
def test_no_feedthrough_by_default_and_dc_correction_on_request(method):
    model = _named_model()
    order = _order(method, model)
    plain = METHODS[method](model, order, 0.2)
    assert np.all(np.asarray(plain.reduced.D) == 0.0), "a strictly proper plant stays strictly proper"
    corrected = METHODS[method](model, order, 0.2, dc_correction=True)
    assert np.abs(np.asarray(corrected.reduced.D)).max() > 1e-6
    # with the correction the flexible DC gain is exact: G_r(s) - G(s) -> 0 as s -> 0 (rigid parts cancel)
    s = 1e-4j
    full = model.to_statespace()
    np.testing.assert_allclose(corrected.reduced(s), full(s), rtol=1e-5)


@pytest.mark.parametrize("method", CORE_METHODS)
def test_signal_names_kept_and_state_names_say_what_they_are(method):
    model = _named_model()
    result = METHODS[method](model, _order(method, model), 0.2)
    assert result.reduced.input_labels == ["tau1", "tau2"]
    assert result.reduced.output_labels == ["th1", "tip", "w2"]
    states = list(result.reduced.state_labels)
    assert not any(name.startswith("x[") for name in states), states
    if method in SECOND_ORDER:
        assert states[:4] == ["q_r[0]", "v_r[0]", "q_r[1]", "v_r[1]"]
    elif method in ("shifted_bt", "ncf_bt"):  # balanced coordinates (of the shifted system, of the factor)
        assert states == [f"xb[{i}]" for i in range(5)]
    else:  # rigid modes, then balanced states of the flexible part
        assert states == ["q_r[0]", "v_r[0]", "xb[0]", "xb[1]", "xb[2]"]
    # the same names from a state-space input (its labels)
    again = METHODS[method](model.to_statespace(), _order(method, model), 0.2)
    assert again.reduced.input_labels == ["tau1", "tau2"] and list(again.reduced.state_labels) == states


@pytest.mark.parametrize("method", CORE_METHODS)
@pytest.mark.parametrize("dc_correction", [False, True])
def test_second_order_model_and_its_statespace_give_the_same_reduced_model(method, dc_correction):
    if dc_correction and method not in DC_METHODS:
        pytest.skip("method has no DC correction")
    options = {"dc_correction": True} if dc_correction else {}
    for seed, n_rigid in ((11, 2), (12, 0), (13, 1)):
        model = random_model(seed, n=5, n_rigid=n_rigid, m=2, p=2)
        order = _order(method, model) if n_rigid < 2 or method == "structure_bt_free" else 6
        a = METHODS[method](model, order, 0.3, **options).reduced
        b = METHODS[method](model.to_statespace(), order, 0.3, **options).reduced
        scale = max(np.abs(a(1j)).max(), 1.0)
        for s in (0.05j, 0.7j, 2.3j, 0.4 + 1.1j):
            np.testing.assert_allclose(a(s), b(s), rtol=0, atol=1e-9 * scale)
        # the same realization, not only the same transfer function
        for name in ("A", "B", "C", "D"):
            x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-7 * max(np.abs(x).max(), 1.0), err_msg=f"{method} {name}")


@pytest.mark.parametrize("method", CORE_METHODS)
@pytest.mark.parametrize("as_statespace", [False, True])
def test_projection_on_every_result_reproduces_the_reduced_model(method, as_statespace):
    model = _named_model(seed=4)
    full = model.to_statespace()
    result = METHODS[method](full if as_statespace else model, _order(method, model), 0.2)
    projection = result.projection
    assert isinstance(projection, Projection)
    V, W = projection.V, projection.W
    r = result.order
    assert V.shape == (10, r) and W.shape == (10, r)
    assert projection.full_states == tuple(full.state_labels)
    assert projection.reduced_states == tuple(result.reduced.state_labels)
    np.testing.assert_allclose(W.T @ V, np.eye(r), atol=1e-9)
    A, B, C = (np.asarray(getattr(full, name)) for name in ("A", "B", "C"))
    red = result.reduced
    scale = np.abs(red.A).max()
    np.testing.assert_allclose(W.T @ A @ V, red.A, atol=1e-8 * scale)
    np.testing.assert_allclose(W.T @ B, red.B, atol=1e-8 * max(np.abs(red.B).max(), 1.0))
    np.testing.assert_allclose(C @ V, red.C, atol=1e-8 * max(np.abs(red.C).max(), 1.0))
    assert not V.flags.writeable and not W.flags.writeable


def test_order_error_lists_the_allowed_orders():
    model = random_model(9, n=4, n_rigid=2)  # 8 states, 2 rigid modes: structure_bt allows 4 and 6
    with pytest.raises(FlexredValueError) as info:
        METHODS["structure_bt"](model, 5, 0.1)
    assert "allowed: 4, 6)" in str(info.value), str(info.value)
    with pytest.raises(FlexredValueError) as info:
        METHODS["rigid_modal"](model, 2, 0.1)
    assert "allowed: 4, 6" in str(info.value), str(info.value)
    with pytest.raises(FlexredValueError) as info:
        METHODS["structure_bt_free"](model, 3, 0.1)
    assert "allowed: 2, 4, 6" in str(info.value), str(info.value)


IMPROPER = [
    control.tf([1.0, 0.0, 0.0], [1.0, 1.0]),  # s² / (s + 1)
    control.tf([[[1.0], [1.0, 2.0, 0.0]]], [[[1.0, 0.0, 4.0], [1.0, 3.0]]]),  # one improper entry
]


@pytest.mark.parametrize("method", CORE_METHODS)
@pytest.mark.parametrize("sys", IMPROPER)
def test_improper_transfer_function_is_refused_clearly(method, sys):
    with pytest.raises(FlexredValueError, match="improper"):
        METHODS[method](sys, 2, 0.2)


@pytest.mark.parametrize("method", CORE_METHODS)
@pytest.mark.parametrize("sys", ["plant", 3.0, None, {"A": 1}, np.eye(2)])
def test_non_lti_object_is_refused_clearly(method, sys):
    with pytest.raises(FlexredTypeError, match="sys"):
        METHODS[method](sys, 2, 0.2)


@pytest.mark.parametrize("method", CORE_METHODS)
def test_projection_survives_pickling(method):
    import pickle

    model = _named_model(seed=5)
    result = METHODS[method](model, _order(method, model), 0.2)
    clone = pickle.loads(pickle.dumps(result))
    np.testing.assert_array_equal(clone.projection.V, result.projection.V)
    np.testing.assert_array_equal(clone.projection.W, result.projection.W)
    assert clone.projection.full_states == result.projection.full_states
    assert clone.reduced.state_labels == result.reduced.state_labels
    assert not clone.projection.V.flags.writeable


@pytest.mark.parametrize("method", CORE_METHODS)
def test_projection_of_a_transfer_function_and_of_example1(method):
    """Inputs with no second-order coordinates: a transfer function, Example 1's 10th-order model (D = 1)."""
    from flexred.models.one_link import report_tenth_order_model

    G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([1.0], [1.0, 0.0, 4.0]) + control.tf([0.1], [1.0, 0.0, 100.0])
    for sys, order in ((G, 4), (report_tenth_order_model("printed").to_statespace(), 6)):
        full = control.ss(sys) if isinstance(sys, control.TransferFunction) else sys
        result = METHODS[method](sys, order - (method in ("shifted_bt", "ncf_bt")), 0.2)
        V, W = result.projection.V, result.projection.W
        red = result.reduced
        np.testing.assert_allclose(W.T @ V, np.eye(red.nstates), atol=1e-8)
        np.testing.assert_allclose(W.T @ np.asarray(full.A) @ V, red.A, atol=1e-8 * np.abs(red.A).max())
        np.testing.assert_allclose(np.asarray(full.C) @ V, red.C, atol=1e-8 * np.abs(red.C).max())


@pytest.mark.parametrize("method", ["rigid_modal", "rigid_shifted_bt", "structure_bt", "structure_bt_free"])
def test_modes_without_input_output_effect_do_not_take_away_orders(method):
    """A second-order model with a mode that is neither excited nor seen (the coupled model at θ2 = 90°
    has two): its canonical form drops the mode, and the minimal order stays allowed (the reduced
    model is then exact), from the model and from its state space alike."""
    rng = np.random.default_rng(21)
    B = rng.standard_normal((4, 2))
    C = rng.standard_normal((2, 4))
    B[3], C[:, 3] = 0.0, 0.0  # mode 4 (ω² = 9) has no input-output effect
    model = SecondOrderModel(np.eye(4), np.diag([0.0, 1.0, 4.0, 9.0]), B, C)
    for sys in (model, model.to_statespace()):
        result = METHODS[method](sys, 6, 0.2)
        full = model.to_statespace()
        for s in (0.3j, 1.5j, 2.5j):
            np.testing.assert_allclose(result.reduced(s), full(s), rtol=1e-9)
        with pytest.raises(FlexredValueError, match="exceeds the minimal order 6"):
            METHODS[method](sys, 7, 0.2)


def test_mass_scaling_is_the_galerkin_projection_in_q_and_needs_a_second_order_model():
    from flexred.reduction.reductors.structure import structure_preserving_second_order

    model = random_model(14, n=5, n_rigid=1)
    mass = structure_preserving_second_order(model, 6, 0.2, modal_scaling="mass")
    np.testing.assert_allclose(mass.W, mass.V, atol=1e-14)  # one-sided in q
    np.testing.assert_allclose(mass.M, mass.V.T @ np.asarray(model.M) @ mass.V, atol=1e-10)
    balanced = structure_preserving_second_order(model, 6, 0.2)
    assert np.abs(mass.result.reduced(1j) - balanced.result.reduced(1j)).max() > 1e-8  # a different projection
    with pytest.raises(FlexredValueError, match="modal_scaling='mass' needs a second-order model"):
        structure_preserving_second_order(model.to_statespace(), 6, 0.2, modal_scaling="mass")
    with pytest.raises(FlexredValueError, match="modal_scaling must be"):
        structure_preserving_second_order(model, 6, 0.2, modal_scaling="unit")
