r"""An example arm on the ground: two links in a vertical plane, link 2 flexible (assumed modes), SI units.

Link 1 is rigid (length ``l1``, mass ``m1``, uniform), turned by the hub torque ``tau1`` about the
base (inertia ``Jh1``); at its end sits the motor of joint 2 (mass ``mh2``, inertia ``Jh2``) with the
hub torque ``tau2``. Link 2 is a uniform Euler–Bernoulli beam (length ``l2``, mass ``m2``, bending
stiffness ``EI2``) clamped to the hub of joint 2, with a tip payload ``mp``. Its transverse
deflection is ``w(x) = Σ_i e_i (x/l2)^(i+1)`` (``i = 1..n_modes``: admissible clamped-free
polynomials; ``w(l2) = Σ e_i`` is the tip deflection). Coordinates: ``q1`` (link 1 from the x axis),
``q2`` (link 2 relative to link 1) [rad] and ``e1..en`` [m]; the base frame's y axis points up,
gravity ``(0, -g, 0)``.

A point at ``x`` on link 2 is at ``p(x) = p_J2 + (x - s(x)) u + w(x) n`` with ``u``, ``n`` the unit
vectors along and across the undeformed link; ``s(x) = ½ ∫_0^x w'² dξ`` is the foreshortening
(``foreshortening=True``, so that the axial component of gravity changes the bending stiffness),
else 0 (the deflection linear in ``e``: gravity loads the link but does not stiffen it).

.. math::

    T = \tfrac12 (J_{h1} + m_1 l_1^2/3) \dot q_1^2 + \tfrac12 m_{h2} |\dot p_{J2}|^2
        + \tfrac12 J_{h2} (\dot q_1 + \dot q_2)^2 + \tfrac12 \rho \int_0^{l_2} |\dot p(x)|^2 dx
        + \tfrac12 m_p |\dot p(l_2)|^2,
    \qquad
    U = \tfrac12 EI_2 \int_0^{l_2} w''^2 dx - g·\Big(m_1 p_{c1} + m_{h2} p_{J2} + \rho \int_0^{l_2} p\, dx + m_p p(l_2)\Big).

With these polynomial modes the static deflection of link 2 horizontal under its own weight
(``mp = 0``) is ``ρ g l2⁴/(8 EI2)`` exactly from three modes on (the exact deflection is a quartic).

Examples
--------
>>> arm = gravity_two_link(n_modes=1)
>>> arm.coordinates, arm.inputs, arm.equilibrium.gravity.vector
(('q1', 'q2', 'e1'), ('tau1', 'tau2'), (0.0, -9.80665, 0.0))
"""

from __future__ import annotations

import functools

import sympy as sp

from flexred.models.gravity import STANDARD_GRAVITY, gravity_potential

__all__ = ["GRAVITY_TWO_LINK_DEFAULTS", "gravity_two_link", "gravity_two_link_energies"]

#: SI defaults: lengths [m], masses [kg], inertias [kg m²], bending stiffness [N m²]
GRAVITY_TWO_LINK_DEFAULTS = {
    "l1": 0.5, "m1": 2.0, "Jh1": 0.01, "mh2": 1.0, "Jh2": 0.005, "l2": 0.8, "m2": 0.6, "EI2": 20.0, "mp": 0.2,
}  # fmt: skip

_PARAMETER_UNITS = {"l1": "m", "m1": "kg", "Jh1": "kg m^2", "mh2": "kg", "Jh2": "kg m^2", "l2": "m", "m2": "kg",
                    "EI2": "N m^2", "mp": "kg"}  # fmt: skip


def _integrate(expr, x, length):
    """``∫_0^length expr dx`` of a polynomial in ``x`` (coefficients any sympy expressions)."""
    poly = sp.Poly(sp.expand(expr), x)
    antiderivative = poly.integrate()
    return sp.expand(antiderivative.as_expr().subs(x, length))


