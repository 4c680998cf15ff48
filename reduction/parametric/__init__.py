"""Parametric reduced models valid over a box of joint angles, in one set of coordinates (issue 10).

Public API
----------
build_parametric(model, box, *, order=None, tol=None, ...) -> ParametricBuild
    Build and validate (:mod:`~flexred.reduction.parametric.build`).
ParametricROM
    The reduced model: ``matrices(theta)``, ``statespace(theta)``, ``save``/``load``.
AngleBox, parse_angle_spec, ExtrapolationWarning
    The box of angles (:mod:`~flexred.reduction.parametric.box`).
export_casadi, load_export
    casadi Functions for MPC (:mod:`~flexred.reduction.parametric.export`).
EquilibriumMap
    A gravity-loaded arm's ``e*(θ)``, ``τ*(θ)``, ``q*(θ)`` (``ParametricROM.equilibrium``; the model is of
    the deviations from it: :mod:`~flexred.reduction.parametric.gravity`).

See docs/lpv.md.
"""

from flexred.reduction.parametric.box import AngleBox, ExtrapolationWarning, parse_angle_spec
from flexred.reduction.parametric.build import (
    METHODS,
    ParametricBuild,
    ToleranceNotMetError,
    ValidationReport,
    build_parametric,
)
from flexred.reduction.parametric.equilibrium import EquilibriumMap
from flexred.reduction.parametric.export import export_casadi, load_export
from flexred.reduction.parametric.rom import ParametricROM, ReducedMatrices

__all__ = [
    "AngleBox",
    "ExtrapolationWarning",
    "parse_angle_spec",
    "build_parametric",
    "ParametricBuild",
    "ValidationReport",
    "ToleranceNotMetError",
    "METHODS",
    "ParametricROM",
    "ReducedMatrices",
    "export_casadi",
    "load_export",
    "EquilibriumMap",
]
