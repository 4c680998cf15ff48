"""Kinematics and energies of the 13-coordinate manipulator (report eqs. 6-7, re-derived)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator.energies import (
    COORDINATE_NAMES,
    PHYSICAL_PARAMETER_NAMES,
    cantilever_bending_energy,
    default_energies,
    mass_positions,
)

E = default_energies()
Q = {s.name: s for s in E.coordinates}
QD = {s.name: s for s in E.velocities}
P = {s.name: s for s in E.parameters}


def test_symbols_and_forces_follow_eq_8():
    assert tuple(s.name for s in E.coordinates) == COORDINATE_NAMES
    assert tuple(s.name for s in E.parameters) == PHYSICAL_PARAMETER_NAMES
    tau1, tau2, tau3 = E.inputs
    expected = [0] * 13
    expected[0], expected[1], expected[7] = tau1, tau2, tau3
    assert list(E.generalized_forces) == expected


def test_cantilever_energy_equals_integrated_euler_bernoulli_energy():
    # independent: U = ½ ∫ EI w''² dx for the cubic w(x) with w(0) = w'(0) = 0, w(ℓ) = v, w'(ℓ) = s
    x, ell, EI, v, s = sp.symbols("x ell EI v s", positive=True)
    a, b = sp.symbols("a b")
    w = a * x**2 + b * x**3
    sol = sp.solve([w.subs(x, ell) - v, sp.diff(w, x).subs(x, ell) - s], [a, b])
    w = w.subs(sol)
    integrated = sp.integrate(EI * sp.diff(w, x, 2) ** 2 / 2, (x, 0, ell))
    assert sp.simplify(integrated - cantilever_bending_energy(EI / ell**3, ell, v, s)) == 0


def _tip_slopes():
    """Slopes (dv_y/dx, dv_z/dx) of link j's tip axis produced by its tip rotations, from kinematics."""
    # the tip rotation of link 2 carries link 3's frame: link 3's x axis at θ3 = 0 is link 2's tip x axis
    p2, p3 = mass_positions(E.coordinates, E.parameters, frame="joint1")
    rest = {s: 0 for s in E.coordinates}
    l3 = P["l3"]
    # link 2's frame at θ2 = 0 in frame 1: x2 = X, y2 = -Z, z2 = Y
    dp = sp.Matrix([sp.diff(p3, Q[f"phi_{ax}2"]).subs(rest) for ax in "yz"]).reshape(2, 3)
    # rotating link 2's tip by φ moves m3 (at ℓ3 along x2) by ℓ3·(slope) along y2, z2
    y2, z2 = sp.Matrix([0, 0, -1]), sp.Matrix([0, 1, 0])
    return {("phi_y", "z"): (dp[0, :] * z2)[0] / l3, ("phi_z", "y"): (dp[1, :] * y2)[0] / l3}


def test_slope_signs_follow_the_right_hand_rule():
    slopes = _tip_slopes()
    assert slopes[("phi_z", "y")] == 1  # +φ_z turns x toward +y: slope dv_y/dx = +φ_z
    assert slopes[("phi_y", "z")] == -1  # +φ_y turns x toward -z: slope dv_z/dx = -φ_y


@pytest.mark.parametrize("j", [2, 3])
def test_cantilever_under_tip_force_has_the_textbook_slope(j):
    # minimizing U over the tip rotation at fixed tip deflection (tip force only) gives the
    # cantilever's tip slope 3v/(2ℓ) in the direction of v: φ_z = +3v_y/(2ℓ), φ_y = -3v_z/(2ℓ)
    ell = P[f"l{j}"]
    for v, phi, sign in ((f"v_y{j}", f"phi_z{j}", 1), (f"v_z{j}", f"phi_y{j}", -1)):
        others = {s: 0 for s in E.coordinates if s not in (Q[v], Q[phi])}
        opt = sp.solve(sp.diff(E.U, Q[phi]).subs(others), Q[phi])
        assert sp.simplify(opt[0] - sign * 3 * Q[v] / (2 * ell)) == 0
        # and the remaining stiffness is the cantilever tip stiffness 3 EI/ℓ³ = 3 Kb
        U_min = E.U.subs(others).subs(Q[phi], opt[0])
        assert sp.simplify(U_min - sp.Rational(3, 2) * P[f"Kb{j}"] * Q[v] ** 2) == 0


