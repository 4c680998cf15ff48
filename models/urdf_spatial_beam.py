r"""The spatial part of a URDF flexible link: out-of-plane bending and torsion (used by :mod:`flexred.models.urdf_energies`).

In the beam's frame (``e_x`` along the link, ``e_b`` the in-plane bending direction, ``n = e_x ×
e_b``; body-frame velocity ``A = v`` and angular velocity ``ω`` of the root), a point of the
centre line at ``s`` is at ``(s + u) e_x + w e_b + v_o n`` with the out-of-plane deflection
:math:`v_o(s) = \sum_k φ^o_k(s) γ_k` (clamped shapes, :class:`BeamModalIntegrals.out_of_plane`
``a_o, b_o, c_o``) and the sections twist by :math:`φ(s) = \sum_k χ_k(s) τ_k` about ``e_x``
(:mod:`flexred.models.link_torsion`). With ``B = ω × e_x``, ``C = ω × e_b``, ``D = ω × n`` and
``X = ∫ρ φ φ^{oT}`` the kinetic energy gains

.. math::

    2T_o = 2(a_oᵀγ) A·D + 2(b_oᵀγ) B·D + (γᵀc_oγ) D·D + 2(δᵀXγ) C·D
         + 2(a_oᵀ\dotγ) A·n + 2(b_oᵀ\dotγ) B·n + 2(γᵀc_o\dotγ) D·n + \dotγᵀc_o\dotγ
         + 2(δᵀX\dotγ) C·n + 2(γᵀXᵀ\dotδ) D·e_b,

    2T_t = ∫ρI_p\,(ω·e_x + \dotφ)^2 = I_p (ω·e_x)^2 + 2 (ω·e_x)(m_tᵀ\dotτ) + \dotτᵀ M_t \dotτ,

the strain energy ``½ γᵀK_oγ + ½ τᵀK_tτ``, and the foreshortening ``u = -½∫(w'² + v_o'²)`` the
out-of-plane share. The sections' rotary inertia about the bending axes is neglected (Euler–Bernoulli).
The tip is moved by ``v_o(L) n`` and turned, to first order, by ``-v_o'(L)`` about ``e_b`` and
``φ(L)`` about ``e_x`` (after the in-plane slope about ``n``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from flexred.models.urdf_beam import BeamModalIntegrals

__all__ = ["SpatialBeamTerms", "spatial_beam_terms", "tip_body_energy"]


def _num(x: float):
    x = float(x)
    if abs(x) < 1e-14:
        return sp.Integer(0)
    if abs(abs(x) - 1.0) < 1e-14:
        return sp.Integer(1 if x > 0 else -1)
    return sp.Float(x)


def _vec(x) -> sp.Matrix:
    return sp.Matrix([_num(v) for v in np.asarray(x, dtype=float).ravel()])


def _dot(x: sp.Matrix, y: sp.Matrix):
    return (x.T * y)[0]


def _quad(A, x, y):
    """``xᵀ A y`` for a numeric ``A`` (an array), term by term (much faster than sympy's matrix products)."""
    A = np.asarray(A, dtype=float)
    return sp.Add(*[_num(A[i, j]) * x[i] * y[j] for i in range(A.shape[0]) for j in range(A.shape[1]) if A[i, j] != 0])


def _rotation(axis: sp.Matrix, angle) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    K = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return sp.eye(3) + s * K + (1 - c) * (K * K)


@dataclass(frozen=True)
class SpatialBeamTerms:
    """What the out-of-plane bending and the twist add to a flexible URDF link (sympy).

    Attributes
    ----------
    coordinates, velocities : tuple of sympy.Symbol
        ``<link>_v..`` [m or rad] then ``<link>_t..`` [rad], and their rates.
    T, U_elastic : sympy.Expr
        The terms ``T_o + T_t`` and the strain energy [J].
    u_mean, u_moment, u_mean_rate, u_tip, u_tip_rate : sympy.Expr
        The out-of-plane share of ``∫ρu``, ``∫ρ s u``, ``∫ρu̇``, ``u(L)``, ``u̇(L)``.
    mean_offset : sympy.Matrix, shape (3, 1)
        ``(a_oᵀγ) n``: the shift of the beam's first mass moment [kg m].
    tip_offset, tip_offset_rate : sympy.Matrix, shape (3, 1)
        ``v_o(L) n`` [m] and its rate.
    tip_turn_rate : sympy.Matrix, shape (3, 1)
        ``-v̇_o'(L) e_b + φ̇(L) e_x`` [rad/s].
    tip_turn : sympy.Matrix, shape (3, 3)
        ``Rot(e_b, -v_o'(L)) Rot(e_x, φ(L))``, applied after the in-plane slope's rotation.
    """

    coordinates: tuple
    velocities: tuple
    T: sp.Expr
    U_elastic: sp.Expr
    u_mean: sp.Expr
    u_moment: sp.Expr
    u_mean_rate: sp.Expr
    u_tip: sp.Expr
    u_tip_rate: sp.Expr
    mean_offset: sp.Matrix
    tip_offset: sp.Matrix
    tip_offset_rate: sp.Matrix
    tip_turn_rate: sp.Matrix
    tip_turn: sp.Matrix


def spatial_beam_terms(beam: BeamModalIntegrals, link: str, v, w, axes, dv, ddv) -> SpatialBeamTerms:
    """The terms of the module docstring for ``beam`` (named ``link``) at body-frame velocities ``v``, ``w``.

    Parameters
    ----------
    beam : BeamModalIntegrals
        With ``out_of_plane`` and/or the twist integrals (or a polar tip inertia only).
    link : str
        The URDF link (prefix of the coordinates).
    v, w : sympy.Matrix, shape (3, 1)
        The root frame's velocity [m/s] and angular velocity [rad/s] in its own axes.
    axes : tuple of sympy.Matrix
        ``(e_x, e_b, n)`` in the root frame.
    dv, ddv : sympy.Matrix, shape (n, 1)
        The in-plane coordinates and rates.
    """
    ex, eb, n_axis = axes
    zero, zv = sp.Integer(0), sp.zeros(3, 1)
    coords, rates = [], []
    T = U = u_mean = u_moment = u_mean_d = u_tip = u_tip_d = zero
    mean_offset, tip_offset, tip_offset_d, turn_rate, turn = zv, zv, zv, zv, sp.eye(3)
    A, B, C, D = v, w.cross(ex), w.cross(eb), w.cross(n_axis)
    out = beam.out_of_plane
    if out is not None:
        g = [sp.Symbol(f"{link}_{label}", real=True) for label in out.labels]
        gd = [sp.Symbol(f"{link}_{label}_dot", real=True) for label in out.labels]
        coords, rates = coords + g, rates + gd
        gv, gdv = sp.Matrix(g), sp.Matrix(gd)
        ao, bo, co, X = _vec(out.a), _vec(out.b), out.c, beam.cross_mass
        a_g, b_g = _dot(ao, gv), _dot(bo, gv)
        T += sp.Rational(1, 2) * (
            2 * a_g * _dot(A, D) + 2 * b_g * _dot(B, D) + _quad(co, gv, gv) * _dot(D, D) + 2 * _quad(X, dv, gv) * _dot(C, D)
            + 2 * _dot(ao, gdv) * _dot(A, n_axis) + 2 * _dot(bo, gdv) * _dot(B, n_axis)
            + 2 * _quad(co, gv, gdv) * _dot(D, n_axis) + _quad(co, gdv, gdv)
            + 2 * _quad(X, dv, gdv) * _dot(C, n_axis) + 2 * _quad(X, ddv, gv) * _dot(D, eb)
        )  # fmt: skip
        U += sp.Rational(1, 2) * _quad(out.stiffness, gv, gv)
        if out.foreshortening:
            S0, S1, SL = out.shortening_mean, out.shortening_moment, out.shortening_tip
            u_mean, u_moment, u_mean_d = -_quad(S0, gv, gv) / 2, -_quad(S1, gv, gv) / 2, -_quad(S0, gv, gdv)
            u_tip, u_tip_d = -_quad(SL, gv, gv) / 2, -_quad(SL, gv, gdv)
        mean_offset = a_g * n_axis
        tip, slope = _vec(out.tip_deflection), _vec(out.tip_slope)
        tip_offset, tip_offset_d = _dot(tip, gv) * n_axis, _dot(tip, gdv) * n_axis
        turn_rate = turn_rate - _dot(slope, gdv) * eb
        turn = turn * _rotation(eb, -_dot(slope, gv))
    if beam.twist_mass is not None:
        t = [sp.Symbol(f"{link}_{label}", real=True) for label in beam.twist_labels]
        td = [sp.Symbol(f"{link}_{label}_dot", real=True) for label in beam.twist_labels]
        coords, rates = coords + t, rates + td
        tv, tdv = sp.Matrix(t), sp.Matrix(td)
        spin = _dot(w, ex)
        T += sp.Rational(1, 2) * (
            _num(beam.polar_inertia) * spin**2 + 2 * spin * _dot(_vec(beam.twist_mean), tdv)
            + _quad(beam.twist_mass, tdv, tdv)
        )  # fmt: skip
        U += sp.Rational(1, 2) * _quad(beam.twist_stiffness, tv, tv)
        tip = _vec(beam.twist_tip)
        turn_rate = turn_rate + _dot(tip, tdv) * ex
        turn = turn * _rotation(ex, _dot(tip, tv))
    return SpatialBeamTerms(tuple(coords), tuple(rates), T, U, u_mean, u_moment, u_mean_d, u_tip, u_tip_d,
                            mean_offset, tip_offset, tip_offset_d, turn_rate, turn)  # fmt: skip


def tip_body_energy(beam: BeamModalIntegrals, v_tip, w_tip, axes) -> sp.Expr:
    """The tip body's kinetic energy [J]: ``½ m |v_tip|²`` and its rotary inertia, at the tip's velocities.

    ``tip_inertia`` acts about ``n`` (and about ``e_b`` too when the link bends out of its plane:
    a body symmetric about the axis), ``tip_polar_inertia`` about ``e_x``.
    """
    ex, eb, n_axis = axes
    T = _num(beam.tip_mass) * _dot(v_tip, v_tip) + _num(beam.tip_inertia) * _dot(n_axis, w_tip) ** 2
    if beam.out_of_plane is not None:
        T += _num(beam.tip_inertia) * _dot(eb, w_tip) ** 2
    if beam.tip_polar_inertia:
        T += _num(beam.tip_polar_inertia) * _dot(ex, w_tip) ** 2
    return sp.Rational(1, 2) * T
