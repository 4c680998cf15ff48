"""The report's nonlinear manipulator plant with structural damping (``flexred closedloop --modal-damping``).

:func:`flexred.models.nonlinear.nonlinear_plant` is undamped. :func:`damped_nonlinear_plant` builds the
same plant (energies of eqs. 6-7, the same condensation and outputs) with the damping force
``-D(a) ȧ`` of :func:`flexred.models.nonlinear.nonlinear_plant_from_energies`: Rayleigh
``D = α M(a) + β K(a)`` or modal ``D = M Φ_f diag(2 ζ ω_i) Φ_fᵀ M`` from the modes at the *current*
configuration, the meaning the linear built-in models get from the same options.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["damped_nonlinear_plant"]


def damped_nonlinear_plant(damping, *, compile: bool | None = None):
    """The manipulator's :class:`~flexred.models.nonlinear.NonlinearPlant` (default physical parameters,
    normalized time) with ``damping`` (:class:`~flexred.models.arm.spec.Damping`; None: undamped).

    Building it takes about half a minute the first time (the modal damping's eigen-decomposition
    is part of the casadi expression); the result is cached per damping.
    """
    from flexred.models.arm.spec import damping_spec
    from flexred.models.nonlinear import nonlinear_plant

    spec = damping_spec(damping)
    if spec is None:
        return nonlinear_plant(compile=compile)
    return _plant(spec.kind, spec.alpha, spec.beta, tuple(spec.ratios), compile)


@functools.lru_cache(maxsize=4)
def _plant(kind: str, alpha: float, beta: float, ratios: tuple, compile):
    import sympy as sp

    from flexred.models.manipulator.condense import default_coordinate_change
    from flexred.models.manipulator.energies import default_energies
    from flexred.models.manipulator.parameters import DEFAULT_PHYSICAL
    from flexred.models.nonlinear import manipulator_outputs, nonlinear_plant_from_energies

    e = default_energies()
    change = default_coordinate_change(e)
    by_name = {s.name: s for s in e.coordinates}
    a_syms = [by_name.get(n, sp.Symbol(n, real=True)) for n in change.retained]
    c_syms = [by_name[n] for n in change.condensed]
    others = [s for s in e.coordinates if s not in a_syms and s not in c_syms]
    (solution,) = sp.solve([d - s for d, s in zip(change.definitions, a_syms)], others, dict=True)
    units = tuple("rad" if n.startswith("theta") else "1" for n in change.retained)
    damping = {"rayleigh": (alpha, beta)} if kind == "rayleigh" else {"modal": ratios}
    return nonlinear_plant_from_energies(
        e.T, e.U, e.coordinates, e.velocities, e.parameters, np.array(DEFAULT_PHYSICAL.values, dtype=float), e.inputs,
        e.generalized_forces, angles=("theta1", "theta2", "theta3"), outputs=manipulator_outputs(e), retained=a_syms,
        condensed=c_syms, coordinate_map=solution, coordinate_units=units, damping=damping,
        name=f"manipulator_{kind}_damped", compile=compile,
    )