def test_torsion_energy():
    rest = {s: 0 for s in E.coordinates if s.name not in ("phi_x2", "phi_x3")}
    assert sp.expand(E.U.subs(rest) - (P["Kt2"] * Q["phi_x2"] ** 2 + P["Kt3"] * Q["phi_x3"] ** 2) / 2) == 0


def test_U_depends_only_on_deflections():
    assert not (E.U.free_symbols & set(E.angles))
    assert not (E.U.free_symbols & set(E.velocities))


def test_T_is_a_quadratic_form_in_the_velocities_and_free_of_theta1():
    assert Q["theta1"] not in E.T.free_symbols
    T = sp.lambdify(list(E.coordinates) + list(E.parameters) + list(E.velocities), E.T, "numpy")
    rng = np.random.default_rng(4)
    for lam in (0.0, -1.0, 2.5):
        q, par, qd = rng.normal(0, 1, 13), rng.uniform(0.5, 2, 11), rng.normal(0, 1, 13)
        assert T(*q, *par, *(lam * qd)) == pytest.approx(lam**2 * T(*q, *par, *qd), rel=1e-12, abs=1e-14)


def test_T_equals_kinetic_energy_of_base_frame_positions_numerically():
    # independent path: base-frame positions (including Rz(θ1)), velocity by central differences
    p2, p3 = mass_positions(E.coordinates, E.parameters, frame="base")
    args = list(E.coordinates) + list(E.parameters)
    pos = sp.lambdify(args, [p2, p3], "numpy")
    T = sp.lambdify(args + list(E.velocities), E.T, "numpy")
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = rng.normal(0, 0.3, 13) + np.isin(np.arange(13), [0, 1, 7]) * rng.uniform(-3, 3, 13)
        qd = rng.normal(0, 1, 13)
        par = rng.uniform(0.5, 2.0, 11)
        h = 1e-6
        v2, v3 = [(np.array(a, float) - np.array(b, float)) / (2 * h)
                  for a, b in zip(pos(*(q + h * qd), *par), pos(*(q - h * qd), *par))]  # fmt: skip
        J = par[:3]
        expected = 0.5 * (J[0] * qd[0] ** 2 + J[1] * qd[1] ** 2 + J[2] * qd[7] ** 2)
        expected += 0.5 * par[3] * float(np.sum(v2**2)) + 0.5 * par[4] * float(np.sum(v3**2))
        assert T(*q, *par, *qd) == pytest.approx(expected, rel=1e-8)


def test_link2_tip_rotations_carry_link3():
    # at rest, each of link 2's tip rotations moves m3 by ℓ3 (e_rotation × e3)
    _, p3 = mass_positions(E.coordinates, E.parameters, frame="joint1")
    th2, th3 = Q["theta2"], Q["theta3"]
    rest = {s: 0 for s in E.deflections}
    for name in ("phi_x2", "phi_y2", "phi_z2"):
        assert sp.diff(p3, Q[name]).subs(rest) != sp.zeros(3, 1)
    # m3 sees the torsion of link 2 through the lever arm ℓ3 sin θ3 (out of the arm's plane, +Y)
    assert sp.simplify(sp.diff(p3, Q["phi_x2"]).subs(rest) - sp.Matrix([0, P["l3"] * sp.sin(th3), 0])) == sp.zeros(3, 1)
    assert th2 in sp.diff(p3, Q["phi_z2"]).subs(rest).free_symbols
    # link 3's own tip rotations move no mass
    for name in ("phi_x3", "phi_y3", "phi_z3"):
        assert Q[name] not in E.T.free_symbols and QD[f"{name}_dot"] not in E.T.free_symbols


def test_mass_positions_rejects_unknown_frame():
    with pytest.raises(FlexredValueError, match="frame='tool'"):
        mass_positions(E.coordinates, E.parameters, frame="tool")


def test_symbol_lookup():
    assert E.symbol("Kb3") is P["Kb3"]
    with pytest.raises(FlexredValueError, match="'nope'"):
        E.symbol("nope")


def test_energies_are_hashable_and_cached():
    assert default_energies() is E
    assert hash(E) == hash(E.with_energies())
    assert E.with_energies(U=2 * E.U) != E
