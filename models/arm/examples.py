r"""Small example arms for the tutorial (``docs/own-arm.md``) and the tests: a planar two-link arm
with one flexible mode per link (elastic joints, SI units, tip-position sensors).

The arm moves in a horizontal plane (no gravity). Link ``i`` has mass ``m_i``, centre of mass
at ``lc_i`` from its joint and inertia ``I_i`` about its centre; joint ``i`` is driven by a
motor of rotor inertia ``Jm_i`` through a gear of ratio ``n_i`` and a torsional spring of
stiffness ``k_i`` between the gear output and the link (Spong's elastic-joint model). The
coordinates are the link angles ``q1, q2`` (the configuration) and the joint deflections
``d1, d2`` (gear output minus link angle):

.. math::

    T = \tfrac12 m_1 |\dot p_{c1}|^2 + \tfrac12 I_1 \dot q_1^2 + \tfrac12 m_2 |\dot p_{c2}|^2
        + \tfrac12 I_2 (\dot q_1 + \dot q_2)^2
        + \tfrac12 n_1^2 J_{m1} (\dot q_1 + \dot d_1)^2 + \tfrac12 n_2^2 J_{m2} (\dot q_2 + \dot d_2)^2,
    \qquad U = \tfrac12 k_1 d_1^2 + \tfrac12 k_2 d_2^2 .

The motor torque ``τ_i`` (at the gear output, N m) does work on ``q_i + d_i``: its generalized
force direction is ``q_i + d_i``. The sensors are the tip position in the base frame
``x = l_1 cos q_1 + l_2 cos(q_1 + q_2)``, ``y = l_1 sin q_1 + l_2 sin(q_1 + q_2)`` [m], so
``C`` depends on the configuration.

The same arm in affine form, ``M(q_2) = M_0 + \cos q_2\, M_1`` (constant ``M_0``, ``M_1`` at the
default parameters), is :func:`elastic_two_link_matrices`.

Examples
--------
>>> arm = elastic_two_link()
>>> arm.coordinates, arm.inputs, arm.outputs, arm.units.time
(('q1', 'q2', 'd1', 'd2'), ('tau1', 'tau2'), ('tip_x', 'tip_y'), 's')
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

__all__ = ["ELASTIC_TWO_LINK_DEFAULTS", "elastic_two_link", "elastic_two_link_energies", "elastic_two_link_matrices"]

#: SI defaults: lengths [m], masses [kg], inertias [kg m²], stiffnesses [N m/rad], gear ratios [1]
ELASTIC_TWO_LINK_DEFAULTS = {
    "l1": 0.5, "lc1": 0.25, "lc2": 0.25, "l2": 0.5, "m1": 2.0, "m2": 1.0,
    "I1": 2.0 * 0.5**2 / 12, "I2": 1.0 * 0.5**2 / 12, "Jm1": 2e-5, "Jm2": 1e-5, "n1": 100.0, "n2": 100.0,
    "k1": 800.0, "k2": 400.0,
}  # fmt: skip

_UNITS = {
    "time": "s",
    "coordinates": {"q1": "rad", "q2": "rad", "d1": "rad", "d2": "rad"},
    "inputs": "N m",
    "outputs": "m",
    "parameters": {"l1": "m", "lc1": "m", "lc2": "m", "l2": "m", "m1": "kg", "m2": "kg", "I1": "kg m^2",
                   "I2": "kg m^2", "Jm1": "kg m^2", "Jm2": "kg m^2", "n1": "1", "n2": "1", "k1": "N m/rad",
                   "k2": "N m/rad"},
}  # fmt: skip


def _symbols():
    q1, q2, d1, d2 = sp.symbols("q1 q2 d1 d2", real=True)
    qd = sp.symbols("q1_dot q2_dot d1_dot d2_dot", real=True)
    P = {n: sp.Symbol(n, positive=True) for n in ELASTIC_TWO_LINK_DEFAULTS}
    return (q1, q2, d1, d2), qd, P


def elastic_two_link_energies():
    """``(T, U, coordinates, velocities, parameters {name: symbol}, (tip_x, tip_y))`` of the arm (sympy)."""
    (q1, q2, d1, d2), (q1d, q2d, d1d, d2d), P = _symbols()
    qs = [q1, q2, d1, d2]
    qds = [q1d, q2d, d1d, d2d]

    def velocity(p):
        return p.jacobian(qs) * sp.Matrix(qds)

    pc1 = sp.Matrix([P["lc1"] * sp.cos(q1), P["lc1"] * sp.sin(q1)])
    pc2 = sp.Matrix(
        [P["l1"] * sp.cos(q1) + P["lc2"] * sp.cos(q1 + q2), P["l1"] * sp.sin(q1) + P["lc2"] * sp.sin(q1 + q2)]
    )
    v1, v2 = velocity(pc1), velocity(pc2)
    half = sp.Rational(1, 2)
    T = (half * P["m1"] * (v1.T * v1)[0] + half * P["I1"] * q1d**2 + half * P["m2"] * (v2.T * v2)[0]
         + half * P["I2"] * (q1d + q2d) ** 2 + half * P["n1"] ** 2 * P["Jm1"] * (q1d + d1d) ** 2
         + half * P["n2"] ** 2 * P["Jm2"] * (q2d + d2d) ** 2)  # fmt: skip
    U = half * P["k1"] * d1**2 + half * P["k2"] * d2**2
    tip = (P["l1"] * sp.cos(q1) + P["l2"] * sp.cos(q1 + q2), P["l1"] * sp.sin(q1) + P["l2"] * sp.sin(q1 + q2))
    return T, U, qs, qds, P, tip


@functools.lru_cache(maxsize=4)
def elastic_two_link(name: str = "elastic_two_link"):
    """The elastic-joint planar two-link arm from its energies (SI units, tip-position sensors).

    Returns
    -------
    ArmModel
        Coordinates ``q1, q2, d1, d2`` [rad], inputs ``tau1, tau2`` [N m], outputs ``tip_x,
        tip_y`` [m], angles ``q1, q2``, parameters :data:`ELASTIC_TWO_LINK_DEFAULTS`.
    """
    from flexred.models.arm.model import ArmModel

    T, U, qs, qds, P, tip = elastic_two_link_energies()
    q1, q2, d1, d2 = qs
    return ArmModel.from_energies(
        T, U, coordinates=qs, velocities=qds, angles=[q1, q2],
        inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},
        outputs={"tip_x": tip[0], "tip_y": tip[1]},
        parameters={P[n]: v for n, v in ELASTIC_TWO_LINK_DEFAULTS.items()}, units=_UNITS, name=name,
        description="planar two-link arm with elastic joints (one flexible mode per link)",
    )  # fmt: skip


def elastic_two_link_matrices(name: str = "elastic_two_link_affine"):
    """The same arm from matrices in affine form ``M = M_0 + cos(q2) M_1`` (numeric, default parameters).

    ``M_0``, ``M_1``, ``K`` are written out from the textbook formulas (not from the energies);
    ``C(q1, q2)`` is the Jacobian of the tip position, ``[∂(x, y)/∂(q1, q2), 0]``.
    """
    from flexred.models.arm.model import ArmModel

    p = ELASTIC_TWO_LINK_DEFAULTS
    q1, q2 = sp.symbols("q1 q2", real=True)
    J1, J2 = p["n1"] ** 2 * p["Jm1"], p["n2"] ** 2 * p["Jm2"]
    a = p["m1"] * p["lc1"] ** 2 + p["I1"] + p["m2"] * (p["l1"] ** 2 + p["lc2"] ** 2) + p["I2"]
    b = p["m2"] * p["l1"] * p["lc2"]
    c = p["m2"] * p["lc2"] ** 2 + p["I2"]
    M0 = np.array([[a + J1, c, J1, 0.0], [c, c + J2, 0.0, J2], [J1, 0.0, J1, 0.0], [0.0, J2, 0.0, J2]])
    M1 = np.array([[2 * b, b, 0, 0], [b, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=float)
    K = np.diag([0.0, 0.0, p["k1"], p["k2"]])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    l1, l2 = p["l1"], p["l2"]
    C = sp.Matrix([[-l1 * sp.sin(q1) - l2 * sp.sin(q1 + q2), -l2 * sp.sin(q1 + q2), 0, 0],
                   [l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2), l2 * sp.cos(q1 + q2), 0, 0]])  # fmt: skip
    return ArmModel.from_matrices(
        [(1, M0), (sp.cos(q2), M1)], K, B, C, angles=[q1, q2], coordinates=("q1", "q2", "d1", "d2"),
        inputs=("tau1", "tau2"), outputs=("tip_x", "tip_y"),
        units={k: v for k, v in _UNITS.items() if k != "parameters"}, name=name,
        description="planar two-link elastic-joint arm, affine form at the default parameters",
    )  # fmt: skip
