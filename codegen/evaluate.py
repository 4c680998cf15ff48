"""Batched numeric evaluation of generated ``M(θ, p)``, ``K(θ, p)`` and the backend dispatcher.

Back ends (all evaluate the same generated expressions):

``"casadi-c"``
    the compiled C library (``casadi.external``), mapped over the configurations;
``"casadi"``
    the casadi SX Function (casadi's virtual machine), mapped over the configurations;
``"numpy"``
    generated vectorized numpy code (common subexpressions once, over arrays of angles);
``"auto"``
    the first available of :data:`AUTO_PREFERENCE` (fastest first, as measured by
    ``benchmarks/codegen_bench.py``); the chosen one is :attr:`GeneratedModel.backend`.

The casadi back ends are called through :meth:`casadi.Function.buffer` on the caller's numpy
arrays, so no ``DM`` conversion copies the ``N n²`` results.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Callable, Mapping

import numpy as np

from flexred.models.angles import finite_angles
from flexred.errors import (
    DimensionError,
    FlexredTypeError,
    FlexredValueError,
    NonFiniteError,
    ParameterError,
)
from flexred.arrays import read_only_copy

__all__ = [
    "BACKENDS",
    "AUTO_PREFERENCE",
    "GeneratedModel",
    "check_backend",
    "make_evaluator",
    "validate_angles",
    "one_configuration",
    "parameter_vector",
]

#: Names of the concrete back ends.
BACKENDS = ("casadi-c", "casadi", "numpy")
#: The cache artefact each back end evaluates (see :mod:`flexred.codegen.cache`).
KIND_OF_BACKEND = {"casadi-c": "library", "casadi": "function", "numpy": "numpy"}
#: Order in which ``backend="auto"`` tries the back ends (see benchmarks/codegen_bench.py): compiled C
#: is the fastest for the 13-coordinate model at every N measured (tied with numpy for N >= 10⁴,
#: 2-5x faster for N <= 100); numpy is faster for the small condensed models in large batches,
#: but all back ends are below 1 µs per configuration there. One back end per model (not one per
#: batch size) keeps results bit-identical however the configurations are batched.
AUTO_PREFERENCE = ("casadi-c", "numpy", "casadi")


def check_backend(backend: str) -> str:
    """Return ``backend`` if it is ``"auto"`` or one of :data:`BACKENDS`.

    Raises
    ------
    FlexredValueError
        Unknown backend name (the message lists the allowed ones).
    """
    if not isinstance(backend, str) or backend not in ("auto",) + BACKENDS:
        raise FlexredValueError(
            f"Unknown evaluation backend backend = {backend!r}; allowed: 'auto', "
            + ", ".join(repr(b) for b in BACKENDS)
        )
    return backend


class _CasadiEvaluator:
    """Evaluate a casadi Function ``(theta[3], p[n_p]) -> (M[n,n], K[n,n])`` over N configurations.

    The N configurations are cut into chunks of the sizes in :attr:`CHUNKS` (largest first),
    each evaluated by a ``Function.map(size, "serial")`` built once per evaluator: building a
    map costs time growing with its size, so one map per N would cost more than evaluating.
    """

    CHUNKS = (1024, 64, 8, 1)

    def __init__(self, function, n: int):
        self.function = function
        self.n = n
        self._maps: dict[int, object] = {}

    def _mapped(self, size: int):
        mapped = self._maps.get(size)
        if mapped is None:
            mapped = self.function if size == 1 else self.function.map(size, "serial")
            self._maps[size] = mapped
        return mapped

    def __call__(self, angles: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N = angles.shape[0]
        n = self.n
        # casadi stores dense matrices column-major: theta (3 x N) is angles (N, 3) row-major,
        # and the block M_k (n x n) of the (n x nN) result is MT[k].T of an (N, n, n) array.
        theta = np.ascontiguousarray(angles, dtype=float)
        MT = np.empty((N, n, n))
        KT = np.empty((N, n, n))
        start = 0
        for size in self.CHUNKS:
            count = (N - start) // size
            if count == 0:
                continue
            buffer, evaluate = self._mapped(size).buffer()
            p_all = np.ascontiguousarray(np.broadcast_to(p, (size, p.shape[0])), dtype=float)
            buffer.set_arg(1, memoryview(p_all))
            for _ in range(count):
                stop = start + size
                views = (memoryview(theta[start:stop]), memoryview(MT[start:stop]), memoryview(KT[start:stop]))
                buffer.set_arg(0, views[0])
                buffer.set_res(0, views[1])
                buffer.set_res(1, views[2])
                evaluate()
                status = buffer.ret()
                if status:
                    raise FlexredValueError(f"evaluation of {self.function.name()} failed (casadi status {status})")
                start = stop
        return MT.transpose(0, 2, 1), KT.transpose(0, 2, 1)


class _NumpyEvaluator:
    """Evaluate generated numpy code ``evaluate(theta_tuple, p) -> (M, K)`` over N configurations."""

    def __init__(self, evaluate: Callable, n: int):
        self.evaluate = evaluate
        self.n = n

    def __call__(self, angles: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # invalid operations give NaN/inf as in the casadi back ends; GeneratedModel checks the result
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self.evaluate(tuple(angles.T), tuple(float(x) for x in p))


def make_evaluator(backend: str, artefacts: Mapping[str, Any], n: int):
    """Build the evaluator of ``backend`` from loaded artefacts.

    Parameters
    ----------
    backend : {"casadi-c", "casadi", "numpy"}
        A concrete back end (resolve ``"auto"`` first).
    artefacts : Mapping
        Loaded artefacts by kind: ``"library"`` (casadi.external Function),
        ``"function"`` (casadi Function), ``"numpy"`` (evaluate callable).
    n : int
        Number of coordinates.

    Raises
    ------
    FlexredValueError
        Unknown backend name, or its artefact is missing from ``artefacts``.
    """
    check_backend(backend)
    kind = KIND_OF_BACKEND.get(backend)
    if kind is None:
        raise FlexredValueError(f"backend = {backend!r} must be resolved to one of {BACKENDS} first")
    if kind not in artefacts:
        raise FlexredValueError(f"backend = {backend!r} needs the artefact {kind!r}, which is not available")
    if backend == "numpy":
        return _NumpyEvaluator(artefacts[kind], n)
    return _CasadiEvaluator(artefacts[kind], n)


def validate_angles(angles, *, batch: bool = True) -> np.ndarray:
    """Return ``angles`` as a C-contiguous float array of shape (N, 3) (or (3,) if not ``batch``).

    Raises
    ------
    FlexredTypeError
        Not convertible to a float array.
    DimensionError
        Wrong shape (or N = 0).
    NonFiniteError
        NaN or infinite entries.
    """
    expected = "(N, 3) with N >= 1" if batch else "(3,)"
    try:
        array = np.asarray(angles, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"angles = {angles!r} is not a numeric array of shape {expected} [rad]") from exc
    if (batch and (array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1)) or (
        not batch and array.shape != (3,)
    ):
        raise DimensionError(f"angles has shape {array.shape}; expected {expected} (θ1, θ2, θ3 in radians)")
    return np.ascontiguousarray(finite_angles(array, "angles", "rad"))  # NaN, inf: NonFiniteError


#: a positional configuration with an angle beyond this [rad] is refused as probably degrees
UNIT_GUARD_RAD = 2 * np.pi


def one_configuration(angles=None, theta_rad=None, theta_deg=None) -> np.ndarray:
    """The angles (3,) [rad] of one configuration, given positionally or with their unit.

    The CLI takes degrees and the Python API radians. A positional ``angles`` is radians; since
    ``second_order([0, 0, 60], ...)`` would otherwise silently mean 60 rad, a positional angle
    beyond ``2π`` (no configuration needs one) is refused with a message to say the unit:
    ``theta_rad=`` (any radians) or ``theta_deg=``.

    Raises
    ------
    FlexredTypeError
        More than one of ``angles``, ``theta_rad``, ``theta_deg``, or none.
    FlexredValueError
        A positional angle beyond 2π rad.
    """
    given = [x is not None for x in (angles, theta_rad, theta_deg)]
    if sum(given) != 1:
        raise FlexredTypeError(
            "give the configuration once: positional angles [rad], theta_rad= [rad] or theta_deg= [deg]"
        )
    if theta_deg is not None:
        return np.deg2rad(validate_angles(theta_deg, batch=False))
    if theta_rad is not None:
        return validate_angles(theta_rad, batch=False)
    out = validate_angles(angles, batch=False)
    if np.abs(out).max() > UNIT_GUARD_RAD:
        raise FlexredValueError(
            f"angles = {out.tolist()} are radians and {np.abs(out).max():g} rad is beyond 2π: if these are "
            f"degrees, pass theta_deg={out.tolist()}; if you mean radians, pass theta_rad= explicitly"
        )
    return out


def as_mapping(params) -> Mapping[str, Any] | None:
    """``params`` as a mapping name -> value (a Mapping, ``as_dict()``/``to_dict()``, a dataclass), or None."""
    if isinstance(params, Mapping):
        return params
    for method in ("as_dict", "to_dict"):
        if callable(getattr(params, method, None)):
            result = getattr(params, method)()
            if isinstance(result, Mapping):
                return result
    if is_dataclass(params) and not isinstance(params, type):
        return {f.name: getattr(params, f.name) for f in fields(params)}
    return None


def parameter_vector(params, parameter_names: tuple[str, ...], *, positive=()) -> np.ndarray:
    """Return the parameter values in the order ``parameter_names`` as a read-only float array.

    Parameters
    ----------
    params : models.manipulator.parameters parameter set, Mapping, or array_like
        A parameter set (anything with ``as_dict()``/``to_dict()``, a dataclass, or an
        object with one attribute per name), a mapping ``name -> value`` (exactly the names
        ``parameter_names``), or a 1-D array in ``parameter_names`` order.
    parameter_names : tuple of str
        The wanted names and order.
    positive : iterable of str, optional
        Names whose values must be > 0 (masses, inertias, lengths, stiffnesses: the symbols
        the model was derived with ``positive=True``).

    Raises
    ------
    ParameterError
        Missing names, unknown names in a plain mapping, a wrong number of values, or a
        value in ``positive`` that is zero or negative.
    FlexredTypeError
        Values that are not real numbers.
    NonFiniteError
        NaN or infinite values.
    """
    mapping = as_mapping(params)
    if mapping is None and not isinstance(params, (np.ndarray, list, tuple)) and not np.isscalar(params):
        if all(hasattr(params, name) for name in parameter_names):
            mapping = {name: getattr(params, name) for name in parameter_names}
    if mapping is not None:
        missing = [name for name in parameter_names if name not in mapping]
        if missing:
            hint = ""
            if getattr(params, "KIND", None) == "physical":
                hint = " (this model takes normalized parameters: models.manipulator.parameters.normalize(params))"
            raise ParameterError(
                f"params ({type(params).__name__}) lacks {missing}; the model needs {list(parameter_names)}{hint}"
            )
        if isinstance(params, Mapping):  # a hand-written mapping: a name the model does not know is a mistake
            unknown = [name for name in params if name not in parameter_names]
            if unknown:
                raise ParameterError(
                    f"params has unknown name(s) {unknown}; the model's parameters are {list(parameter_names)}"
                )
        values = [mapping[name] for name in parameter_names]
        for name, value in zip(parameter_names, values):
            if not isinstance(value, numbers.Real) or isinstance(value, bool):
                raise FlexredTypeError(f"params[{name!r}] = {value!r} is not a real number")
        vector = np.array(values, dtype=float)
    else:
        try:
            vector = np.array(params, dtype=float)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(
                f"params = {params!r} is neither a parameter set, a mapping nor a numeric 1-D array "
                f"of the {len(parameter_names)} values {list(parameter_names)}"
            ) from exc
        if vector.shape != (len(parameter_names),):
            raise ParameterError(
                f"params has shape {vector.shape}; expected ({len(parameter_names)},) with the values of "
                f"{list(parameter_names)} in this order"
            )
    if not np.all(np.isfinite(vector)):
        bad = [name for name, x in zip(parameter_names, vector) if not np.isfinite(x)]
        raise NonFiniteError(f"params has non-finite values for {bad}; all parameters must be finite")
    must_be_positive = set(positive)
    for name, value in zip(parameter_names, vector):
        if name in must_be_positive and not value > 0.0:
            what = "zero" if value == 0.0 else "negative"
            raise ParameterError(f"params[{name!r}] = {float(value)!r} is {what}; {name} must be a finite number > 0")
    vector.setflags(write=False)
    return vector


@dataclass(frozen=True, eq=False)
class GeneratedModel:
    """Numeric ``M(θ, p)``, ``K(θ, p)`` of one model, with its metadata, on one back end.

    Attributes
    ----------
    name : str
        Model name (``"full13"``, ``"tangential"``, ``"radial"``, ``"coupled"``, ...).
    backend : str
        The back end in use (``"casadi-c"``, ``"casadi"`` or ``"numpy"``).
    coordinates, inputs, outputs : tuple of str
        Names of the generalized coordinates (n), inputs (m) and outputs (p).
    angle_names, parameter_names : tuple of str
        Orders of the angles (3) and of the parameters of the generated function.
    positive_parameters : tuple of str
        Parameters that must be > 0 (declared positive in the derivation; all of them for
        cache entries written before this was recorded).
    B : numpy.ndarray, shape (n, m)
        Input matrix (read-only).
    C : numpy.ndarray, shape (p, n)
        Output matrix (read-only).
    source_hash : str
        The symbolic model's ``source_hash`` the code was generated from.
    docstring : str
        Description of the generated function's inputs and outputs.
    cache_report : codegen.cache.CacheReport or None
        What the cache did when this model was loaded (status, key, hashes, artefacts built);
        None when built by :meth:`from_cache` without one. Kept through pickling (it describes
        the original load).
    """

    name: str
    backend: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    angle_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    B: np.ndarray
    C: np.ndarray
    source_hash: str
    docstring: str
    _evaluator: Callable = field(repr=False, compare=False)
    _manifest: Mapping = field(repr=False, compare=False)
    _artefact_path: str = field(repr=False, compare=False)
    cache_report: Any = field(default=None, repr=False, compare=False)
    positive_parameters: tuple[str, ...] = ()

    @classmethod
    def from_cache(cls, manifest: Mapping, backend: str, path, cache_report=None) -> "GeneratedModel":
        """Load the artefact of ``backend`` at ``path`` (checked against ``manifest``) into a model.

        Parameters
        ----------
        manifest : Mapping
            The cache manifest of the model (see :mod:`flexred.codegen.cache`).
        backend : {"casadi-c", "casadi", "numpy"}
            Concrete back end.
        path : path-like
            The artefact file of that back end.
        cache_report : codegen.cache.CacheReport, optional
            What the cache did to provide the entry (becomes :attr:`cache_report`).

        Raises
        ------
        CacheError
            The artefact is missing, does not match its checksum or does not load.
        """
        from .cache import load_verified

        check_backend(backend)
        if backend not in KIND_OF_BACKEND:
            raise FlexredValueError(f"backend = {backend!r} must be resolved to one of {BACKENDS} first")
        kind = KIND_OF_BACKEND[backend]
        manifest = json.loads(json.dumps(dict(manifest)))  # a plain, picklable copy
        n = len(manifest["coordinates"])
        evaluator = make_evaluator(backend, {kind: load_verified(kind, path, manifest)}, n)
        B = read_only_copy(manifest["B"]).reshape(n, len(manifest["inputs"]))
        C = read_only_copy(manifest["C"]).reshape(len(manifest["outputs"]), n)
        return cls(
            name=manifest["name"],
            backend=backend,
            coordinates=tuple(manifest["coordinates"]),
            inputs=tuple(manifest["inputs"]),
            outputs=tuple(manifest["outputs"]),
            angle_names=tuple(manifest["angles"]),
            parameter_names=tuple(manifest["parameters"]),
            B=B,
            C=C,
            source_hash=manifest["source_hash"],
            docstring=manifest["docstring"],
            _evaluator=evaluator,
            _manifest=manifest,
            _artefact_path=str(path),
            cache_report=cache_report,
            positive_parameters=tuple(manifest.get("positive_parameters", manifest["parameters"])),
        )

    def __reduce__(self):
        # the evaluator (a casadi Function or generated code) does not pickle: reload it from the cache
        return (GeneratedModel.from_cache, (self._manifest, self.backend, self._artefact_path, self.cache_report))

    @property
    def cache_status(self) -> str | None:
        """``"new"``, ``"changed"``, ``"unchanged"``, ``"repaired"`` or ``"rebuilt"`` (see
        :class:`flexred.codegen.cache.CacheReport`); None without a :attr:`cache_report`."""
        return None if self.cache_report is None else self.cache_report.status

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return len(self.coordinates)

    def default_parameters(self):
        """The default parameter set: the first of
        :data:`~flexred.models.manipulator.parameters.DEFAULT_NORMALIZED` (the condensed models) and
        :data:`~flexred.models.manipulator.parameters.DEFAULT_PHYSICAL` (``full13``) that has every
        parameter of :attr:`parameter_names`.

        Raises
        ------
        ParameterError
            Neither has all of them.
        """
        from flexred.models.manipulator import parameters as parameter_module

        needed = set(self.parameter_names)
        for candidate in (parameter_module.DEFAULT_NORMALIZED, parameter_module.DEFAULT_PHYSICAL):
            if needed <= set(candidate.as_dict()):
                return candidate
        raise ParameterError(
            f"flexred.models.manipulator.parameters has no default set with the parameters {sorted(needed)} of the "
            f"model {self.name!r}; pass params= explicitly"
        )

    def M_K_batch(self, angles, params) -> tuple[np.ndarray, np.ndarray]:
        """Mass and stiffness matrices at many configurations.

        Parameters
        ----------
        angles : array_like, shape (N, 3)
            Joint angles θ1, θ2, θ3 [rad], one configuration per row.
        params : parameter set, Mapping or array_like, shape (n_p,)
            The model's parameters (see :func:`parameter_vector`), the same for all rows.

        Returns
        -------
        M, K : numpy.ndarray, shape (N, n, n)
            ``M[k]``, ``K[k]`` at ``angles[k]`` (rows/columns in :attr:`coordinates` order).

        Raises
        ------
        FlexredTypeError, DimensionError, NonFiniteError, ParameterError
            Invalid ``angles`` or ``params`` (non-finite, missing or unknown names, a value of
            :attr:`positive_parameters` that is not > 0).

        Examples
        --------
        >>> import numpy as np; from flexred import codegen                       # doctest: +SKIP
        >>> model = codegen.load("tangential")                 # doctest: +SKIP
        >>> M, K = model.M_K_batch(np.zeros((4, 3)), params)   # doctest: +SKIP
        """
        angles = validate_angles(angles, batch=True)
        p = parameter_vector(params, self.parameter_names, positive=self.positive_parameters)
        M, K = self._evaluator(angles, p)
        for label, values in (("M", M), ("K", K)):
            with np.errstate(over="ignore", invalid="ignore"):
                if np.isfinite(values.sum(axis=(1, 2))).all():  # one pass; NaN/inf propagate into the sum
                    continue
            finite = np.isfinite(values).all(axis=(1, 2))
            if not finite.all():
                k = int(np.argmin(finite))
                raise NonFiniteError(
                    f"{label} of model {self.name!r} is not finite at angles[{k}] = {angles[k].tolist()} with "
                    f"params = {dict(zip(self.parameter_names, p.tolist()))}; the parameters are outside the "
                    f"model's domain (e.g. a zero length or stiffness)"
                )
        return M, K

    def M_K(self, angles=None, params=None, *, theta_rad=None, theta_deg=None) -> tuple[np.ndarray, np.ndarray]:
        """Mass and stiffness matrices at one configuration.

        Parameters
        ----------
        angles : array_like, shape (3,)
            θ1, θ2, θ3 [rad] (positional; see :func:`one_configuration` for the unit check).
        params : parameter set, Mapping or array_like, shape (n_p,)
            See :meth:`M_K_batch`.
        theta_rad, theta_deg : array_like, shape (3,), keyword only
            Instead of ``angles``: the configuration with its unit written down.

        Returns
        -------
        M, K : numpy.ndarray, shape (n, n)

        Raises
        ------
        FlexredTypeError, DimensionError, NonFiniteError, ParameterError
            As :meth:`M_K_batch`.
        """
        angles = one_configuration(angles, theta_rad, theta_deg)
        M, K = self.M_K_batch(angles[None, :], params)
        return M[0], K[0]

    def second_order(self, angles=None, params=None, *, theta_rad=None, theta_deg=None):
        """The linear model ``M q'' + K q = B u``, ``y = C q`` at one configuration.

        Parameters
        ----------
        angles : array_like, shape (3,)
            θ1, θ2, θ3 [rad] (positional; see :func:`one_configuration` for the unit check).
        params : parameter set, Mapping or array_like
            See :meth:`M_K_batch`.
        theta_rad, theta_deg : array_like, shape (3,), keyword only
            Instead of ``angles``: the configuration with its unit written down
            (``second_order(theta_deg=[0, 60, 60], params=...)``).

        Returns
        -------
        models.second_order.SecondOrderModel
        """
        from flexred.models.second_order import SecondOrderModel

        M, K = self.M_K(theta_rad=one_configuration(angles, theta_rad, theta_deg), params=params)  # radians now
        return SecondOrderModel(  # checks symmetry and definiteness itself
            M=M,
            K=K,
            B=self.B,
            C=self.C,
            coordinates=self.coordinates,
            inputs=self.inputs,
            outputs=self.outputs,
        )
