"""Planning of a sweep: checked arguments, the model and its parameters, M(θ), K(θ) over the grid,
the chunks to compute, and the executor that "auto" means.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from flexred.models.errors import (
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
    NonFiniteError,
    ParameterError,
)
from flexred.reduction.executors import EXECUTORS, local_cores
from flexred.reduction.sweep_chunk import BATCHED_FIXED_ORDER_METHODS, DC_CORRECTION_METHODS, FAST_METHOD, ChunkTask
from flexred.reduction.sweep_grid import SweepSpec

#: models the sweep knows by name (see :func:`flexred.codegen.load`)
MODEL_NAMES = ("radial", "tangential", "coupled", "full13")

#: the method a sweep uses unless told otherwise: structure preserving, marginally stable by
#: construction (the report's ``shifted_bt`` is one argument away)
DEFAULT_METHOD = "structure_bt"


#: executors: the names of :data:`flexred.reduction.executors.EXECUTORS` and "auto"
EXECUTOR_CHOICES = ("auto", *EXECUTORS)

#: configurations per chunk file (fixed, so that a resumed sweep splits the work the same way)
DEFAULT_CHUNK_SIZE = 256

#: "auto" runs serially when the estimated serial time is below this [s]: starting worker
#: processes (~0.1-0.3 s, plus pickling the chunks' results back) would cost more than it saves
AUTO_SERIAL_SECONDS = 2.0

#: rough serial cost per configuration of the batched kernel [s]: a constant plus a (2n)³ term
#: (reduction), and for the step errors a constant plus a term in p·m·n_time·(2n + r) (the two
#: block products of :func:`flexred.reduction.sweep_kernel.step_response_errors`); fitted to
#: ``benchmarks/sweep.py`` on the radial, tangential and coupled models (2 shared cores)
_COST_REDUCTION = (13e-6, 2.7e-8)
_COST_STEP = (20e-6, 2e-10)
#: serial cost [s] of copying the results of a repeated configuration
_COST_COPY = 2e-6

#: rough serial cost per configuration and (2n)³ [s] of a method called once per configuration
_COST_PER_STATE_CUBED = 8e-8


def _resolve_model(model: Any):
    if isinstance(model, str):
        if model not in MODEL_NAMES:
            raise FlexredValueError(f"unknown model {model!r}; known models: {', '.join(MODEL_NAMES)}")
        from flexred import codegen

        return codegen.load(model)
    needed = ("name", "coordinates", "inputs", "outputs", "B", "C", "parameter_names", "M_K_batch")
    missing = [attr for attr in needed if not hasattr(model, attr)]
    if missing:
        raise FlexredTypeError(
            f"model must be a model name ({', '.join(MODEL_NAMES)}) or a generated model "
            f"(codegen.GeneratedModel); {type(model).__name__} lacks {missing}"
        )
    return model


def _default_parameters(model) -> Any:
    """The default parameter set for ``model``: its own ``default_parameters`` if it has one, else
    the first of ``flexred.models.manipulator.parameters.DEFAULT_NORMALIZED`` (condensed models) and
    ``DEFAULT_PHYSICAL`` (full13) that has every parameter the model needs."""
    own = getattr(model, "default_parameters", None)
    if own is not None:
        return own() if callable(own) else own
    from flexred.models.manipulator import parameters as parameter_module

    needed = set(model.parameter_names)
    for attr in ("DEFAULT_NORMALIZED", "DEFAULT_PHYSICAL"):
        candidate = getattr(parameter_module, attr, None)
        if candidate is not None and needed <= set(candidate.as_dict()):
            return candidate
    raise ParameterError(
        f"flexred.models.manipulator.parameters has no default set with the parameters {sorted(needed)} of the "
        f"{model.name} model; pass params explicitly"
    )


def _parameter_vector(model, params) -> np.ndarray:
    """The parameter values in ``model.parameter_names`` order (validated by codegen)."""
    from flexred.codegen.evaluate import parameter_vector

    return np.asarray(parameter_vector(params, tuple(model.parameter_names)), dtype=float)


def check_mass_stiffness(M: np.ndarray, K: np.ndarray, spec_text: str, angles_deg: np.ndarray) -> None:
    """Reject mass/stiffness matrices that are not symmetric, M positive definite, K semidefinite.

    Parameters
    ----------
    M, K : ndarray, shape (N, n, n)
    spec_text : str
        Description of the parameter values, for the message.
    angles_deg : ndarray, shape (N, 3)
        The configurations [deg], for the message.

    Raises
    ------
    ParameterError
        ``M`` singular or not positive definite, or ``K`` indefinite, at some configuration
        (the message names the first one and the parameter values).
    NonFiniteError
        Non-finite entries.
    """
    for label, X in (("M", M), ("K", K)):
        finite = np.isfinite(X).all(axis=(1, 2))
        if not finite.all():
            k = int(np.argmin(finite))
            raise NonFiniteError(f"{label} is not finite at (theta1, theta2, theta3) = {angles_deg[k].tolist()} deg with {spec_text}")
        asym = np.abs(X - np.swapaxes(X, -1, -2)).max(axis=(1, 2))
        scale = np.maximum(np.abs(X).max(axis=(1, 2)), np.finfo(float).tiny)
        bad = asym > 1e-10 * scale
        if bad.any():
            k = int(np.argmax(bad))
            raise ParameterError(f"{label} is not symmetric at {angles_deg[k].tolist()} deg with {spec_text}")
    eig_M = np.linalg.eigvalsh(M)
    singular = eig_M[:, 0] <= 1e-12 * np.abs(eig_M).max(axis=1)
    if singular.any():
        k = int(np.argmax(singular))
        raise ParameterError(
            f"the mass matrix M is singular or not positive definite at (theta1, theta2, theta3) = "
            f"{angles_deg[k].tolist()} deg with {spec_text} (smallest eigenvalue {eig_M[k, 0]:.3g}, largest "
            f"{eig_M[k, -1]:.3g}); masses, inertias and lengths must be > 0"
            + (
                ". The full13 model's M is singular by construction (massless links, point masses): its six "
                "tip rotations carry no mass; sweep the statically condensed 'coupled' model instead"
                if "full13" in spec_text
                else ""
            )
        )
    eig_K = np.linalg.eigvalsh(K)
    scale_K = np.maximum(np.abs(eig_K).max(axis=1), np.finfo(float).tiny)
    indefinite = eig_K[:, 0] < -1e-9 * scale_K
    if indefinite.any():
        k = int(np.argmax(indefinite))
        raise ParameterError(
            f"the stiffness matrix K is indefinite at {angles_deg[k].tolist()} deg with {spec_text} "
            f"(smallest eigenvalue {eig_K[k, 0]:.3g}); stiffnesses must be >= 0"
        )



def _check_method_gives_a_bound(method_name: str, M, K, B, C, model, shift: float, n_states: int,
                                dc_correction: bool = False) -> None:
    """Reject ``tol`` with a method that has no a-priori bound, before any work is stored.

    The method is called at its smallest accepted order on the first configuration (one small
    reduction); if it accepts none there, the sweep itself will mark the configurations failed.

    Raises
    ------
    FlexredValueError
        The method's result has ``error_bound = None``.
    """
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.methods import get_method

    method = get_method(method_name)
    options = {"dc_correction": dc_correction} if method_name in DC_CORRECTION_METHODS else {}
    first = SecondOrderModel(M=M, K=K, B=B, C=C, coordinates=tuple(model.coordinates), inputs=tuple(model.inputs),
                             outputs=tuple(model.outputs))  # fmt: skip
    for r in range(1, n_states):
        try:
            result = method(first, r, shift, **options)
        except FlexredError:
            continue
        if result.error_bound is None:
            raise FlexredValueError(
                f"method {method_name!r} gives no a-priori error bound, so tol cannot choose the order; give order instead"
            )
        return



def _count_distinct(M: np.ndarray, K: np.ndarray) -> int:
    """Number of bitwise-distinct (M, K) pairs of a stack."""
    rows = np.ascontiguousarray(np.concatenate([M.reshape(M.shape[0], -1), K.reshape(K.shape[0], -1)], axis=1))
    return int(np.unique(rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()).size)


def _choose_executor(name: str, spec: SweepSpec, n_chunks: int, scheduler, count_distinct=None) -> str:
    """The executor "auto" means here; ``count_distinct()`` (optional) gives the number of distinct
    configurations, asked for only when the estimate without it is above the threshold (serial
    runs compute each distinct configuration once, see :func:`reduce_chunk`)."""
    if scheduler is not None and name in ("auto", "dask"):
        return "dask"
    if name != "auto":
        return name
    batched = spec.method in BATCHED_FIXED_ORDER_METHODS and spec.order is not None and not spec.dc_correction
    if spec.method == FAST_METHOD or batched:
        per_config = _COST_REDUCTION[0] + _COST_REDUCTION[1] * spec.n_states**3
    else:
        per_config = 30 * _COST_PER_STATE_CUBED * spec.n_states**3
    if spec.horizon is not None:
        io = len(spec.outputs) * len(spec.inputs) * spec.n_time * (spec.n_states + spec.r_max)
        per_config += _COST_STEP[0] + _COST_STEP[1] * io
    estimated = spec.n_configs * (per_config + (0.2 if spec.certificate else 0.0))
    if estimated >= AUTO_SERIAL_SECONDS and count_distinct is not None and n_chunks >= 2 and local_cores() >= 2:
        distinct = count_distinct()
        estimated = estimated * distinct / spec.n_configs + spec.n_configs * _COST_COPY
    if estimated < AUTO_SERIAL_SECONDS or n_chunks < 2 or local_cores() < 2:
        return "serial"
    return "processes"



# --------------------------------------------------------------------------------------------
# from the arguments of sweep() to a specification and chunk tasks


def check_settings(
    *, theta1, shift, horizon, certificate, n_time, chunk_size, order, tol, method, executor, scheduler, max_workers,
    dc_correction=False,
) -> dict[str, Any]:
    """The model-independent arguments of :func:`flexred.reduction.sweep.sweep`, checked (before any work).

    Returns
    -------
    dict
        The same names, normalized (floats, ints).

    Raises
    ------
    FlexredValueError, FlexredTypeError
        As documented by :func:`flexred.reduction.sweep.sweep`.
    """
    from flexred.models.checks import check_integer, check_positive_real
    from flexred.reduction.methods import get_method

    if isinstance(theta1, bool) or not isinstance(theta1, numbers.Real) or not math.isfinite(float(theta1)):
        raise FlexredValueError(f"theta1 must be one finite angle [deg], got {theta1!r}")
    shift = check_positive_real(shift, "shift")
    if horizon is not None:
        horizon = check_positive_real(horizon, "horizon")
    if certificate and horizon is None:
        raise FlexredValueError("certificate=True needs a horizon (the certificate bounds the step error on [0, horizon])")
    n_time = check_integer(n_time, "n_time", minimum=2)
    chunk_size = check_integer(chunk_size, "chunk_size")
    if order is not None and tol is not None:
        raise FlexredValueError(f"give either order ({order!r}) or tol ({tol!r}), not both")
    if tol is not None:
        tol = check_positive_real(tol, "tol")
    if not isinstance(method, str):
        raise FlexredTypeError(f"method must be a method name (str), got {type(method).__name__}")
    get_method(method)  # unknown names raise here, listing the known ones
    if not isinstance(dc_correction, (bool, np.bool_)):
        raise FlexredTypeError(f"dc_correction must be True or False, got {type(dc_correction).__name__} {dc_correction!r}")
    if dc_correction and method not in DC_CORRECTION_METHODS:
        raise FlexredValueError(
            f"dc_correction=True applies to the methods {', '.join(sorted(DC_CORRECTION_METHODS))}, not {method!r}"
        )
    if executor not in EXECUTOR_CHOICES:
        raise FlexredValueError(f"unknown executor {executor!r}; known executors: {', '.join(EXECUTOR_CHOICES)}")
    if executor == "dask" and scheduler is None:
        raise FlexredValueError("executor 'dask' needs scheduler (an address such as tcp://host:8786)")
    if scheduler is not None and executor not in ("auto", "dask"):
        raise FlexredValueError(f"scheduler = {scheduler!r} is only used by executor 'dask' (or 'auto'), not {executor!r}")
    if max_workers is not None:
        max_workers = check_integer(max_workers, "max_workers")
    return dict(
        theta1=float(theta1), shift=shift, horizon=horizon, certificate=bool(certificate), n_time=n_time,
        chunk_size=chunk_size, order=order, tol=tol, method=method, executor=executor, scheduler=scheduler,
        max_workers=max_workers, dc_correction=bool(dc_correction),
    )  # fmt: skip


def resolve_model(model: Any):
    """The generated model a sweep runs on: a name of :data:`MODEL_NAMES` or a loaded model."""
    return _resolve_model(model)


def _checked_order(order: Any, tol: float | None, method: str, model) -> int | None:
    from flexred.reduction.methods import default_order

    n_states = 2 * len(model.coordinates)
    if order is None and tol is None:
        order = default_order(method, n_states)
    if order is not None:
        if isinstance(order, bool) or not isinstance(order, numbers.Integral):
            raise FlexredTypeError(f"order must be an integer, got {type(order).__name__} {order!r}")
        if not 1 <= order < n_states:
            raise FlexredValueError(
                f"order = {order} must satisfy 1 <= order < {n_states} (the number of states of the {model.name} model)"
            )
        order = int(order)
    return order


def build_spec(model, axis2, axis3, params, settings: dict[str, Any]) -> SweepSpec:
    """The :class:`SweepSpec` of a sweep of ``model`` (order checked against the model's states).

    Raises
    ------
    FlexredValueError, FlexredTypeError
        ``order`` out of range or not an integer.
    ParameterError
        Parameters missing, or no default set fits the model.
    """
    s = settings
    order = _checked_order(s["order"], s["tol"], s["method"], model)
    p = _parameter_vector(model, _default_parameters(model) if params is None else params)
    return SweepSpec(
        model=str(model.name),
        model_source_hash=str(getattr(model, "source_hash", "")),
        coordinates=tuple(model.coordinates),
        inputs=tuple(model.inputs),
        outputs=tuple(model.outputs),
        parameter_names=tuple(model.parameter_names),
        parameter_values=tuple(float(x) for x in p),
        theta1=s["theta1"],
        theta2=axis2,
        theta3=axis3,
        order=order,
        tol=s["tol"],
        shift=s["shift"],
        method=s["method"],
        horizon=s["horizon"],
        n_time=s["n_time"],
        certificate=s["certificate"],
        dc_correction=s["dc_correction"],
    )


def evaluate_grid(model, spec: SweepSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``M``, ``K`` over the whole grid in one batched call (checked), and ``B``, ``C``.

    Returns
    -------
    M, K : ndarray, shape (n_configs, n, n)
        Row-major over (theta2, theta3).
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    """
    g2, g3 = np.meshgrid(spec.theta2.degrees, spec.theta3.degrees, indexing="ij")
    angles_deg = np.stack([np.full(g2.size, spec.theta1), g2.ravel(), g3.ravel()], axis=1)
    p = np.asarray(spec.parameter_values, dtype=float)
    M, K = model.M_K_batch(np.deg2rad(angles_deg), p)
    M, K = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(K, dtype=float)
    param_text = f"model {spec.model}, params " + ", ".join(f"{n}={v:g}" for n, v in zip(spec.parameter_names, spec.parameter_values))
    check_mass_stiffness(M, K, param_text, angles_deg)
    B = np.array(model.B, dtype=float)
    C = np.array(model.C, dtype=float)
    if spec.tol is not None and spec.method != FAST_METHOD:
        _check_method_gives_a_bound(spec.method, M[0], K[0], B, C, model, spec.shift, spec.n_states, spec.dc_correction)
    return M, K, B, C


def plan_tasks(spec: SweepSpec, M, K, B, C, chunk_size: int, done: set[int]) -> list[ChunkTask]:
    """The chunk tasks of the chunks not in ``done`` (chunk ``c`` holds configurations
    ``c·chunk_size`` to ``(c+1)·chunk_size - 1``)."""
    n_chunks = math.ceil(spec.n_configs / chunk_size)
    tasks = []
    for c in range(n_chunks):
        if c in done:
            continue
        idx = np.arange(c * chunk_size, min((c + 1) * chunk_size, spec.n_configs))
        tasks.append(
            ChunkTask(
                chunk_id=c, indices=idx, M=np.ascontiguousarray(M[idx]), K=np.ascontiguousarray(K[idx]), B=B, C=C,
                coordinates=spec.coordinates, inputs=spec.inputs, outputs=spec.outputs,
                order=spec.order, tol=spec.tol, shift=spec.shift, method=spec.method, horizon=spec.horizon,
                n_time=spec.n_time, r_max=spec.r_max, certificate=spec.certificate, dc_correction=spec.dc_correction,
            )
        )  # fmt: skip
    return tasks
