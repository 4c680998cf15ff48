"""Every exception class of flexred, in one hierarchy.

Every exception subclasses :class:`FlexredError` and a builtin (``ValueError``, ``TypeError``,
``RuntimeError`` or ``OSError``), so that callers who do not know flexred can still catch it, and
every message names the offending argument, the value it got and what is allowed::

    FlexredError(Exception)
    ├── FlexredValueError(ValueError)
    │   ├── DimensionError, NonFiniteError, StabilityError, MinimalityError, ParameterError
    │   ├── SweepMismatchError           an existing sweep output belongs to another sweep
    │   ├── ModesNotCertifiedError       lowest modes not certified complete (reduction.reductors.large_modes)
    │   ├── ToleranceNotMetError         no allowed order meets the tolerance (reduction.parametric)
│   ├── GravityFitError              a gravity arm's affine fit over a box exceeds its tolerance
    │   └── UrdfError                    a URDF that flexred cannot take (names the link or joint)
    ├── FlexredTypeError(TypeError)
    ├── CacheError(RuntimeError)
    │   └── CompilerUnavailableError     no C compiler (codegen.compiler)
    ├── IntegrationError(RuntimeError)   a time integration failed (time, state, input)
    ├── DamagedChunkError(RuntimeError)  a sweep chunk file changed after it was checked
    ├── SweepFailed(RuntimeError)        every configuration of a sweep failed (``flexred sweep`` exits 1)
    ├── OutputError(OSError)             an output cannot be written (flexred.output)
    └── OutputBusyError(RuntimeError)    another process writes the same output
        └── SweepBusyError               another sweep works on the same output

The modules that raise them import them from here (and keep them importable under their old
names, e.g. ``flexred.output.OutputError``).

Examples
--------
>>> from flexred.errors import FlexredValueError, ParameterError
>>> issubclass(FlexredValueError, ValueError) and issubclass(ParameterError, FlexredValueError)
True
"""

from __future__ import annotations

__all__ = [
    "FlexredError",
    "FlexredValueError",
    "FlexredTypeError",
    "DimensionError",
    "NonFiniteError",
    "StabilityError",
    "MinimalityError",
    "ParameterError",
    "DampingFitError",
    "EquilibriumError",
    "GravityFitError",
    "CacheError",
    "BoundViolationError",
    "CompilerUnavailableError",
    "SweepMismatchError",
    "IntegrationError",
    "ModesNotCertifiedError",
    "ToleranceNotMetError",
    "UrdfError",
    "DamagedChunkError",
    "SweepFailed",
    "OutputError",
    "OutputBusyError",
    "SweepBusyError",
]


class FlexredError(Exception):
    """Base class of every error raised on purpose by flexred."""


class FlexredValueError(FlexredError, ValueError):
    """An argument has the right type but a value that is not allowed."""


class FlexredTypeError(FlexredError, TypeError):
    """An argument has a type that is not allowed."""


class DimensionError(FlexredValueError):
    """Arrays whose shapes do not fit together (e.g. ``B`` with a wrong number of rows)."""


class NonFiniteError(FlexredValueError):
    """An array or scalar argument contains NaN or infinity."""


class StabilityError(FlexredValueError):
    """A system is not (or is not made) asymptotically stable where that is required."""


class MinimalityError(FlexredValueError):
    """A (shifted) system is not minimal: some Hankel singular values vanish."""


class ParameterError(FlexredValueError):
    """A physical parameter set is incomplete, has unknown names or invalid values."""


class SweepMismatchError(FlexredValueError):
    """An existing sweep output file belongs to a different sweep and is not mixed with."""


class ModesNotCertifiedError(FlexredValueError):
    """The computed modes could not be certified complete (count of eigenvalues and found pairs disagree)."""


class ToleranceNotMetError(FlexredValueError):
    """No allowed order meets the asked tolerance (the message says the best reached and where)."""


class UrdfError(FlexredValueError):
    """A URDF robot flexred cannot take: a missing inertia, a loop, an unsupported joint, an unknown link (named)."""


class DampingFitError(FlexredValueError):
    """The affine fit of modal damping is worse than the accepted error (the message gives both)."""


class EquilibriumError(FlexredValueError):
    """No static equilibrium found at a configuration (the message names the configuration and the residual)."""


class GravityFitError(FlexredValueError):
    """The affine fit of a gravity-loaded arm's ``M``, ``K`` or equilibrium over a box exceeds its tolerance."""


class CacheError(FlexredError, RuntimeError):
    """A generated-code cache entry could not be written or rebuilt."""


class BoundViolationError(FlexredError, RuntimeError):
    """A measured error exceeds a proven error bound (a defect of flexred: the bound or the measurement is wrong)."""


class CompilerUnavailableError(CacheError):
    """No C compiler was found, so compiled C evaluation is unavailable (the SX path still works)."""


class IntegrationError(FlexredError, RuntimeError):
    """A time integration failed; ``time``, ``state`` and ``input`` say where (never a NaN trajectory)."""

    def __init__(self, message: str, *, time: float | None = None, state=None, input=None):
        super().__init__(message)
        self.time = time
        self.state = state
        self.input = input


class DamagedChunkError(FlexredError, RuntimeError):
    """A chunk file changed after it was checked (its SHA-256 no longer matches)."""


class SweepFailed(FlexredError, RuntimeError):
    """Every configuration of the sweep failed (exit status 1)."""


class OutputError(FlexredError, OSError):
    """An output cannot be written (one line: what, where and why)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "output error"


class OutputBusyError(FlexredError, RuntimeError):
    """Another process is writing the same output."""


class SweepBusyError(OutputBusyError):
    """Another sweep is working on the same output."""
