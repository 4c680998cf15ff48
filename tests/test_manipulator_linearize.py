"""Linearization at rest (eq. 10): Hessian cross-checks, definiteness, null spaces, export."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator.energies import default_energies, mass_positions
from flexred.models.manipulator.lagrange import export_equations, lagrange_equations, linearize_equations
from flexred.models.manipulator.linearize import (
    is_trig_zero,
    linearize,
    simplify_trig_rational,
)

E = default_energies()
LIN = linearize(E)
REST = {s: 0 for s in E.deflections}


def test_mass_matrix_equals_jacobian_form_from_base_frame_kinematics():
    # independent path: M = Σ m Jᵀ J + diag(J_j) with J the base-frame position Jacobians at rest
    p2, p3 = mass_positions(E.coordinates, E.parameters, frame="base")
    P = {s.name: s for s in E.parameters}
    M = sp.zeros(13, 13)
    for mass, p in ((P["m2"], p2), (P["m3"], p3)):
        J = p.jacobian(E.coordinates).subs(REST)
        M += mass * J.T * J
    for i, name in ((0, "J1"), (1, "J2"), (7, "J3")):
        M[i, i] += P[name]
    angles = (E.coordinates[0],) + tuple(E.angles[1:])
    assert all(is_trig_zero(x, angles) for x in (M - LIN.M))


@pytest.fixture(scope="module")
def from_equations():
    return linearize_equations(lagrange_equations(E))


def test_lagrange_equations_linearize_to_the_hessians(from_equations):
    assert (from_equations.mass - LIN.M).applyfunc(sp.expand).is_zero_matrix
    assert (from_equations.stiffness - LIN.K).applyfunc(sp.expand).is_zero_matrix
    assert from_equations.damping.is_zero_matrix  # no velocity terms at rest


def test_export_equations(tmp_path):
    import dataclasses

    eqs = lagrange_equations(E)
    # srepr of nonlinear equations reads back exactly (checked on the equation of θ1;
    # exported with the three short ones: srepr of all 13 costs ~10 s and tests nothing more)
    picked = (0, 10, 11, 12)
    some = dataclasses.replace(
        eqs, residuals=tuple(eqs.residuals[i] for i in picked), coordinates=tuple(eqs.coordinates[i] for i in picked)
    )
    text = export_equations(some, tmp_path / "eqs.srepr", fmt="srepr").read_text()
    blocks = text.split("# ")[1:]
    assert [b.split("\n", 1)[0] for b in blocks] == [E.coordinates[i].name for i in picked]
    ns = {k: getattr(sp, k) for k in dir(sp)}
    assert sp.expand(eval(blocks[0].split("\n", 1)[1], ns) - eqs.residuals[0]) == 0
    # text and LaTeX printers (on the short equations of joint 3's tip rotations)
    short = dataclasses.replace(eqs, residuals=eqs.residuals[10:], coordinates=eqs.coordinates[10:])
    assert "phi_x3" in export_equations(short, tmp_path / "eqs.txt", fmt="text").read_text()
    assert r"\\" in export_equations(short, tmp_path / "eqs.tex", fmt="latex").read_text()
    with pytest.raises(FlexredValueError, match="fmt='pdf'"):
        export_equations(eqs, tmp_path / "x", fmt="pdf")


def test_K_is_constant_and_M_free_of_theta1():
    assert not (LIN.K.free_symbols & set(E.angles))
    assert E.angles[0] not in LIN.M.free_symbols


def _numeric(rng, n=20):
    f = sp.lambdify(list(E.angles) + list(E.parameters), [LIN.M, LIN.K], "numpy")
    for _ in range(n):
        th = rng.uniform(-np.pi, np.pi, 3)
        p = rng.uniform(0.05, 5.0, len(E.parameters))
        yield (np.array(a, dtype=float) for a in f(*th, *p))


def test_M_and_K_symmetric_positive_semidefinite_with_expected_null_spaces():
    rng = np.random.default_rng(0)
    for M, K in _numeric(rng):
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13 * np.abs(M).max())
        np.testing.assert_allclose(K, K.T, rtol=0, atol=0)
        wm, wk = np.linalg.eigvalsh(M), np.linalg.eigvalsh(K)
        assert wm.min() > -1e-12 * wm.max() and wk.min() > -1e-12 * wk.max()
        # massless links and point masses: 6 massless directions; the 3 joint angles are rigid modes
        assert np.sum(wm < 1e-10 * wm.max()) == 6
        assert np.sum(wk < 1e-10 * wk.max()) == 3


def test_nonequilibrium_potential_is_rejected():
    g = sp.Symbol("g", positive=True)
    _, p3 = mass_positions(E.coordinates, E.parameters, frame="joint1")
    with_gravity = E.with_energies(U=E.U + E.symbol("m3") * g * p3[2], parameters=(g,))
    with pytest.raises(FlexredValueError, match="not equilibria"):
        linearize(with_gravity)


def test_non_quadratic_kinetic_energy_is_rejected():
    qd = E.velocities[0]
    with pytest.raises(FlexredValueError, match="not a quadratic form"):
        linearize(E.with_energies(T=E.T + qd**4))


def test_trig_helpers():
    t, u = E.angles[1], E.angles[2]
    assert is_trig_zero(sp.cos(t + u) - sp.cos(t) * sp.cos(u) + sp.sin(t) * sp.sin(u), (t, u))
    assert not is_trig_zero(sp.sin(t) ** 2, (t, u))
    x = simplify_trig_rational((sp.sin(t) ** 2 + sp.cos(t) ** 2) / (1 + sp.cos(u)), (t, u))
    assert sp.simplify(x - 1 / (1 + sp.cos(u))) == 0
    with pytest.raises(FlexredValueError, match="other than through sin and cos"):
        is_trig_zero(t * sp.cos(t), (t,))
