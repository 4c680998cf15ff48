r"""The two-link arm under gravity (:mod:`flexred.models.gravity_examples`) ready for a closed loop.

:func:`sensed_gravity_two_link` is :func:`~flexred.models.gravity_examples.gravity_two_link` with the joint
angles among its outputs (the encoders a controller reads: ``q1``, ``q2`` [rad], then ``tip_deflection``
[m]); :func:`gravity_two_link_plant` is its nonlinear plant (the same energies, gravity, damping) with joint
friction, for :func:`flexred.reduction.control.slew.nonlinear_slew` and ``flexred closedloop --plant``.

Examples
--------
>>> arm = sensed_gravity_two_link(n_modes=1)
>>> arm.outputs
('q1', 'q2', 'tip_deflection')
"""

from __future__ import annotations

import functools

from flexred.models.gravity import STANDARD_GRAVITY

__all__ = ["sensed_gravity_two_link", "gravity_two_link_plant"]

GRAVITY = (0.0, -STANDARD_GRAVITY, 0.0)


def _energies(n_modes: int, foreshortening: bool):
    from flexred.models.gravity_examples import gravity_two_link_energies

    T, U, qs, qds, P, outputs = gravity_two_link_energies(n_modes, foreshortening)
    sensed = {"q1": qs[0], "q2": qs[1], "tip_deflection": outputs["tip_deflection"]}
    return T, U, qs, qds, P, sensed


@functools.lru_cache(maxsize=4)
def sensed_gravity_two_link(n_modes: int = 1, foreshortening: bool = False, damping=None):
    """The two-link arm in a vertical plane (link 2 flexible), outputs ``q1``, ``q2`` [rad], ``tip_deflection`` [m].

    Parameters
    ----------
    n_modes, foreshortening
        As :func:`flexred.models.gravity_examples.gravity_two_link`.
    damping : tuple, optional
        ``("rayleigh", alpha, beta)`` (hashable, for the cache) or None.

    Returns
    -------
    ArmModel
        Named ``gravity_two_link_sensed``, gravity ``(0, -9.80665, 0)`` m/s², SI units.
    """
    from flexred.models.arm.model import ArmModel
    from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS

    T, U, qs, qds, P, outputs = _energies(n_modes, foreshortening)
    units = {"time": "s", "coordinates": {c.name: ("rad" if c in qs[:2] else "m") for c in qs}, "inputs": "N m",
             "outputs": {"q1": "rad", "q2": "rad", "tip_deflection": "m"}}  # fmt: skip
    return ArmModel.from_energies(
        T, U, coordinates=qs, velocities=qds, angles=qs[:2], inputs={"tau1": qs[0], "tau2": qs[1]}, outputs=outputs,
        parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}, units=units, gravity=GRAVITY,
        damping=None if damping is None else {damping[0]: tuple(damping[1:])}, name="gravity_two_link_sensed",
        description=f"two links in a vertical plane, link 2 flexible ({n_modes} assumed modes), joint angles measured",
    )  # fmt: skip


def gravity_two_link_plant(n_modes: int = 1, foreshortening: bool = False, damping=None, friction=None, gravity=True):
    """The nonlinear plant of :func:`sensed_gravity_two_link` (same energies and damping) with joint friction.

    Parameters
    ----------
    damping : tuple, optional
        As :func:`sensed_gravity_two_link`.
    friction : mapping, optional
        ``{"tau1": JointFriction | {"viscous", "coulomb", "velocity_scale"}, ...}``
        (:mod:`flexred.models.plant_gravity`).
    gravity : bool
        False: the same arm without gravity (the potential's gravity symbols set to zero).

    Returns
    -------
    NonlinearPlant
    """
    import sympy as sp

    from flexred.models.gravity import GRAVITY_SYMBOLS
    from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS
    from flexred.models.nonlinear import nonlinear_plant_from_arm_energies

    T, U, qs, qds, P, outputs = _energies(n_modes, foreshortening)
    if not gravity:
        U = sp.sympify(U).xreplace({s: 0 for s in GRAVITY_SYMBOLS})
    return nonlinear_plant_from_arm_energies(
        T, U, coordinates=qs, velocities=qds, angles=qs[:2], inputs={"tau1": qs[0], "tau2": qs[1]},
        parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}, outputs=outputs,
        damping=None if damping is None else {damping[0]: tuple(damping[1:])}, gravity=GRAVITY if gravity else None,
        friction=friction, compile=False, name="gravity_two_link_plant",
    )  # fmt: skip