def gravity_two_link_energies(n_modes: int = 2, foreshortening: bool = False):
    """``(T, U, coordinates, velocities, parameters {name: symbol}, outputs {name: expr})`` (sympy; ``U`` in the
    gravity symbols :data:`flexred.models.gravity.GRAVITY_SYMBOLS`)."""
    from flexred.errors import FlexredValueError

    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or not 1 <= n_modes <= 4:
        raise FlexredValueError(f"n_modes={n_modes!r} must be an integer from 1 to 4")
    P = {
        n: sp.Symbol(n, nonnegative=True) if n == "mp" else sp.Symbol(n, positive=True)
        for n in GRAVITY_TWO_LINK_DEFAULTS
    }
    q1, q2 = sp.symbols("q1 q2", real=True)
    e = list(sp.symbols(f"e1:{n_modes + 1}", real=True))
    q1d, q2d = sp.symbols("q1_dot q2_dot", real=True)
    ed = [sp.Symbol(f"{s.name}_dot", real=True) for s in e]
    x = sp.Symbol("x", real=True)
    l1, l2 = P["l1"], P["l2"]
    rho = P["m2"] / l2
    phi, phid = q1 + q2, q1d + q2d
    w = sum((ei * (x / l2) ** (i + 2) for i, ei in enumerate(e)), sp.Integer(0))
    wd = sum((edi * (x / l2) ** (i + 2) for i, edi in enumerate(ed)), sp.Integer(0))
    w1 = sp.diff(w, x)
    s = _integrate(w1**2, x, x) / 2 if foreshortening else sp.Integer(0)
    sd = sum((sp.diff(s, ei) * edi for ei, edi in zip(e, ed)), sp.Integer(0))
    # velocity of the point x of link 2 in the link frame (u along, n across): p_J2' + A u + C n
    A = -sd - w * phid
    C = (x - s) * phid + wd
    # p_J2' = l1 q1' n1 with n1·u = sin q2, n1·n = cos q2
    half = sp.Rational(1, 2)

    def kinetic_density(A_, C_):
        return (l1 * q1d) ** 2 + 2 * l1 * q1d * (A_ * sp.sin(q2) + C_ * sp.cos(q2)) + A_**2 + C_**2

    T = (half * (P["Jh1"] + P["m1"] * l1**2 / 3) * q1d**2 + half * P["mh2"] * (l1 * q1d) ** 2 + half * P["Jh2"] * phid**2
         + half * rho * _integrate(kinetic_density(A, C), x, l2)
         + half * P["mp"] * kinetic_density(A.subs(x, l2), C.subs(x, l2)))  # fmt: skip
    u = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    n = sp.Matrix([-sp.sin(phi), sp.cos(phi)])
    pJ2 = l1 * sp.Matrix([sp.cos(q1), sp.sin(q1)])
    pc1 = pJ2 / 2

    def point(xv):
        return pJ2 + (xv - s.subs(x, xv)) * u + w.subs(x, xv) * n

    mean_axial = _integrate(x - s, x, l2)  # ∫ (x - s) dx
    mean_transverse = _integrate(w, x, l2)  # ∫ w dx
    link2_moment = l2 * pJ2 + mean_axial * u + mean_transverse * n  # ∫ p dx
    U_el = half * P["EI2"] * _integrate(sp.diff(w, x, 2) ** 2, x, l2)
    U_g = (gravity_potential(P["m1"], pc1) + gravity_potential(P["mh2"], pJ2) + gravity_potential(rho, link2_moment)
           + gravity_potential(P["mp"], point(l2)))  # fmt: skip
    tip = point(l2)
    outputs = {"tip_x": tip[0], "tip_y": tip[1], "tip_deflection": sum(e, sp.Integer(0))}
    return T, sp.expand(U_el + U_g), [q1, q2, *e], [q1d, q2d, *ed], P, outputs


@functools.lru_cache(maxsize=8)
def gravity_two_link(n_modes: int = 2, foreshortening: bool = False, gravity=(0.0, -STANDARD_GRAVITY, 0.0),
                     name: str = "gravity_two_link"):  # fmt: skip
    """The two-link arm in a vertical plane with a flexible link 2 (see the module docstring).

    Parameters
    ----------
    n_modes : int
        Assumed modes of link 2 (1 to 4).
    foreshortening : bool
        Include the axial shortening ``s(x)`` (gravity's geometric stiffness of link 2).
    gravity : tuple
        Free-fall vector in the base frame [m/s²] (y up).
    name : str

    Returns
    -------
    ArmModel
        Angles ``q1, q2``; coordinates ``q1, q2, e1..en``; inputs ``tau1, tau2`` [N m] on ``q1``, ``q2``;
        outputs ``tip_x, tip_y, tip_deflection`` [m]; :attr:`~flexred.models.arm.ArmModel.equilibrium` set.
    """
    from flexred.models.arm.model import ArmModel

    T, U, qs, qds, P, outputs = gravity_two_link_energies(n_modes, foreshortening)
    q1, q2 = qs[:2]
    units = {"time": "s", "coordinates": {c.name: ("rad" if c in (q1, q2) else "m") for c in qs}, "inputs": "N m",
             "outputs": "m", "parameters": _PARAMETER_UNITS}  # fmt: skip
    return ArmModel.from_energies(
        T, U, coordinates=qs, velocities=qds, angles=[q1, q2], inputs={"tau1": q1, "tau2": q2}, outputs=outputs,
        parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}, units=units, name=name, gravity=gravity,
        description=f"two links in a vertical plane, link 2 flexible ({n_modes} assumed modes"
                    f"{', foreshortening' if foreshortening else ''}), gravity {tuple(gravity)} m/s^2",
    )  # fmt: skip
