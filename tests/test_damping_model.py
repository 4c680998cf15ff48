"""SecondOrderModel with damping and velocity / acceleration outputs (issue 9 items 3 and 4).

References are independent of the first-order realization under test: transfer functions from a
direct solve of ``(s² M + s D + K) X = B`` at sample points, poles from the undamped modes in
closed form (a damped oscillator ``s² + 2ζω s + ω²``).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from flexred.errors import DimensionError, FlexredError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.second_order import SecondOrderModel, modal_damping, rayleigh_damping


def chain(n: int = 5, m: int = 2, seed: int = 0, rigid: bool = True) -> dict:
    """Spring-mass chain, free at both ends when ``rigid`` (one rigid-body mode)."""
    rng = np.random.default_rng(seed)
    masses = 1.0 + rng.random(n)
    springs = 10.0 * (1.0 + rng.random(n - 1))
    K = np.zeros((n, n))
    for i, k in enumerate(springs):
        K[np.ix_([i, i + 1], [i, i + 1])] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    if not rigid:
        K[0, 0] += 5.0
    return dict(M=np.diag(masses), K=K, B=rng.standard_normal((n, m)), C=rng.standard_normal((2, n)))


def direct(model_data, D, s, C, power):
    M, K, B = model_data["M"], model_data["K"], model_data["B"]
    return s**power * (C @ np.linalg.solve(s * s * M + s * D + K, B))


def sorted_poles(model):
    poles = np.linalg.eigvals(model.to_statespace().A)
    return poles[np.lexsort((poles.imag, poles.real))]


def test_rayleigh_poles_are_the_damped_oscillators():
    data = chain()
    alpha, beta = 0.05, 0.002
    model = SecondOrderModel(**data).with_rayleigh_damping(alpha, beta)
    np.testing.assert_array_equal(model.damping, alpha * data["M"] + beta * data["K"])
    omega = model.natural_frequencies()
    expected = [0.0, -alpha]  # rigid mode: s (s + alpha)
    for w in omega[1:]:
        zeta = alpha / (2 * w) + beta * w / 2
        expected += [complex(-zeta * w, sign * w * np.sqrt(1 - zeta**2)) for sign in (1, -1)]
    expected = np.array(expected)
    expected = expected[np.lexsort((expected.imag, expected.real))]
    np.testing.assert_allclose(sorted_poles(model), expected, atol=1e-9 * omega.max())
    np.testing.assert_allclose(model.modal_damping_ratios(), alpha / (2 * omega[1:]) + beta * omega[1:] / 2, rtol=1e-10)


def test_modal_damping_keeps_modes_decoupled_and_rigid_modes_undamped():
    data = chain(6)
    zeta = np.array([0.01, 0.02, 0.05, 0.1, 0.3])
    model = SecondOrderModel(**data).with_modal_damping(zeta)
    Phi, omega = model.mode_shapes(), model.natural_frequencies()
    np.testing.assert_allclose(
        Phi.T @ model.damping @ Phi, np.diag(np.r_[0.0, 2 * zeta * omega[1:]]), atol=1e-11 * omega.max()
    )
    np.testing.assert_allclose(model.damping @ Phi[:, 0], 0.0, atol=1e-12 * np.abs(model.damping).max())
    np.testing.assert_allclose(model.modal_damping_ratios(), zeta, rtol=1e-10)
    poles = sorted_poles(model)
    assert np.count_nonzero(np.abs(poles) < 1e-6) == 2  # the rigid double pole at 0 stays
    flexible = poles[np.abs(poles) >= 1e-6]
    np.testing.assert_allclose(np.sort(-flexible.real / np.abs(flexible)), np.sort(np.repeat(zeta, 2)), rtol=1e-8)
    np.testing.assert_array_equal(modal_damping(data["M"], data["K"], zeta), model.damping)
    scalar = SecondOrderModel(**data).with_modal_damping(0.02)
    np.testing.assert_allclose(scalar.modal_damping_ratios(), 0.02, rtol=1e-10)


@pytest.mark.parametrize("damped", [False, True])
def test_transfer_functions_of_every_output_kind(damped):
    data = chain(5)
    rng = np.random.default_rng(3)
    C_v, C_a = rng.standard_normal((2, 5)), rng.standard_normal((1, 5))
    D = rayleigh_damping(data["M"], data["K"], 0.02, 0.003) if damped else np.zeros((5, 5))
    model = SecondOrderModel(
        **data,
        damping=D if damped else None,
        C_velocity=C_v,
        C_acceleration=C_a,
        outputs=("x1", "x2", "v1", "v2", "a1"),
    )
    assert model.output_kinds == ("position",) * 2 + ("velocity",) * 2 + ("acceleration",)
    assert model.velocity_outputs == ("v1", "v2") and model.acceleration_outputs == ("a1",)
    assert model.n_outputs == 5 and model.is_damped is damped
    sys = model.to_statespace()
    assert sys.output_labels == ["x1", "x2", "v1", "v2", "a1"]
    for s in (0.3j, 2.0 + 1.0j, 7.0j):
        G = sys(s)
        np.testing.assert_allclose(G[:2], direct(data, D, s, data["C"], 0), rtol=1e-9)
        np.testing.assert_allclose(G[2:4], direct(data, D, s, C_v, 1), rtol=1e-9)
        np.testing.assert_allclose(G[4:], direct(data, D, s, C_a, 2), rtol=1e-9)
    # acceleration feedthrough: G_a(∞) = C_a M^-1 B
    np.testing.assert_allclose(np.asarray(sys.D)[4:], C_a @ np.linalg.solve(data["M"], data["B"]), rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(sys.D)[:4], 0.0)


def test_velocity_output_of_a_rigid_mode_is_an_integrator():
    model = SecondOrderModel(M=[[2.0]], K=[[0.0]], B=[[1.0]], C=np.zeros((0, 1)), C_velocity=[[1.0]], outputs=("v",))
    sys = model.to_statespace()
    for s in (0.5j, 1.0 + 2.0j):
        np.testing.assert_allclose(np.reshape(sys(s), -1)[0], 1.0 / (2.0 * s), rtol=1e-14)


def test_damped_model_arrays_read_only_and_pickle():
    data = chain(4)
    model = SecondOrderModel(**data, C_velocity=np.eye(4)[:1]).with_modal_damping(0.05)
    for key in ("damping", "C_velocity", "C_acceleration"):
        assert not getattr(model, key).flags.writeable
    clone = pickle.loads(pickle.dumps(model))
    for key in ("M", "K", "B", "C", "damping", "C_velocity", "C_acceleration"):
        np.testing.assert_array_equal(getattr(clone, key), getattr(model, key))
    assert clone.outputs == model.outputs and clone.output_kinds == model.output_kinds
    assert SecondOrderModel(**data).is_damped is False


def _bad(change):
    data = {**chain(3), **change}
    return lambda: SecondOrderModel(**data)


@pytest.mark.parametrize(
    "call,error,pattern",
    [
        (
            _bad(dict(damping=np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]]))),
            FlexredValueError,
            "damping must be symmetric",
        ),
        (
            _bad(dict(damping=np.diag([1.0, -0.5, 0.0]))),
            FlexredValueError,
            "damping must be positive semidefinite.*-0.5",
        ),
        (_bad(dict(damping=np.eye(2))), DimensionError, r"damping must have the shape of M, \(3, 3\)"),
        (_bad(dict(damping=np.diag([1.0, np.inf, 0.0]))), NonFiniteError, "damping must contain only finite"),
        (_bad(dict(C_velocity=np.ones((1, 2)))), DimensionError, r"C_velocity must have shape \(p, 3\)"),
        (_bad(dict(C_acceleration=np.ones(3))), DimensionError, "C_acceleration must be a two-dimensional"),
        (_bad(dict(C=np.zeros((0, 3)))), DimensionError, "at least one output"),
        (_bad(dict(C_velocity=np.ones((1, 3)), outputs=("a", "b"))), DimensionError, "outputs must have 3 entries"),
        (
            lambda: SecondOrderModel(**chain(3)).with_modal_damping(-0.01),
            FlexredValueError,
            r"zeta must be >= 0.*zeta\[0\]=-0.01",
        ),
        (lambda: SecondOrderModel(**chain(3)).with_modal_damping([0.1, 0.2, 0.3]), DimensionError, r"shape \(2,\)"),
        (
            lambda: SecondOrderModel(**chain(3)).with_modal_damping("0.1"),
            FlexredTypeError,
            "zeta must be a real number",
        ),
        (lambda: SecondOrderModel(**chain(3)).with_modal_damping([0.1, np.nan]), NonFiniteError, "zeta must be finite"),
        (
            lambda: SecondOrderModel(**chain(3)).with_rayleigh_damping(-1.0, 0.0),
            FlexredValueError,
            "alpha must be >= 0",
        ),
        (
            lambda: SecondOrderModel(**chain(3)).with_rayleigh_damping(0.0, -1e-3),
            FlexredValueError,
            "beta must be >= 0",
        ),
    ],
)
def test_bad_damping_and_output_input(call, error, pattern):
    with pytest.raises(error, match=pattern) as info:
        call()
    assert isinstance(info.value, FlexredError)
