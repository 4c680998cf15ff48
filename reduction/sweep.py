r"""The configuration sweep: reduce the manipulator's linear model over a grid of joint angles.

The linearized models of the manipulator, :math:`M(θ) q'' + K(θ) q = B u`, :math:`y = C q`,
depend on the joint angles. :func:`sweep` evaluates ``M`` and ``K`` for the whole grid in one
batched call of the generated functions (:func:`flexred.codegen.load`), reduces every configuration
with shifted balanced truncation (or another registered method, :mod:`flexred.reduction.methods`) at a
fixed order or at the smallest order whose bound meets a tolerance, and returns the results as
an :class:`xarray.Dataset` with named dimensions, units and attributes. With ``out=`` the
results are stored incrementally (atomic chunk files in ``<out>.partial/``), so a killed sweep
resumes where it stopped when started again with the same arguments, and are merged into one
NetCDF file at the end. The work runs serially, on local processes or on a dask cluster
(:mod:`flexred.reduction.executors`).

The variables of the dataset are listed in ``docs/sweep.md``.

Examples
--------
>>> from flexred.reduction.sweep import sweep                                    # doctest: +SKIP
>>> ds = sweep("radial", theta2=[0.0], theta3="0:180:37", order=7, shift=0.2)  # doctest: +SKIP
>>> ds.hsv.sel(theta2=0.0, theta3=60.0).values                           # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexred.models.checks import check_integer, check_positive_real
from flexred.models.errors import (
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
    NonFiniteError,
    ParameterError,
    SweepMismatchError,
)
from flexred.reduction import sweep_kernel as kernel
from flexred.reduction.executors import EXECUTORS, get_executor, local_cores
from flexred.reduction.sweep_store import (
    ChunkStore,
    open_sweep,
    partial_dir_for,
    read_fingerprint,
    remove_stale_temporaries,
    write_dataset,
)

__all__ = [
    "MODEL_NAMES",
    "FAST_METHOD",
    "AngleAxis",
    "SweepSpec",
    "parse_axis",
    "sweep",
    "check_mass_stiffness",
    "summary_lines",
    "plot_summary",
    "open_sweep",
]

#: models the sweep knows by name (see :func:`flexred.codegen.load`)
MODEL_NAMES = ("radial", "tangential", "coupled", "full13")

#: the method computed by the batched kernel :mod:`flexred.reduction.sweep_kernel`; other registered
#: methods are called once per configuration
FAST_METHOD = "shifted_bt"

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

#: the time unit of the models' equations: the manipulator models of eqs. (11)-(12) are normalized
#: to τ = ω t, ω = sqrt(Kb3 / m3), so frequencies are in rad per unit of τ
TIME_UNIT = "normalized time τ = ω t, ω = sqrt(Kb3/m3) (eqs. 11-12), unless the model says otherwise"

#: environment variable: seconds to sleep after each stored chunk (for tests that kill a sweep)
CHUNK_DELAY_ENV = "FLEXRED_SWEEP_CHUNK_DELAY"

#: a reduced pole counts as right-half-plane when Re λ > RHP_RTOL · max(1, max|λ_full|). A double
#: pole at 0 kept by the reduction is split by rounding into ±√(ε‖A_r‖) (a Jordan block; ~1e-8 for
#: the radial model), hence not ε; Example 2's reduced model has a genuine pair at Re λ ≈ 7e-6
RHP_RTOL = 1e-7


# --------------------------------------------------------------------------------------------
# grid


@dataclass(frozen=True)
class AngleAxis:
    """One axis of the angle grid.

    Attributes
    ----------
    name : str
        ``"theta1"``, ``"theta2"`` or ``"theta3"``.
    degrees : ndarray, shape (k,)
        Strictly increasing, finite angles [deg] (read-only).
    """

    name: str
    degrees: np.ndarray

    @property
    def radians(self) -> np.ndarray:
        return np.deg2rad(self.degrees)


def _check_degrees(values: np.ndarray, name: str) -> np.ndarray:
    if values.ndim != 1:
        raise FlexredValueError(f"{name} must be a 1-D sequence of angles [deg], got shape {values.shape}")
    if values.size == 0:
        raise FlexredValueError(f"{name} is empty; give at least one angle [deg] (e.g. '0:90:19' or '30')")
    if not np.all(np.isfinite(values)):
        raise NonFiniteError(f"{name} = {values.tolist()} contains NaN or infinity; angles must be finite [deg]")
    if values.size > 1 and not np.all(np.diff(values) > 0):
        raise FlexredValueError(f"{name} = {values.tolist()} must be strictly increasing (no repeated angles)")
    values = np.array(values, dtype=float)
    values.flags.writeable = False
    return values


def parse_axis(value: Any, name: str) -> AngleAxis:
    """Turn a grid specification into an :class:`AngleAxis`.

    Parameters
    ----------
    value : str, float or sequence of float
        ``"START:STOP:COUNT"`` (degrees, ``COUNT`` equally spaced values including both ends,
        ``COUNT = 1`` needs ``START = STOP``), a single angle ``"30"`` / ``30.0``, or a sequence
        of strictly increasing angles [deg].
    name : str
        Axis name used in messages.

    Raises
    ------
    FlexredValueError
        Malformed text, ``COUNT < 1``, ``STOP < START``, an empty or non-increasing sequence.
    NonFiniteError
        NaN or infinite angles.
    FlexredTypeError
        Neither text nor numbers.
    """
    if isinstance(value, AngleAxis):
        return AngleAxis(name, _check_degrees(np.asarray(value.degrees, dtype=float), name))
    if isinstance(value, str):
        text = value.strip()
        if not text:
            raise FlexredValueError(f"{name} is empty; give at least one angle [deg] (e.g. '0:90:19' or '30')")
        parts = text.split(":")
        if len(parts) == 1:
            try:
                return AngleAxis(name, _check_degrees(np.array([float(parts[0])]), name))
            except ValueError:
                raise FlexredValueError(
                    f"{name} = {value!r} is not an angle; use START:STOP:COUNT in degrees, e.g. '0:90:19'"
                ) from None
        if len(parts) != 3:
            raise FlexredValueError(f"{name} = {value!r} must have the form START:STOP:COUNT (degrees), e.g. '0:90:19'")
        try:
            start, stop = float(parts[0]), float(parts[1])
        except ValueError:
            raise FlexredValueError(f"{name} = {value!r}: START and STOP must be numbers (degrees)") from None
        try:
            count = int(parts[2])
        except ValueError:
            raise FlexredValueError(f"{name} = {value!r}: COUNT must be an integer >= 1, got {parts[2]!r}") from None
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise NonFiniteError(f"{name} = {value!r}: START and STOP must be finite, got {start} and {stop}")
        if count < 1:
            raise FlexredValueError(f"{name} = {value!r}: COUNT must be >= 1, got {count}")
        if stop < start:
            raise FlexredValueError(f"{name} = {value!r}: STOP ({stop}) must not be smaller than START ({start})")
        if count == 1 and stop != start:
            raise FlexredValueError(
                f"{name} = {value!r}: COUNT = 1 gives one angle, so START and STOP must be equal (e.g. '{start:g}:{start:g}:1')"
            )
        if count > 1 and stop == start:
            raise FlexredValueError(f"{name} = {value!r}: START = STOP gives one angle; COUNT must be 1, got {count}")
        return AngleAxis(name, _check_degrees(np.linspace(start, stop, count), name))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return AngleAxis(name, _check_degrees(np.array([float(value)]), name))
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FlexredTypeError(
            f"{name} must be 'START:STOP:COUNT', an angle or a sequence of angles [deg], got {type(value).__name__} {value!r}"
        ) from None
    return AngleAxis(name, _check_degrees(array.reshape(-1) if array.ndim == 0 else array, name))


# --------------------------------------------------------------------------------------------
# specification and fingerprint


@dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's numbers (its fingerprint covers all of it).

    Attributes
    ----------
    model : str
        Model name.
    model_source_hash : str
        ``source_hash`` of the generated model ("" if unknown).
    coordinates, inputs, outputs : tuple of str
        Names from the model.
    parameter_names : tuple of str
    parameter_values : tuple of float
    theta1 : float
        The fixed first joint angle [deg].
    theta2, theta3 : AngleAxis
    order : int or None
        Fixed order, or None when ``tol`` chooses it.
    tol : float or None
        Bound tolerance (``2 Σ truncated σ ≤ tol``).
    shift : float
        Shift ``a`` [1/time].
    method : str
        Registered method name.
    horizon : float
        Step-response horizon ``T`` [time].
    n_time : int
        Samples on ``[0, T]``.
    certificate : bool
        Whether the certified step-error bound on ``[0, T]`` is computed per configuration.
    """

    model: str
    model_source_hash: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameter_values: tuple[float, ...]
    theta1: float
    theta2: AngleAxis
    theta3: AngleAxis
    order: int | None
    tol: float | None
    shift: float
    method: str
    horizon: float | None
    n_time: int
    certificate: bool = False

    @property
    def n_configs(self) -> int:
        return self.theta2.degrees.size * self.theta3.degrees.size

    @property
    def n_states(self) -> int:
        return 2 * len(self.coordinates)

    @property
    def r_max(self) -> int:
        return self.order if self.order is not None else self.n_states

    def as_json(self) -> dict:
        """Exact, JSON-serializable description (floats as ``float.hex``)."""
        return {
            "model": self.model,
            "model_source_hash": self.model_source_hash,
            "coordinates": list(self.coordinates),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "parameters": {n: float(v).hex() for n, v in zip(self.parameter_names, self.parameter_values)},
            "theta1": float(self.theta1).hex(),
            "theta2": [float(x).hex() for x in self.theta2.degrees],
            "theta3": [float(x).hex() for x in self.theta3.degrees],
            "order": self.order,
            "tol": None if self.tol is None else float(self.tol).hex(),
            "shift": float(self.shift).hex(),
            "method": self.method,
            "horizon": None if self.horizon is None else float(self.horizon).hex(),
            "n_time": self.n_time,
            "certificate": self.certificate,
        }

    @property
    def fingerprint(self) -> str:
        """SHA-256 (first 32 hex digits) of :meth:`as_json`."""
        text = json.dumps(self.as_json(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def describe(self) -> str:
        what = f"order {self.order}" if self.order is not None else f"tol {self.tol:g}"
        return (
            f"model {self.model}, {self.theta2.degrees.size}x{self.theta3.degrees.size} angles "
            f"(theta2 {self.theta2.degrees[0]:g}..{self.theta2.degrees[-1]:g} deg, theta3 "
            f"{self.theta3.degrees[0]:g}..{self.theta3.degrees[-1]:g} deg), {self.method}, {what}, shift {self.shift:g}"
        )


# --------------------------------------------------------------------------------------------
# validation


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


# --------------------------------------------------------------------------------------------
# the work on one chunk (a top-level function: it is pickled to worker processes / dask)


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of configurations to reduce (arrays are the chunk's rows of the grid)."""

    chunk_id: int
    indices: np.ndarray
    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    order: int | None
    tol: float | None
    shift: float
    method: str
    horizon: float | None
    n_time: int
    r_max: int
    certificate: bool = False


def _poles_full(modal: kernel.ModalForm) -> np.ndarray:
    w = modal.frequencies
    poles = np.empty((w.shape[0], 2 * w.shape[1]), dtype=complex)
    poles[:, 0::2] = -1j * w
    poles[:, 1::2] = 1j * w
    return poles


def _reduced_poles(A_r: np.ndarray, orders: np.ndarray, r_max: int) -> np.ndarray:
    poles = np.full((A_r.shape[0], r_max), np.nan + 1j * np.nan, dtype=complex)
    for r in np.unique(orders):
        sel = np.flatnonzero(orders == r)
        block = A_r[sel, :r, :r]
        ok = np.isfinite(block).all(axis=(1, 2))
        if ok.any():
            poles[sel[ok], :r] = np.sort_complex(np.linalg.eigvals(block[ok]))
    return poles


def _step_errors(modal, A_r, B_r, C_r, D_r, orders, times) -> tuple[np.ndarray, np.ndarray]:
    """``step_error`` and ``step_error_rel`` of every model (NaN where the reduced model is NaN)."""
    N = A_r.shape[0]
    err = np.full(N, np.nan)
    peak = np.full(N, np.nan)
    for r in np.unique(orders):
        sel = np.flatnonzero(orders == r)
        ok = sel[np.isfinite(A_r[sel, :r, :r]).all(axis=(1, 2))]
        if ok.size == 0:
            continue
        whole = ok.size == N
        sub = modal if whole else kernel.ModalForm(*(np.asarray(a)[ok] for a in (modal.omega2, modal.Phi, modal.beta, modal.gamma)))
        pick = slice(None) if whole else ok
        e, pk = kernel.step_response_errors(sub, A_r[pick, :r, :r], B_r[pick, :r], C_r[pick, :, :r], D_r[pick], times)
        err[ok], peak[ok] = e, pk
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(peak > 0, err / peak, np.nan)
    return err, rel


def _generic_reductions(task: ChunkTask, modal: kernel.ModalForm):
    """Call a registered method once per configuration; returns the padded arrays."""
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.methods import get_method

    method = get_method(task.method)
    N, n2, r_max = task.M.shape[0], 2 * task.M.shape[1], task.r_max
    m, p = task.B.shape[1], task.C.shape[0]
    out = {
        "hsv": np.full((N, n2), np.nan),
        "order": np.zeros(N, dtype=np.int64),
        "A_r": np.full((N, r_max, r_max), np.nan),
        "B_r": np.full((N, r_max, m), np.nan),
        "C_r": np.full((N, p, r_max), np.nan),
        "D_r": np.full((N, p, m), np.nan),
        "bound": np.full(N, np.nan),
        "certificate": np.full(N, np.nan),
        "status": np.zeros(N, dtype=np.int64),
    }
    for k in range(N):
        model = SecondOrderModel(
            M=task.M[k], K=task.K[k], B=task.B, C=task.C,
            coordinates=task.coordinates, inputs=task.inputs, outputs=task.outputs,
        )
        orders = [task.order] if task.order is not None else range(1, n2)
        result = None
        for r in orders:
            try:
                candidate = method(model, r, task.shift)
            except FlexredError:  # fixed order: failed; tol: try the next order, keep the last result
                if task.order is not None:
                    break
                continue
            result = candidate
            if task.tol is None:
                break
            if result.error_bound is None:
                raise FlexredValueError(
                    f"method {task.method!r} gives no a-priori error bound, so tol cannot choose the order; give order instead"
                )
            if result.error_bound <= task.tol:
                break
        if result is None:
            out["status"][k] = 1
            out["order"][k] = task.order or n2 - 1
            continue
        reduced = result.reduced
        A, B, C, D = (np.asarray(x, dtype=float) for x in (reduced.A, reduced.B, reduced.C, reduced.D))
        r = A.shape[0]
        out["order"][k] = r
        out["A_r"][k, :r, :r], out["B_r"][k, :r], out["C_r"][k, :, :r], out["D_r"][k] = A, B, C, D
        hsv = np.asarray(result.hankel_singular_values, dtype=float)
        out["hsv"][k, : min(hsv.size, n2)] = hsv[:n2]
        out["bound"][k] = np.nan if result.error_bound is None else float(result.error_bound)
    return out


def _check_method_gives_a_bound(method_name: str, M, K, B, C, model, shift: float, n_states: int) -> None:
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
    first = SecondOrderModel(M=M, K=K, B=B, C=C, coordinates=tuple(model.coordinates), inputs=tuple(model.inputs),
                             outputs=tuple(model.outputs))  # fmt: skip
    for r in range(1, n_states):
        try:
            result = method(first, r, shift)
        except FlexredError:
            continue
        if result.error_bound is None:
            raise FlexredValueError(
                f"method {method_name!r} gives no a-priori error bound, so tol cannot choose the order; give order instead"
            )
        return


def _certificates(modal, arrays, valid, horizon) -> np.ndarray:
    """Certified bound of the step-response error on [0, horizon] (reduction.certificate), per model."""
    from flexred.reduction.certificate import horizon_certificate

    A, B, C = modal.state_space(0.0)
    out = np.array(arrays["certificate"], dtype=float)
    for k in np.flatnonzero(valid):
        r = int(arrays["order"][k])
        full = (A[k], B[k], C[k], np.zeros((C.shape[1], B.shape[2])))
        reduced = (arrays["A_r"][k, :r, :r], arrays["B_r"][k, :r], arrays["C_r"][k, :, :r], arrays["D_r"][k])
        try:
            out[k] = horizon_certificate(full, reduced, horizon).step
        except (FlexredError, np.linalg.LinAlgError):  # documented in docs/sweep.md: NaN, never seen so far
            out[k] = np.nan
    return out


#: configurations whose results :func:`reduce_chunk` keeps for later chunks of the same sweep
#: (per process; :func:`sweep` clears them before and after its work)
SHARED_RESULT_ROWS = 4096

#: settings digest + bytes of (M, K) -> (results of the batch that computed it, row in that batch)
_SHARED_RESULTS: dict[bytes, tuple[dict[str, np.ndarray], int]] = {}


def _task_settings_digest(task: ChunkTask) -> bytes:
    """Digest of everything of a task but its configurations (what else determines the numbers)."""
    h = hashlib.sha256()
    for field in dataclasses.fields(task):
        if field.name in ("chunk_id", "indices", "M", "K"):
            continue
        value = getattr(task, field.name)
        h.update(field.name.encode() + b"=")
        if isinstance(value, np.ndarray):
            h.update(repr((value.dtype.str, value.shape)).encode() + np.ascontiguousarray(value).tobytes())
        else:
            h.update(repr(value).encode())
        h.update(b";")
    return h.digest()


def reduce_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Reduce every configuration of one chunk; returns ``{variable: array (chunk size, ...)}``.

    Configurations whose ``M`` and ``K`` are bitwise identical (e.g. the radial model along θ2,
    which it does not depend on) are computed once and copied, within the chunk and across the
    chunks of one sweep that run in the same process (up to :data:`SHARED_RESULT_ROWS`
    configurations are kept): every model of a batch is processed independently of the others,
    so the copies are the numbers a separate computation would give, bit for bit.
    """
    N = task.M.shape[0]
    keys = np.concatenate([task.M.reshape(N, -1), task.K.reshape(N, -1)], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    settings = _task_settings_digest(task)
    row_keys = [settings + keys[i].tobytes() for i in first]
    found = [_SHARED_RESULTS.get(key) for key in row_keys]
    missing = [j for j, hit in enumerate(found) if hit is None]
    if len(missing) == N:  # nothing repeated, nothing known: the chunk as it is
        reduced = _reduce_unique(task)
        for j, i in enumerate(first):
            if len(_SHARED_RESULTS) >= SHARED_RESULT_ROWS:
                break
            _SHARED_RESULTS[row_keys[j]] = (reduced, int(i))
        return reduced
    if missing:
        sel = first[missing]
        computed = _reduce_unique(
            dataclasses.replace(task, indices=task.indices[sel], M=np.ascontiguousarray(task.M[sel]), K=np.ascontiguousarray(task.K[sel]))
        )
        for row, j in enumerate(missing):
            found[j] = (computed, row)
            if len(_SHARED_RESULTS) < SHARED_RESULT_ROWS:
                _SHARED_RESULTS[row_keys[j]] = (computed, row)
    # gather the distinct configurations' rows, one fancy index per source batch
    sources: dict[int, tuple[dict[str, np.ndarray], list[int], list[int]]] = {}
    for j, (arrays, row) in enumerate(found):
        entry = sources.setdefault(id(arrays), (arrays, [], []))
        entry[1].append(j)
        entry[2].append(row)
    template = found[0][0]
    unique = {
        name: np.empty((first.size,) + value.shape[1:], dtype=value.dtype) for name, value in template.items() if name != "index"
    }
    for arrays, positions, rows in sources.values():
        for name, value in unique.items():
            value[positions] = arrays[name][rows]
    rows = inverse.reshape(-1)  # distinct configuration of every configuration
    out = {name: np.ascontiguousarray(value[rows]) for name, value in unique.items()}
    out["index"] = np.asarray(task.indices, dtype=np.int64)
    return out


def _reduce_unique(task: ChunkTask) -> dict[str, np.ndarray]:
    modal = kernel.modal_form(task.M, task.K, task.B, task.C)
    N = task.M.shape[0]
    if task.method == FAST_METHOD:
        orders = None if task.order is None else np.full(N, task.order)
        red = kernel.balance_and_truncate(modal, task.shift, orders, task.r_max, tol=task.tol)
        arrays = {
            "hsv": np.array(red.hsv),
            "order": np.array(red.order, dtype=np.int64),
            "A_r": np.array(red.A),
            "B_r": np.array(red.B),
            "C_r": np.array(red.C),
            "D_r": np.array(red.D),
            "bound": np.array(red.bound),
            "certificate": np.full(N, np.nan),
            "status": np.where(red.valid, 0, 1).astype(np.int64),
        }
    else:
        arrays = _generic_reductions(task, modal)
    times = None if task.horizon is None else np.linspace(0.0, task.horizon, task.n_time)
    poles_full = _poles_full(modal)
    poles_red = _reduced_poles(arrays["A_r"], arrays["order"], task.r_max)
    if task.horizon is None:
        err = rel = np.full(N, np.nan)
    else:
        err, rel = _step_errors(modal, arrays["A_r"], arrays["B_r"], arrays["C_r"], arrays["D_r"], arrays["order"], times)
    scale = np.maximum(1.0, np.abs(poles_full).max(axis=1))
    n_rhp = kernel.count_rhp(poles_red, RHP_RTOL * scale)
    real = poles_red.real
    finite = np.isfinite(real)
    max_real = np.where(finite.any(axis=1), np.where(finite, real, -np.inf).max(axis=1), np.nan)
    valid = arrays["status"] == 0
    if task.certificate:
        arrays["certificate"] = _certificates(modal, arrays, valid, task.horizon)
    arrays.update(
        index=np.asarray(task.indices, dtype=np.int64),
        M=np.array(task.M),
        K=np.array(task.K),
        frequencies=np.array(modal.frequencies),
        n_rigid=np.array(modal.n_rigid, dtype=np.int64),
        poles_full=poles_full,
        poles_reduced=poles_red,
        step_error=err,
        step_error_rel=rel,
        n_rhp_poles=np.where(valid, n_rhp, -1).astype(np.int64),
        max_real_pole_reduced=np.where(valid, max_real, np.nan),
    )
    return arrays


# --------------------------------------------------------------------------------------------
# assembly into a Dataset


_VARIABLES = {
    # name: (dims after (theta2, theta3), units, long name)
    "M": (("coordinate", "coordinate_col"), "model units", "mass matrix M(θ)"),
    "K": (("coordinate", "coordinate_col"), "model units", "stiffness matrix K(θ)"),
    "frequencies": (("mode",), "rad/time", "natural frequencies of the full model, ascending (0 for rigid-body modes)"),
    "n_rigid": ((), "1", "number of rigid-body modes of the full model"),
    "poles_full": (("pole",), "rad/time", "poles of the full model (±jω per mode)"),
    "hsv": (("hsv_index",), "output unit / input unit", "Hankel singular values of the shifted full model, descending"),
    "order": ((), "1", "order of the reduced model"),
    "A_r": (("state_r", "state_r_col"), "1/time", "reduced A (shifted back), NaN beyond order"),
    "B_r": (("state_r", "input"), "model units", "reduced B, NaN beyond order"),
    "C_r": (("output", "state_r"), "model units", "reduced C, NaN beyond order"),
    "D_r": (("output", "input"), "output unit / input unit", "reduced D"),
    "poles_reduced": (("pole_r",), "1/time", "poles of the reduced model (sorted by real, then imaginary part), NaN beyond order"),
    "bound": ((), "output unit / input unit", "a-priori H-infinity error bound on Re s = shift (NaN if the method has none)"),
    "certificate": ((), "output unit", "certified bound of step_error on [0, horizon] (NaN unless asked for or given by the method)"),
    "step_error": ((), "output unit", "max over time, outputs, inputs of |y_full - y_reduced| for unit steps on [0, horizon]"),
    "step_error_rel": ((), "1", "step_error / max |y_full|"),
    "n_rhp_poles": ((), "1", "number of reduced poles with Re > rhp_tolerance (-1 where the reduction failed)"),
    "max_real_pole_reduced": ((), "1/time", "largest real part of the reduced poles"),
    "status": ((), "1", "0 reduced; 1 the reduction at this order is undefined or the method failed (NaN results)"),
}


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("flexred")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


def _assemble(spec: SweepSpec, merged: dict[str, np.ndarray], elapsed: float | None = None, model=None):
    import xarray as xr

    n2, n3 = spec.theta2.degrees.size, spec.theta3.degrees.size
    n = len(spec.coordinates)
    data_vars = {}
    for name, (dims, units, long_name) in _VARIABLES.items():
        values = merged[name]
        values = values.reshape((n2, n3) + values.shape[1:])
        data_vars[name] = xr.Variable(("theta2", "theta3") + dims, values, {"units": units, "long_name": long_name})
    states = [f"{c}" for c in spec.coordinates] + [f"d({c})/dt" for c in spec.coordinates]
    coords = {
        "theta2": ("theta2", np.array(spec.theta2.degrees), {"units": "degree", "long_name": "joint angle θ2"}),
        "theta3": ("theta3", np.array(spec.theta3.degrees), {"units": "degree", "long_name": "joint angle θ3"}),
        "theta1": ((), float(spec.theta1), {"units": "degree", "long_name": "joint angle θ1 (fixed)"}),
        "coordinate": ("coordinate", list(spec.coordinates)),
        "coordinate_col": ("coordinate_col", list(spec.coordinates)),
        "state": ("state", states, {"long_name": "state of the full first-order model x = [q; dq/dt]"}),
        "input": ("input", list(spec.inputs)),
        "output": ("output", list(spec.outputs)),
        "mode": ("mode", np.arange(n)),
        "pole": ("pole", np.arange(2 * n)),
        "hsv_index": ("hsv_index", np.arange(1, 2 * n + 1)),
        "state_r": ("state_r", np.arange(1, spec.r_max + 1)),
        "state_r_col": ("state_r_col", np.arange(1, spec.r_max + 1)),
        "pole_r": ("pole_r", np.arange(spec.r_max)),
    }
    attrs = {
        "title": f"flexred configuration sweep of the {spec.model} model",
        "model": spec.model,
        "model_source_hash": spec.model_source_hash,
        "method": spec.method,
        "shift": spec.shift,
        "shift_units": "1/time",
        "time_unit": str(getattr(model, "time_unit", TIME_UNIT)),
        "order_requested": -1 if spec.order is None else spec.order,
        "tol": np.nan if spec.tol is None else spec.tol,
        "n_states_full": spec.n_states,
        "horizon": np.nan if spec.horizon is None else spec.horizon,
        "horizon_units": "time",
        "n_time": spec.n_time,
        "certificate_computed": int(spec.certificate),
        "rhp_tolerance": f"Re(pole) > {RHP_RTOL:g} * max(1, max|poles_full|)",
        "parameter_names": list(spec.parameter_names),
        "parameter_values": np.array(spec.parameter_values, dtype=float),
        "parameters_json": json.dumps(dict(zip(spec.parameter_names, spec.parameter_values))),
        "flexred_version": _package_version(),
        "fingerprint": spec.fingerprint,
        "spec_json": json.dumps(spec.as_json(), sort_keys=True),
        "Conventions": "CF-1.8",
    }
    if elapsed is not None:
        attrs["elapsed_seconds"] = float(elapsed)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _merge_chunks(spec: SweepSpec, chunks: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    indices = np.concatenate([c["index"] for c in chunks]) if chunks else np.zeros(0, dtype=np.int64)
    counts = np.bincount(indices, minlength=spec.n_configs)
    if indices.size != spec.n_configs or counts.max(initial=0) != 1 or counts.size != spec.n_configs:
        missing = int(np.count_nonzero(counts == 0))
        repeated = int(np.count_nonzero(counts > 1))
        raise FlexredError(
            f"internal error: merged chunks cover {indices.size} configurations of {spec.n_configs} "
            f"({missing} missing, {repeated} repeated)"
        )
    order = np.argsort(indices, kind="stable")
    return {name: np.concatenate([c[name] for c in chunks])[order] for name in chunks[0] if name != "index"}


# --------------------------------------------------------------------------------------------
# the sweep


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
    if spec.method == FAST_METHOD:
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


def sweep(
    model: Any = "radial",
    theta2: Any = "0:90:10",
    theta3: Any = "0:180:37",
    *,
    theta1: float = 0.0,
    order: int | None = None,
    tol: float | None = None,
    shift: float = 0.2,
    params: Any = None,
    method: str = FAST_METHOD,
    horizon: float | None = 5.0,
    n_time: int = 501,
    certificate: bool = False,
    out: str | os.PathLike | None = None,
    executor: str = "auto",
    scheduler: Any = None,
    max_workers: int | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    progress: bool = True,
):
    r"""Reduce a manipulator model at every configuration of a grid of joint angles.

    Parameters
    ----------
    model : str or GeneratedModel
        ``"radial"`` (4 coordinates, Example 2 of the report), ``"tangential"``, ``"coupled"``,
        ``"full13"``, or a loaded :class:`flexred.codegen.GeneratedModel`.
    theta2, theta3 : str, float or sequence of float
        Grid axes in degrees: ``"START:STOP:COUNT"``, one angle, or increasing angles.
    theta1 : float
        Fixed base angle [deg] (no model depends on it: there is no gravity, so turning the
        whole arm about the first joint's axis changes nothing).
    order : int, optional
        Order of every reduced model, ``1 ≤ order < 2n``. Default: ``2n - 1`` when ``tol`` is
        not given either (as Example 2 reduces 8 states to 7).
    tol : float, optional
        Instead of ``order``: the smallest order with bound ``2 Σ_{k>r} σ_k ≤ tol`` per
        configuration (``2n`` where no smaller order meets it); results padded with NaN.
    shift : float
        Shift ``a > 0`` [1/time] of shifted balanced truncation.
    params : parameter set, mapping or array, optional
        Model parameters; default: :mod:`flexred.models.manipulator.parameters`' default set.
    method : str
        A method of :mod:`flexred.reduction.methods`; ``"shifted_bt"`` runs on the batched kernel
        :mod:`flexred.reduction.sweep_kernel`, other methods once per configuration.
    horizon : float or None
        Step-response horizon ``T > 0`` [time] of ``step_error``; None: no step responses
        (``step_error`` is NaN; the sweep is then about 2-3 times faster).
    n_time : int
        Samples on ``[0, T]`` (≥ 2).
    certificate : bool
        Also compute, per configuration, the certified bound of the step-response error on
        ``[0, T]`` (:func:`flexred.reduction.certificate.horizon_certificate`; ~0.1-0.3 s per configuration)
        into ``certificate``.
    out : path, optional
        NetCDF output file. Results go to ``<out>.partial/`` while running; an interrupted
        sweep resumes when called again with the same arguments; a finished one is read back.
    executor : {"auto", "serial", "processes", "dask"}
        ``"auto"``: dask when ``scheduler`` is given, else serial for sweeps estimated below
        :data:`AUTO_SERIAL_SECONDS` (process start-up would dominate), else processes.
    scheduler : str or distributed.Client, optional
        Dask scheduler address for ``executor="dask"``.
    max_workers : int, optional
        Processes for ``"processes"`` (default: the local cores).
    chunk_size : int
        Configurations per task and chunk file (a resumed sweep keeps the chunking it started with).
    progress : bool
        Show a tqdm progress bar (it appears only after one second).

    Returns
    -------
    xarray.Dataset
        Dimensions ``theta2``, ``theta3``, ``state``, ``input``, ``output``, ``hsv_index``, ...;
        variables and attributes as in ``docs/sweep.md``.

    Raises
    ------
    FlexredValueError, FlexredTypeError, NonFiniteError
        Bad grid (empty, NaN, ``COUNT < 1``, ``STOP < START``), ``order`` out of range, ``shift ≤ 0``,
        unknown model, method or executor -- all before any work.
    ParameterError
        Parameters making ``M`` singular or not positive definite (or ``K`` indefinite).
    SweepMismatchError
        ``out`` (or ``<out>.partial``) exists and belongs to a different sweep.
    """
    from flexred.reduction.methods import default_order, get_method

    # ---- validation of everything that needs no model
    axis2 = parse_axis(theta2, "theta2")
    axis3 = parse_axis(theta3, "theta3")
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
    if executor not in EXECUTOR_CHOICES:
        raise FlexredValueError(f"unknown executor {executor!r}; known executors: {', '.join(EXECUTOR_CHOICES)}")
    if executor == "dask" and scheduler is None:
        raise FlexredValueError("executor 'dask' needs scheduler (an address such as tcp://host:8786)")
    if scheduler is not None and executor not in ("auto", "dask"):
        raise FlexredValueError(f"scheduler = {scheduler!r} is only used by executor 'dask' (or 'auto'), not {executor!r}")
    if max_workers is not None:
        max_workers = check_integer(max_workers, "max_workers")

    # ---- the model
    model = _resolve_model(model)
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
    if params is None:
        params = _default_parameters(model)
    p = _parameter_vector(model, params)
    spec = SweepSpec(
        model=str(model.name),
        model_source_hash=str(getattr(model, "source_hash", "")),
        coordinates=tuple(model.coordinates),
        inputs=tuple(model.inputs),
        outputs=tuple(model.outputs),
        parameter_names=tuple(model.parameter_names),
        parameter_values=tuple(float(x) for x in p),
        theta1=float(theta1),
        theta2=axis2,
        theta3=axis3,
        order=order,
        tol=tol,
        shift=shift,
        method=method,
        horizon=horizon,
        n_time=n_time,
        certificate=bool(certificate),
    )

    # ---- an existing result: done, or a different sweep
    out_path = None if out is None else Path(out)
    if out_path is not None:
        if out_path.exists():
            existing = read_fingerprint(out_path)
            if existing != spec.fingerprint:
                what = "is not a flexred sweep file" if existing is None else f"belongs to a different sweep (fingerprint {existing})"
                raise SweepMismatchError(
                    f"output file {str(out_path)!r} exists and {what}; this sweep ({spec.describe()}) has fingerprint "
                    f"{spec.fingerprint}. Choose another --out or remove the file"
                )
            if partial_dir_for(out_path).exists():  # killed after the final replace, before the clean-up
                ChunkStore(partial_dir_for(out_path)).remove()
            return open_sweep(out_path)
        out_path.parent.mkdir(parents=True, exist_ok=True)

    # ---- M, K over the whole grid in one batched call
    g2, g3 = np.meshgrid(axis2.degrees, axis3.degrees, indexing="ij")
    angles_deg = np.stack([np.full(g2.size, spec.theta1), g2.ravel(), g3.ravel()], axis=1)
    M, K = model.M_K_batch(np.deg2rad(angles_deg), p)
    M, K = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(K, dtype=float)
    param_text = f"model {spec.model}, params " + ", ".join(f"{n}={v:g}" for n, v in zip(spec.parameter_names, spec.parameter_values))
    check_mass_stiffness(M, K, param_text, angles_deg)
    B = np.array(model.B, dtype=float)
    C = np.array(model.C, dtype=float)
    if tol is not None and method != FAST_METHOD:
        _check_method_gives_a_bound(method, M[0], K[0], B, C, model, shift, n_states)

    # ---- chunks still to do
    store = None
    done: set[int] = set()
    if out_path is not None:
        store = ChunkStore(partial_dir_for(out_path))
        manifest = store.open(
            spec.fingerprint,
            {"description": spec.describe(), "chunk_size": chunk_size, "n_configs": spec.n_configs},
        )
        chunk_size = int(manifest["chunk_size"])
        store.remove_temporary_files()
        remove_stale_temporaries(out_path)
        done = store.done_chunks()
    n_chunks = math.ceil(spec.n_configs / chunk_size)
    todo = [c for c in range(n_chunks) if c not in done]
    tasks = []
    for c in todo:
        idx = np.arange(c * chunk_size, min((c + 1) * chunk_size, spec.n_configs))
        tasks.append(
            ChunkTask(
                chunk_id=c, indices=idx, M=np.ascontiguousarray(M[idx]), K=np.ascontiguousarray(K[idx]), B=B, C=C,
                coordinates=spec.coordinates, inputs=spec.inputs, outputs=spec.outputs,
                order=order, tol=tol, shift=shift, method=method, horizon=horizon, n_time=n_time, r_max=spec.r_max,
                certificate=spec.certificate,
            )
        )

    # ---- run
    started = time.perf_counter()
    _SHARED_RESULTS.clear()  # results of earlier sweeps in this process are not reused
    delay = float(os.environ.get(CHUNK_DELAY_ENV, "0") or 0)
    results: dict[int, dict[str, np.ndarray]] = {}
    if tasks:
        from tqdm.auto import tqdm

        chosen = _choose_executor(executor, spec, len(tasks), scheduler, count_distinct=lambda: _count_distinct(M, K))
        bar = tqdm(
            total=sum(t.indices.size for t in tasks), unit="config", delay=1.0, disable=not progress,
            desc=f"flexred sweep {spec.model}",
        )
        try:
            with get_executor(chosen, max_workers=max_workers, scheduler=scheduler) as ex:
                for position, arrays in ex.run(reduce_chunk, tasks):
                    chunk_id = tasks[position].chunk_id
                    if store is not None:
                        store.write_chunk(chunk_id, arrays)
                    else:
                        results[chunk_id] = arrays
                    bar.update(tasks[position].indices.size)
                    if delay > 0:
                        time.sleep(delay)
        finally:
            bar.close()
    _SHARED_RESULTS.clear()
    elapsed = time.perf_counter() - started

    # ---- merge
    if store is not None:
        chunks = [store.read_chunk(c) for c in range(n_chunks)]
    else:
        chunks = [results[c] for c in range(n_chunks)]
    ds = _assemble(spec, _merge_chunks(spec, chunks), elapsed, model)
    if out_path is not None:
        write_dataset(ds, out_path)
        store.remove()
        ds = open_sweep(out_path)
    return ds


# --------------------------------------------------------------------------------------------
# summary


def summary_lines(ds) -> list[str]:
    """A few lines describing a sweep dataset (for the CLI)."""
    n2, n3 = ds.sizes["theta2"], ds.sizes["theta3"]
    failed = int((ds.status != 0).sum())
    rhp = int((ds.n_rhp_poles > 0).sum())
    orders = np.unique(ds.order.values)
    lines = [
        f"model {ds.attrs['model']}: {n2} x {n3} = {n2 * n3} configurations, method {ds.attrs['method']}, "
        f"shift {ds.attrs['shift']:g}, reduced orders {', '.join(str(int(o)) for o in orders)} of {ds.attrs['n_states_full']}",
        f"bound (H-inf on Re s = shift): {float(ds.bound.min()):.4g} .. {float(ds.bound.max()):.4g}"
        if np.isfinite(ds.bound.values).any()
        else "bound: none (method has no a-priori bound)",
        f"relative step error on [0, {ds.attrs['horizon']:g}]: {float(ds.step_error_rel.min()):.3g} .. "
        f"{float(ds.step_error_rel.max()):.3g}"
        if np.isfinite(ds.step_error_rel.values).any()
        else "step error: not computed",
        f"configurations whose reduced model has right-half-plane poles: {rhp} of {n2 * n3}; failed: {failed}",
    ]
    if rhp and ds.attrs.get("method") == "shifted_bt":
        lines.append("  (the report's method does not keep the poles on the jω axis; --method structure_bt or "
                     "rigid_modal does, see docs/compare.md)")
    if int(ds.attrs.get("certificate_computed", 0)) and np.isfinite(ds.certificate.values).any():
        lines.insert(3, f"certified bound of the step error on [0, {ds.attrs['horizon']:g}]: "
                        f"{float(ds.certificate.min()):.3g} .. {float(ds.certificate.max()):.3g} (absolute; the step "
                        f"error itself: {float(ds.step_error.min()):.3g} .. {float(ds.step_error.max()):.3g})")
    return lines


def plot_summary(ds, path: str | os.PathLike) -> Path:
    """Write a 2×2 summary figure (PNG) of a sweep: frequencies, HSVs, bound, step error."""
    # the object-oriented API: no pyplot state, and the caller's backend is left alone
    from matplotlib.figure import Figure

    path = Path(path)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    n_rigid = int(ds.n_rigid.max())
    first_flexible = ds.frequencies.isel(mode=min(n_rigid, ds.sizes["mode"] - 1))
    th2, th3 = ds.theta2.values, ds.theta3.values

    def _map(ax, values, title, log=False):
        if log:  # zero (a bound at the full order, --tol) or NaN (failed) stays blank
            values = np.asarray(values, dtype=float)
            positive = np.isfinite(values) & (values > 0)
            data = np.full(values.shape, np.nan)
            data[positive] = np.log10(values[positive])
        else:
            data = values
        if th2.size > 1 and th3.size > 1:
            mesh = ax.pcolormesh(th3, th2, data, shading="auto")
            fig.colorbar(mesh, ax=ax)
            ax.set_xlabel("θ3 [deg]")
            ax.set_ylabel("θ2 [deg]")
        else:
            x = th3 if th3.size > 1 else th2
            ax.plot(x, np.ravel(data), ".-")
            ax.set_xlabel("θ3 [deg]" if th3.size > 1 else "θ2 [deg]")
        ax.set_title(title)

    _map(axes[0, 0], first_flexible.values, "first flexible frequency [rad/time]")
    hsv = ds.hsv.values.reshape(-1, ds.sizes["hsv_index"])
    axes[0, 1].semilogy(ds.hsv_index.values, hsv.T, color="C0", alpha=max(0.02, min(1.0, 5.0 / hsv.shape[0])))
    axes[0, 1].set_xlabel("index")
    axes[0, 1].set_title("shifted Hankel singular values, all configurations")
    _map(axes[1, 0], ds.bound.values, "log10 bound (H∞ on Re s = a)", log=True)
    _map(axes[1, 1], ds.step_error_rel.values, "log10 relative step error", log=True)
    fig.suptitle(f"flexred sweep: {ds.attrs['model']} model, {ds.attrs['method']}, shift {ds.attrs['shift']:g}")
    fig.savefig(path, dpi=110)
    return path
