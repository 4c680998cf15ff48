"""Planning of a sweep: checked arguments, the model and its parameters, M(θ), K(θ) over the grid,
the chunks to compute, and the executor that "auto" means.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any

import numpy as np

from flexred.models.errors import (
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
    NonFiniteError,
    ParameterError,
)
from flexred.reduction.sweep.executors import EXECUTORS, local_cores
from flexred.reduction.sweep.chunk import BATCHED_FIXED_ORDER_METHODS, DC_CORRECTION_METHODS, FAST_METHOD, ChunkTask
from flexred.reduction.sweep.spec import SweepSpec, spec_fields

#: models the sweep knows by name (see :func:`flexred.codegen.load`)
MODEL_NAMES = ("radial", "tangential", "coupled", "full13")

#: shifts a sweep accepts [1/time unit of the model]: outside, the shifted Gramians of the bundled
#: (normalized, frequencies ~1-100) models lose all digits (1e-300 and 1e300 made the SVD fail,
#: 1e4 gave a reduced pole at +4456)
SHIFT_RANGE = (1e-6, 1e3)
#: the longest step-response horizon [time unit of the model] (1e6 gave NaN step errors)
HORIZON_MAX = 1e4
#: the most samples of a step response
N_TIME_MAX = 1_000_000

#: configurations whose M, K are evaluated and checked at once (bounds the temporaries)
EVALUATION_BLOCK = 1 << 15

#: the method a sweep uses unless told otherwise: structure preserving, marginally stable by
#: construction (the report's ``shifted_bt`` is one argument away)
DEFAULT_METHOD = "structure_bt"


#: executors: the names of :data:`flexred.reduction.sweep.executors.EXECUTORS` and "auto"
EXECUTOR_CHOICES = ("auto", *EXECUTORS)

#: configurations per chunk file (fixed, so that a resumed sweep splits the work the same way)
DEFAULT_CHUNK_SIZE = 256

#: "auto" runs serially when the estimated serial time is below this [s]: starting worker
#: processes (~0.1-0.3 s, plus pickling the chunks' results back) would cost more than it saves
AUTO_SERIAL_SECONDS = 2.0

#: rough serial cost per configuration of the batched kernel [s]: a constant plus a (2n)³ term
#: (reduction), and for the step errors a constant plus a term in p·m·n_time·(2n + r) (the two
#: block products of :func:`flexred.reduction.sweep.kernel.step_response_errors`); fitted to
#: ``benchmarks/sweep.py`` on the radial, tangential and coupled models (2 shared cores)
_COST_REDUCTION = (13e-6, 2.7e-8)
_COST_STEP = (20e-6, 2e-10)
#: serial cost [s] of copying the results of a repeated configuration
_COST_COPY = 2e-6

#: rough serial cost per configuration and (2n)³ [s] of a method called once per configuration
_COST_PER_STATE_CUBED = 8e-8


def resolve_sweep_model(model: Any):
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


def default_parameters(model) -> Any:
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


def plan_parameter_vector(model, params) -> np.ndarray:
    """The parameter values in ``model.parameter_names`` order (validated by codegen)."""
    from flexred.codegen.evaluate import parameter_vector

    return np.asarray(parameter_vector(params, tuple(model.parameter_names)), dtype=float)


def check_mass_stiffness(
    M: np.ndarray, K: np.ndarray, spec_text: str, angles_deg: np.ndarray, *, allow_indefinite_stiffness: bool = False
) -> None:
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
            raise NonFiniteError(
                f"{label} is not finite at (theta1, theta2, theta3) = {angles_deg[k].tolist()} deg with {spec_text}"
            )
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
    if indefinite.any() and not allow_indefinite_stiffness:  # allowed: a gravity arm's open loop (gravity_sweep)
        k = int(np.argmax(indefinite))
        raise ParameterError(
            f"the stiffness matrix K is indefinite at {angles_deg[k].tolist()} deg with {spec_text} "
            f"(smallest eigenvalue {eig_K[k, 0]:.3g}); stiffnesses must be >= 0"
        )


def _check_method_gives_a_bound(
    method_name: str, M, K, B, C, model, shift: float, n_states: int, dc_correction: bool = False
) -> None:
    """Reject ``tol`` with a method that has no a-priori bound, before any work is stored.

    The method is called at its smallest accepted order on the first configuration (one small
    reduction); if it accepts none there, the sweep itself will mark the configurations failed.

    Raises
    ------
    FlexredValueError
        The method's result has ``error_bound = None``.
    """
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.methods import get_method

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


def count_distinct_configurations(M: np.ndarray, K: np.ndarray) -> int:
    """Number of bitwise-distinct (M, K) pairs of a stack (for the executor's time estimate).

    Each configuration's bits are hashed to 128 bits (two sums of the 64-bit words times odd
    random multipliers, modulo 2^64: any change of one bit changes both) in blocks, so the
    memory needed stays a few MB above the grid itself.
    """
    N = M.shape[0]
    width = M[0].size + K[0].size
    multipliers = np.random.default_rng(20261215).integers(1, 2**63, size=(width, 2), dtype=np.uint64) | np.uint64(1)
    keys = np.empty((N, 2), dtype=np.uint64)
    block = max(1, (1 << 22) // max(1, width * 8))
    for start in range(0, N, block):
        stop = min(N, start + block)
        bits = np.concatenate(
            [np.ascontiguousarray(M[start:stop], dtype=np.float64).reshape(stop - start, -1),
             np.ascontiguousarray(K[start:stop], dtype=np.float64).reshape(stop - start, -1)], axis=1,
        ).view(np.uint64)  # fmt: skip
        for column in range(2):
            keys[start:stop, column] = (bits * multipliers[:, column]).sum(axis=1, dtype=np.uint64)
    return int(np.unique(keys.view(np.dtype((np.void, 16))).ravel()).size)


def choose_executor(name: str, spec: SweepSpec, n_chunks: int, scheduler, count_distinct=None) -> str:
    """The executor "auto" means here; ``count_distinct()`` (optional) gives the number of distinct
    configurations, asked for only when the estimate without it is above the threshold (serial
    runs compute each distinct configuration once, see :func:`reduce_chunk`)."""
    if scheduler is not None and name in ("auto", "dask"):
        return "dask"
    if name != "auto":
        return name
    batched = spec.method in BATCHED_FIXED_ORDER_METHODS and spec.order is not None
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
    *,
    theta1,
    shift,
    horizon,
    certificate,
    n_time,
    chunk_size,
    order,
    tol,
    method,
    executor,
    scheduler,
    max_workers,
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
    from flexred.reduction.reductors.methods import get_method

    if isinstance(theta1, bool) or not isinstance(theta1, numbers.Real) or not math.isfinite(float(theta1)):
        raise FlexredValueError(f"theta1 must be one finite angle [deg], got {theta1!r}")
    shift = check_positive_real(shift, "shift")
    if not SHIFT_RANGE[0] <= shift <= SHIFT_RANGE[1]:
        raise FlexredValueError(
            f"shift = {shift:g} is outside the range {SHIFT_RANGE[0]:g} <= shift <= {SHIFT_RANGE[1]:g} [1/time unit of the "
            "model] the sweep accepts (beyond it the shifted Gramians lose all digits: no trustworthy reduction)"
        )
    if horizon is not None:
        horizon = check_positive_real(horizon, "horizon")
        if horizon > HORIZON_MAX:
            raise FlexredValueError(
                f"horizon = {horizon:g} is above the largest horizon the sweep accepts, {HORIZON_MAX:g} [time unit of the "
                "model] (longer step responses overflow or are sampled too coarsely); give 0 < horizon <= "
                f"{HORIZON_MAX:g}, or no step errors (horizon=None, --no-step-error)"
            )
    if certificate and horizon is None:
        raise FlexredValueError(
            "certificate=True needs a horizon (the certificate bounds the step error on [0, horizon])"
        )
    n_time = check_integer(n_time, "n_time", minimum=2)
    if n_time > N_TIME_MAX:
        raise FlexredValueError(f"n_time = {n_time} is above {N_TIME_MAX}; give 2 <= n_time <= {N_TIME_MAX}")
    chunk_size = check_integer(chunk_size, "chunk_size")
    if order is not None and tol is not None:
        raise FlexredValueError(f"give either order ({order!r}) or tol ({tol!r}), not both")
    if tol is not None:
        tol = check_positive_real(tol, "tol")
    if not isinstance(method, str):
        raise FlexredTypeError(f"method must be a method name (str), got {type(method).__name__}")
    get_method(method)  # unknown names raise here, listing the known ones
    if not isinstance(dc_correction, (bool, np.bool_)):
        raise FlexredTypeError(
            f"dc_correction must be True or False, got {type(dc_correction).__name__} {dc_correction!r}"
        )
    if dc_correction and method not in DC_CORRECTION_METHODS:
        raise FlexredValueError(
            f"dc_correction=True applies to the methods {', '.join(sorted(DC_CORRECTION_METHODS))}, not {method!r}"
        )
    if executor not in EXECUTOR_CHOICES:
        raise FlexredValueError(f"unknown executor {executor!r}; known executors: {', '.join(EXECUTOR_CHOICES)}")
    if executor == "dask" and scheduler is None:
        raise FlexredValueError("executor 'dask' needs scheduler (an address such as tcp://host:8786)")
    if scheduler is not None and executor not in ("auto", "dask"):
        raise FlexredValueError(
            f"scheduler = {scheduler!r} is only used by executor 'dask' (or 'auto'), not {executor!r}"
        )
    if max_workers is not None:
        max_workers = check_integer(max_workers, "max_workers")
    return dict(
        theta1=float(theta1), shift=shift, horizon=horizon, certificate=bool(certificate), n_time=n_time,
        chunk_size=chunk_size, order=order, tol=tol, method=method, executor=executor, scheduler=scheduler,
        max_workers=max_workers, dc_correction=bool(dc_correction),
    )  # fmt: skip


def resolve_model(model: Any):
    """The generated model a sweep runs on: a name of :data:`MODEL_NAMES` or a loaded model."""
    return resolve_sweep_model(model)


def _checked_order(order: Any, tol: float | None, method: str, model) -> int | None:
    from flexred.reduction.reductors.methods import default_order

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
    p = plan_parameter_vector(model, default_parameters(model) if params is None else params)
    return SweepSpec(theta1=s["theta1"], theta2=axis2, theta3=axis3, **spec_fields(model, p, s, order))


def evaluate_grid(model, spec: SweepSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``M``, ``K`` over the whole grid in one batched call (checked), and ``B``, ``C``.

    Returns
    -------
    M, K : ndarray, shape (n_configs, n, n)
        Row-major over (theta2, theta3).
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    """
    p = np.asarray(spec.parameter_values, dtype=float)
    param_text = f"model {spec.model}, params " + ", ".join(
        f"{n}={v:g}" for n, v in zip(spec.parameter_names, spec.parameter_values)
    )
    n, n3 = len(spec.coordinates), spec.theta3.degrees.size
    M = np.empty((spec.n_configs, n, n))
    K = np.empty((spec.n_configs, n, n))
    for start in range(0, spec.n_configs, EVALUATION_BLOCK):  # blocks: the evaluation's temporaries stay small
        flat = np.arange(start, min(start + EVALUATION_BLOCK, spec.n_configs))
        angles_deg = np.stack(
            [np.full(flat.size, spec.theta1), spec.theta2.degrees[flat // n3], spec.theta3.degrees[flat % n3]], axis=1
        )
        M_block, K_block = model.M_K_batch(np.deg2rad(angles_deg), p)
        M[flat[0] : flat[-1] + 1], K[flat[0] : flat[-1] + 1] = M_block, K_block
        check_mass_stiffness(M[flat[0] : flat[-1] + 1], K[flat[0] : flat[-1] + 1], param_text, angles_deg)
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
        rows = slice(c * chunk_size, min((c + 1) * chunk_size, spec.n_configs))
        idx = np.arange(rows.start, rows.stop)
        tasks.append(
            ChunkTask(  # M[rows], K[rows] are views: the tasks hold no copy of the grid
                chunk_id=c, indices=idx, M=M[rows], K=K[rows], B=B, C=C,
                coordinates=spec.coordinates, inputs=spec.inputs, outputs=spec.outputs,
                order=spec.order, tol=spec.tol, shift=spec.shift, method=spec.method, horizon=spec.horizon,
                n_time=spec.n_time, r_max=spec.r_max, certificate=spec.certificate, dc_correction=spec.dc_correction,
            )
        )  # fmt: skip
    return tasks


# --------------------------------------------------------------------------------------------
# memory and disk, estimated before any work

#: memory [bytes] of the interpreter with numpy, xarray, casadi and the model loaded
_BASE_MEMORY = 300 * 2**20
#: the largest number of angles on one axis (beyond it the axis alone takes hundreds of MB)
MAX_AXIS_COUNT = 10_000_000


def axis_size(value: Any) -> int | None:
    """The number of angles a grid specification gives, without building it (None if malformed)."""
    if isinstance(value, str):
        parts = value.strip().split(":")
        if len(parts) == 3:
            try:
                return int(parts[2])
            except ValueError:
                return None
        return 1 if len(parts) == 1 and parts[0] else None
    if isinstance(value, numbers.Real):
        return 1
    degrees = getattr(value, "degrees", value)
    try:
        return int(np.size(degrees))
    except (TypeError, ValueError):
        return None


def bytes_per_configuration(n: int, m: int, p: int, r_max: int) -> int:
    """Bytes of the results of one configuration (all dataset variables and the chunk index)."""
    floats = (
        2 * n * n
        + n
        + 1
        + 2 * 2 * n
        + 2 * n
        + 1
        + r_max * r_max
        + r_max * m
        + p * r_max
        + p * m
        + 2 * r_max
        + 5
        + 2
        + 1
    )
    return 8 * floats


def estimate_resources(n_configs: int, n: int, m: int, p: int, r_max: int, to_file: bool) -> tuple[int, int]:
    """``(memory, disk)`` [bytes] a sweep needs: ``M``, ``K`` and the angles over the grid, plus,
    without a file, the results twice (chunks and merged); with one, the chunk files and the
    final file on disk (at most the results' size each) and the returned dataset (loaded up to
    :data:`flexred.reduction.sweep.netcdf.LOAD_LIMIT_BYTES`)."""
    from flexred.reduction.sweep.netcdf import LOAD_LIMIT_BYTES

    results = n_configs * bytes_per_configuration(n, m, p, r_max)
    grid = n_configs * (2 * n * n + 5) * 8
    if to_file:
        return _BASE_MEMORY + grid + min(results, LOAD_LIMIT_BYTES), 2 * results
    return _BASE_MEMORY + grid + 2 * results, 0


def available_memory() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return None


def gib(value: float) -> str:
    return f"{value / 2**30:.3g} GiB"


def check_resources(model, theta2: Any, theta3: Any, settings: dict, out) -> None:
    """Refuse, before any work and with the estimate, a grid whose sweep will not fit.

    Raises
    ------
    FlexredValueError
        An axis with more than :data:`MAX_AXIS_COUNT` angles, or the estimated memory (disk)
        exceeds the available memory (the free space where ``out`` goes).
    """
    sizes = (axis_size(theta2), axis_size(theta3))
    if any(size is None or size < 1 for size in sizes):
        return  # malformed: parse_axis says why
    n_configs = sizes[0] * sizes[1]
    n, m, p = len(model.coordinates), len(model.inputs), len(model.outputs)
    r_max = (
        settings["order"] if isinstance(settings["order"], int) and not isinstance(settings["order"], bool) else 2 * n
    )
    r_max = max(1, min(int(r_max), 2 * n))
    memory, disk = estimate_resources(n_configs, n, m, p, r_max, out is not None)
    available = available_memory()
    what = f"{sizes[0]:,} x {sizes[1]:,} = {n_configs:,} configurations of the {model.name} model"
    for name, size in zip(("theta2", "theta3"), sizes):
        if size > MAX_AXIS_COUNT and not (available is not None and memory > available):
            raise FlexredValueError(
                f"{name} has {size:,} angles; at most {MAX_AXIS_COUNT:,} per axis are allowed (the axis alone would "
                f"take {gib(size * 8 * 3)}; the sweep of {what} about {gib(memory)} of memory); use a coarser grid "
                "or split the sweep"
            )
    if available is not None and memory > available:
        raise FlexredValueError(
            f"the grid is too large for this machine: {what} need about {gib(memory)} of memory "
            f"(available: {gib(available)}); use a coarser grid or split the sweep into parts"
        )
    if out is not None:
        import shutil
        from pathlib import Path

        directory = Path(out).parent
        while not directory.exists() and directory != directory.parent:
            directory = directory.parent
        try:
            free = shutil.disk_usage(directory).free
        except OSError:
            return
        stored, ratio = stored_chunks(out)  # a resumed sweep: these chunks are on the disk already
        chunks_left = max(0, disk // 2 - stored)
        need = chunks_left + int(disk // 2 * ratio)  # and the final (compressed) file
        if need > free:
            credit = f"; {gib(stored)} of chunks already stored are counted" if stored else ""
            raise FlexredValueError(
                f"the grid is too large for the disk: {what} need about {gib(need)} more in {str(directory)!r} (chunk "
                f"files and the final file{credit}; free: {gib(free)}); use a coarser grid, split the sweep or choose "
                "another --out"
            )


def stored_chunks(out) -> tuple[int, float]:
    """``(bytes, ratio)``: the size of the chunk files a previous run of the sweep of ``out`` stored
    in ``<out>.partial/`` (0 without such a directory), and the expected size of the final file
    relative to the results: 1 without stored chunks, else 1.5 x the zlib (level 1) compression
    ratio of the first stored chunk, at most 1 (the final file is written with zlib level 1 and
    shuffle, which compresses at least as well)."""
    import zlib

    from flexred.reduction.sweep.store import partial_dir_for

    total, ratio = 0, 1.0
    try:
        paths = sorted(partial_dir_for(out).glob("chunk_*.npz"))
        for path in paths:
            total += path.stat().st_size
        if paths:
            with open(paths[0], "rb") as handle:
                sample = handle.read(16 * 2**20)
            if sample:
                ratio = min(1.0, 1.5 * len(zlib.compress(sample, 1)) / len(sample))
    except OSError:
        pass
    return total, ratio
