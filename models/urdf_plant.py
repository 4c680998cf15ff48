r"""The nonlinear plant of a URDF robot: the energies of :func:`flexred.models.urdf.urdf_energies` (the same
chain, flexible links and gravity as :meth:`flexred.models.arm.ArmModel.from_urdf`) through
:func:`flexred.models.nonlinear.nonlinear_plant_from_arm_energies`, with the arm's damping and joint friction.

So ``ArmModel.from_urdf(urdf, ...)`` is the linearization of ``urdf_plant(urdf, ...)`` about its static
equilibrium (under gravity) at every configuration, and ``flexred closedloop --model robot.urdf`` slews this
plant when no ``--plant`` is given.
"""

from __future__ import annotations

__all__ = ["urdf_plant"]


def urdf_plant(urdf, *, flexible=None, joints=None, locked=None, gravity=None, base=None, tip=None,
               outputs=("tip_x", "tip_y", "tip_z"), damping=None, friction=None, name: str | None = None):  # fmt: skip
    """The nonlinear plant of the URDF robot that :meth:`~flexred.models.arm.ArmModel.from_urdf` linearizes.

    Parameters
    ----------
    urdf, flexible, joints, locked, gravity, base, tip, outputs, damping
        As :meth:`flexred.models.arm.ArmModel.from_urdf` (``damping``: give the arm's, ``arm.damping``
        as ``{"rayleigh": (alpha, beta)}`` or ``{"modal": ratios}``).
    friction : mapping, optional
        Joint viscous and smoothed Coulomb friction per input ``tau_<joint>``
        (:mod:`flexred.models.plant_gravity`).
    name : str, optional
        Default ``<robot>_plant``.

    Returns
    -------
    NonlinearPlant
        Coordinates, inputs and outputs named as the arm's; with gravity it starts at the static
        equilibrium (:meth:`~flexred.models.nonlinear.NonlinearPlant.equilibrium`).

    Raises
    ------
    FlexredValueError
        As ``from_urdf`` (each naming the element); outputs not among the chain's.
    """
    import numpy as np

    from flexred.errors import FlexredValueError
    from flexred.models.nonlinear import nonlinear_plant_from_arm_energies
    from flexred.models.urdf import urdf_energies

    E = urdf_energies(urdf, base=base, tip=tip, flexible=flexible, joints=joints, locked=locked, gravity=gravity,
                      symbolic_gravity=True)  # fmt: skip
    if isinstance(outputs, str) or not outputs or any(o not in E.outputs for o in outputs):
        raise FlexredValueError(f"outputs = {outputs!r} must be distinct names among {list(E.outputs)}")
    loaded = bool(np.any(E.gravity != 0))
    U = E.U
    if not loaded:  # no gravity: the potential's gravity symbols are zero
        from flexred.models.gravity import GRAVITY_SYMBOLS

        U = U.xreplace({s: 0 for s in GRAVITY_SYMBOLS})
    return nonlinear_plant_from_arm_energies(
        E.T, U, coordinates=E.coordinates, velocities=E.velocities, angles=E.angles, inputs=E.inputs,
        outputs={o: E.outputs[o] for o in outputs}, parameters={}, damping=damping, compile=False,
        gravity=tuple(E.gravity) if loaded else None, friction=friction,
        name=f"{E.robot_name}_plant" if name is None else name,
    )  # fmt: skip
