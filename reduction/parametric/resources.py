"""Memory of a parametric build, estimated before any work (``flexred lpv`` refuses at once).

Before this check, ``flexred lpv --angle theta3=0:180:100000000`` or ``--model fe_arm --elements
100000000`` ran for one to three minutes and was then killed by the kernel's out-of-memory killer
(24 GB resident). :func:`check_lpv_resources` estimates, from the command line alone, the memory
of the largest arrays the build holds and refuses a build that does not fit in the available
memory, with the estimate, as the sweep does (:func:`flexred.reduction.sweep.plan.check_resources`).

The estimate (an upper bound of the order of magnitude, not a measurement):

* the model: ``M``, ``K`` and ``D`` terms, dense ``n x n`` float64, at most :data:`MAX_TERMS` each;
* per grid candidate and per validation configuration: the full model's state matrices
  (``2n x 2n``) and input/output matrices, and the local reduced matrices of the element-wise
  baseline, float64, twice (the arrays and their copies while stacked);
* the interpreter with numpy, scipy, casadi and xarray loaded (:data:`BASE_MEMORY`).
"""

from __future__ import annotations

import math

from flexred.models.errors import FlexredValueError
from flexred.reduction.sweep.plan import available_memory, gib

__all__ = ["BASE_MEMORY", "MAX_TERMS", "check_lpv_resources", "estimate_lpv_memory", "model_size"]

#: memory [bytes] of the interpreter with the libraries loaded
BASE_MEMORY = 300 * 2**20
#: the most affine terms per matrix a model of the package has (for the estimate)
MAX_TERMS = 16
#: coordinates of the generated models (``TANGENTIAL_COORDINATES``, ``RADIAL_COORDINATES``,
#: ``COUPLED_COORDINATES`` of flexred.models.manipulator.condense, which imports sympy and is not
#: imported here; tests/test_output_defects.py checks them); fe_arm: ``2 + 4 N``
GENERATED_COORDINATES = {"tangential": 3, "radial": 4, "coupled": 7, "full13": 13}


def model_size(model, elements: int) -> tuple[int, int, int]:
    """``(n, m, p)``: coordinates (exact), inputs and outputs (upper bounds) of model ``model``
    (a built-in name or an :class:`~flexred.models.arm.ArmModel`, whose sizes are exact)."""
    if not isinstance(model, str):
        return model.n, len(model.inputs), len(model.outputs)
    if model == "fe_arm":
        return 2 + 4 * int(elements), 2, 4
    return GENERATED_COORDINATES.get(model, 13), 3, 6


def estimate_lpv_memory(model: str, elements: int, n_candidates: int, n_validation: int, order: int | None) -> int:
    """Bytes the build of ``flexred lpv`` holds at its peak (see the module docstring)."""
    n, m, p = model_size(model, elements)
    r = 2 * n if order is None else max(2, min(int(order), 2 * n))
    model_bytes = 3 * MAX_TERMS * n * n * 8
    per_configuration = 2 * 8 * ((2 * n) ** 2 + 2 * n * (m + p) + r * r + r * (m + p))
    return BASE_MEMORY + model_bytes + (n_candidates + max(0, n_validation)) * per_configuration


def check_lpv_resources(
    model: str, elements: int, counts: dict[str, int], n_validation: int, order: int | None
) -> None:
    """Refuse, before any work and with the estimate, a build that does not fit in memory.

    Parameters
    ----------
    model : str or ArmModel
        ``radial``, ``tangential``, ``coupled``, ``fe_arm`` or an arm.
    elements : int
        Finite elements per link (fe_arm).
    counts : dict
        Angle name -> number of grid candidates of that angle (``--angle NAME=START:STOP:COUNT``).
    n_validation : int
        Random validation configurations.
    order : int or None
        The requested order (None: ``--tol``, every order may be tried).

    Raises
    ------
    FlexredValueError
        The estimate exceeds the available memory; the message gives both.
    """
    available = available_memory()
    if available is None:
        return
    n_candidates = math.prod(max(1, int(c)) for c in counts.values())
    need = estimate_lpv_memory(model, elements, n_candidates, n_validation, order)
    if need <= available:
        return
    n = model_size(model, elements)[0]
    label = model if isinstance(model, str) else f"arm {model.name!r}"
    grid = " x ".join(f"{c:,}" for c in counts.values())
    what = f"{grid} = {n_candidates:,} grid candidates" if len(counts) > 1 else f"{n_candidates:,} grid candidates"
    raise FlexredValueError(
        f"the build is too large for this machine: the {label} model (n = {n:,} coordinates) with {what} needs about "
        f"{gib(need)} of memory (available: {gib(available)}); use fewer samples per --angle"
        + (" or fewer --elements" if model == "fe_arm" else "")
    )
