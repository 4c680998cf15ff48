"""SecondOrderModel (models/second_order.py): validation, first-order form, modes."""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexred.errors import DimensionError, FlexredError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.second_order import SecondOrderModel


def random_model(n: int, m: int, p: int, n_rigid: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    R = rng.standard_normal((n, n))
    M = R @ R.T + n * np.eye(n)
    L = rng.standard_normal((n, n - n_rigid))
    return dict(M=M, K=L @ L.T, B=rng.standard_normal((n, m)), C=rng.standard_normal((p, n)))


@pytest.mark.parametrize("n,m,p,n_rigid", [(1, 1, 1, 0), (3, 1, 2, 1), (5, 2, 3, 2), (8, 2, 4, 0)])
def test_statespace_structure_and_rigid_modes(n, m, p, n_rigid):
    data = random_model(n, m, p, n_rigid, seed=n)
    model = SecondOrderModel(**data)
    sys = model.to_statespace()
    assert isinstance(sys, control.StateSpace) and sys.nstates == 2 * n and sys.isctime()
    A, B, C, D = (np.asarray(X) for X in (sys.A, sys.B, sys.C, sys.D))
    M, K = data["M"], data["K"]
    np.testing.assert_array_equal(A[:n, :n], 0.0)
    np.testing.assert_array_equal(A[:n, n:], np.eye(n))
    np.testing.assert_array_equal(A[n:, n:], 0.0)
    # independent: LU solve instead of the model's Cholesky solve
    np.testing.assert_allclose(A[n:, :n], -np.linalg.solve(M, K), rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_array_equal(B[:n], 0.0)
    np.testing.assert_allclose(B[n:], np.linalg.solve(M, data["B"]), rtol=0, atol=1e-12 * np.abs(B).max())
    np.testing.assert_array_equal(C, np.hstack([data["C"], np.zeros((p, n))]))
    np.testing.assert_array_equal(D, 0.0)
    assert model.n_rigid == n_rigid
    assert (model.n, model.n_inputs, model.n_outputs) == (n, m, p)


def test_natural_frequencies_two_masses_closed_form():
    m1, m2, k = 2.0, 3.0, 5.0
    model = SecondOrderModel(
        M=np.diag([m1, m2]), K=k * np.array([[1.0, -1.0], [-1.0, 1.0]]), B=[[1.0], [0.0]], C=[[0.0, 1.0]]
    )
    np.testing.assert_allclose(
        model.natural_frequencies(), [0.0, np.sqrt(k * (1 / m1 + 1 / m2))], rtol=1e-14, atol=1e-7
    )
    assert model.n_rigid == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_natural_frequencies_are_the_poles_and_modes_are_mass_normalized(seed):
    data = random_model(6, 1, 1, 1, seed=seed)
    model = SecondOrderModel(**data)
    omega = model.natural_frequencies()
    assert np.all(np.diff(omega) >= 0.0) and omega[0] == 0.0
    poles = np.linalg.eigvals(model.to_statespace().A)
    flexible_imag = np.sort(np.abs(poles.imag))[2:][::2]  # drop the double pole at 0, one per pair
    np.testing.assert_allclose(flexible_imag, omega[1:], rtol=1e-9)
    Phi = model.mode_shapes()
    np.testing.assert_allclose(Phi.T @ data["M"] @ Phi, np.eye(6), atol=1e-12)
    np.testing.assert_allclose(Phi.T @ data["K"] @ Phi, np.diag(omega**2), atol=1e-10 * omega.max() ** 2)


def test_arrays_are_read_only_copies_and_names():
    data = random_model(3, 1, 2, 1)
    originals = {key: value.copy() for key, value in data.items()}
    model = SecondOrderModel(**data, coordinates=("x", "th1", "th2"), inputs=("tau",), outputs=("y1", "y2"))
    for key in ("M", "K", "B", "C"):
        array = getattr(model, key)
        assert not array.flags.writeable
        with pytest.raises(ValueError):
            array[0, 0] = 1.0
    data["M"][0, 0] = 1e6  # the caller's array is not the model's
    assert model.M[0, 0] == originals["M"][0, 0]
    with pytest.raises(AttributeError):
        model.M = np.eye(3)
    sys = model.to_statespace()
    assert sys.state_labels == ["x", "th1", "th2", "dx/dt", "dth1/dt", "dth2/dt"]
    assert sys.input_labels == ["tau"] and sys.output_labels == ["y1", "y2"]
    assert SecondOrderModel(**originals).coordinates == ("q1", "q2", "q3")


def _good():
    return random_model(3, 1, 1, 1)


@pytest.mark.parametrize(
    "change,error,pattern",
    [
        (dict(M=np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]])), FlexredValueError, "M must be symmetric"),
        (dict(M=-np.eye(3)), FlexredValueError, "M must be positive definite.*smallest eigenvalue of M = -1"),
        (dict(K=np.diag([1.0, -1.0, 0.0])), FlexredValueError, "K must be positive semidefinite"),
        (dict(K=np.array([[1.0, 2.0, 0], [0, 1.0, 0], [0, 0, 1.0]])), FlexredValueError, "K must be symmetric"),
        (dict(M=np.eye(2)), DimensionError, r"K must have the shape of M, \(2, 2\)"),
        (dict(B=np.ones((2, 1))), DimensionError, r"B must have shape \(3, m\)"),
        (dict(C=np.ones((1, 4))), DimensionError, r"C must have shape \(p, 3\)"),
        (dict(B=np.ones(3)), DimensionError, "B must be a two-dimensional matrix"),
        (dict(K=np.diag([1.0, np.nan, 0.0])), NonFiniteError, "K must contain only finite numbers"),
        (dict(M=np.eye(3) * (1 + 1j)), FlexredTypeError, "M must have a real numeric dtype"),
        (dict(C="abc"), FlexredTypeError, "C must be a real numeric matrix"),
        (dict(coordinates=("a", "b")), DimensionError, "coordinates must have 3 entries"),
        (dict(coordinates=("a", "a", "b")), FlexredValueError, "coordinates must be distinct"),
        (dict(inputs=(1,)), FlexredTypeError, "inputs must be a sequence of str"),
    ],
)
def test_bad_input_raises_clear_errors(change, error, pattern):
    data = {**_good(), **change}
    with pytest.raises(error, match=pattern) as info:
        SecondOrderModel(**data)
    assert isinstance(info.value, FlexredError)


def test_pickle_round_trip_keeps_read_only_arrays():
    import pickle

    model = SecondOrderModel(**random_model(3, 1, 2, 1), coordinates=("a", "b", "c"))
    model.natural_frequencies()  # fill the cache before pickling
    clone = pickle.loads(pickle.dumps(model))
    for key in ("M", "K", "B", "C"):
        np.testing.assert_array_equal(getattr(clone, key), getattr(model, key))
        assert not getattr(clone, key).flags.writeable
    assert clone.coordinates == ("a", "b", "c") and clone.n_rigid == model.n_rigid
    np.testing.assert_array_equal(clone.natural_frequencies(), model.natural_frequencies())
