"""Condensed tangential / radial / coupled models against the report's eqs. 11-12 (corrected).

The printed matrices are written as read from the OCR text of CMU-RI-TR-92-08, section 2.2
(``shared/seeds/000_6c9dde9a63676b45.txt``); each disagreement is decided by an invariant test
here and recorded in docs/errata.md (Section 2.2).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator import condense
from flexred.models.manipulator.energies import default_energies
from flexred.models.manipulator.linearize import is_trig_zero, linearize
from flexred.models.manipulator.parameters import (
    NormalizedParameters,
    PhysicalParameters,
    normalize,
    time_scale,
)
from flexred.models.manipulator.symbolic import derive, symbolic_model

E = default_energies()
TH1, TH2, TH3 = E.angles
ANGLES = E.angles
J1, J2, J3, M_, L, K, KT = E.normalized_parameters

from flexred.models.report.section22 import (  # noqa: E402  (the printed and corrected eqs. 11-12)
    CORRECTED_KR,
    CORRECTED_KT,
    PRINTED_KR,
    PRINTED_KT,
    PRINTED_MR,
    PRINTED_MT,
)


def _assert_matrix_equal(A, B):
    assert A.shape == B.shape
    bad = [(i, j) for i in range(A.rows) for j in range(A.cols) if not is_trig_zero(A[i, j] - B[i, j], ANGLES)]
    assert not bad, f"entries differ at {bad}"


def _differing_entries(A, B):
    return [(i, j) for i in range(A.rows) for j in range(A.cols) if not is_trig_zero(A[i, j] - B[i, j], ANGLES)]


def test_tangential_mass_matrix_equals_print():
    _assert_matrix_equal(symbolic_model("tangential").M, PRINTED_MT)


def test_radial_mass_matrix_equals_print():
    _assert_matrix_equal(symbolic_model("radial").M, PRINTED_MR)


def test_tangential_stiffness_equals_corrected_print_and_differs_only_through_delta1():
    derived = symbolic_model("tangential").K
    _assert_matrix_equal(derived, CORRECTED_KT)
    assert _differing_entries(derived, PRINTED_KT) == [(1, 1), (1, 2), (2, 1), (2, 2)]  # all through Δ1


def test_radial_stiffness_equals_corrected_print_and_differs_in_two_entries():
    derived = symbolic_model("radial").K
    _assert_matrix_equal(derived, CORRECTED_KR)
    assert _differing_entries(derived, PRINTED_KR) == [(1, 1), (3, 1)]


def test_printed_radial_stiffness_is_not_symmetric():
    # evidence for K̄_r[4,2]: a stiffness matrix (Hessian of U) is symmetric
    assert not is_trig_zero(PRINTED_KR[1, 3] - PRINTED_KR[3, 1], ANGLES)
    assert CORRECTED_KR.is_symmetric()


def test_link2_tip_stiffness_with_free_tip_mass_is_3k():
    # Evidence for K̄_r[2,2]: with no force on the tip mass, link 3 carries no load, so joint 3 sees
    # link 2 as a cantilever loaded at its tip: stiffness 3 Kb2 -> normalized 3k.
    Kr = symbolic_model("radial").K
    static = sp.cancel(Kr[1, 1] - Kr[1, 3] ** 2 / Kr[3, 3])
    assert sp.simplify(static - 3 * K) == 0
    printed = sp.cancel(PRINTED_KR[1, 1] - PRINTED_KR[1, 3] ** 2 / PRINTED_KR[3, 3])
    assert sp.simplify(printed - 3 * K) != 0
    assert sp.simplify(printed.subs(L, 1) - 3 * K) == 0  # the print is right only for ℓ2 = ℓ3


def test_rigid_link2_limits():
    # k, kt -> ∞: link 3 alone, tip stiffness 3 Kb3 -> 3 in both planes
    Kr, Kt = symbolic_model("radial").K, symbolic_model("tangential").K
    assert sp.limit(Kr[3, 3], K, sp.oo) == 3
    assert sp.limit(sp.limit(Kt[2, 2], KT, sp.oo), K, sp.oo) == 3


@pytest.mark.parametrize("theta3", [0, sp.pi])
def test_bending_planes_agree_when_links_are_aligned(theta3):
    # θ3 = 0 or π: the arm is straight (or folded); the out-of-plane (v̄_z2, v̄_z3) and in-plane
    # (v̄_y2, v̄_y3) flexible blocks must agree (same tubes, torsion sees no lever arm), up to the
    # direction of v̄_y3: link 3's y axis is ±link 2's, link 3's z axis always equals link 2's.
    Kt = symbolic_model("tangential").K.subs(TH3, theta3)
    Kr = symbolic_model("radial").K.subs(TH3, theta3)
    Mt = symbolic_model("tangential").M.subs(TH3, theta3)
    Mr = symbolic_model("radial").M.subs(TH3, theta3)
    D = sp.diag(1, sp.cos(theta3))
    for A, B in ((Kt[1:, 1:], D * Kr.extract([1, 3], [1, 3]) * D), (Mt[1:, 1:], D * Mr.extract([1, 3], [1, 3]) * D)):
        assert (A - B).applyfunc(sp.simplify).is_zero_matrix
    # the print fails this check (K̄_t22 at θ3 = 0 with Δ1 corrected is not the printed K̄_r22)
    assert sp.simplify(CORRECTED_KT[1, 1].subs(TH3, 0) - PRINTED_KR[1, 1]) != 0
    assert sp.simplify(CORRECTED_KT[1, 1].subs(TH3, 0) - CORRECTED_KR[1, 1]) == 0


def test_angle_dependence():
    assert condense.angle_dependence(derive(E).condensed["radial"], E) == ("theta3",)
    assert condense.angle_dependence(derive(E).condensed["tangential"], E) == ("theta2", "theta3")
    assert condense.angle_dependence(derive(E).condensed["coupled"], E) == ("theta2", "theta3")
    full = symbolic_model("full13")
    assert TH1 not in full.M.free_symbols | full.K.free_symbols


def test_coupled_model_is_block_diagonal_and_contains_both():
    c, t, r = (symbolic_model(n) for n in ("coupled", "tangential", "radial"))
    assert c.coordinates == t.coordinates + r.coordinates
    assert (c.M - sp.diag(t.M, r.M)).is_zero_matrix and (c.K - sp.diag(t.K, r.K)).is_zero_matrix
    np.testing.assert_array_equal(c.B, scipy.linalg.block_diag(t.B, r.B))


def test_massless_directions_span_null_space_of_M():
    lin = linearize(E)
    change = condense.default_coordinate_change(E)
    S_c = change.S[:, 7:]
    assert all(is_trig_zero(x, ANGLES) for x in (lin.M * S_c))
    rng = np.random.default_rng(3)
    f = sp.lambdify(list(ANGLES) + list(E.parameters), [lin.M, S_c], "numpy")
    for _ in range(5):
        th = rng.uniform(-np.pi, np.pi, 3)
        p = rng.uniform(0.2, 3.0, len(E.parameters))
        M, Sc = (np.array(a, dtype=float) for a in f(*th, *p))
        null = scipy.linalg.null_space(M, rcond=1e-10)
        assert null.shape[1] == 6
        # S_c spans the null space: projecting it out of S_c leaves nothing
        assert np.linalg.matrix_rank(np.hstack([null, Sc]), tol=1e-9) == 6


def _random_physical(rng):
    return PhysicalParameters.from_mapping({n: float(rng.uniform(0.3, 3.0)) for n in PhysicalParameters.NAMES})


def test_condensed_eigenvalues_equal_finite_eigenvalues_of_full13():
    # Independent numeric check of the exact condensation: the finite generalized eigenvalues of
    # the singular 13-coordinate pencil (K, M) are the squared frequencies of the coupled model.
    rng = np.random.default_rng(7)
    full, coupled = symbolic_model("full13"), symbolic_model("coupled")
    f_full = sp.lambdify(list(full.angles) + list(full.parameters), [full.M, full.K], "numpy")
    f_red = sp.lambdify(list(coupled.angles) + list(coupled.parameters), [coupled.M, coupled.K], "numpy")
    for _ in range(4):
        th = rng.uniform(-np.pi, np.pi, 3)
        phys = _random_physical(rng)
        Mf, Kf = (np.array(a, dtype=float) for a in f_full(*th, *phys.as_array()))
        lam = scipy.linalg.eigvals(Kf, Mf)
        finite = np.sort(lam[np.isfinite(lam)].real)
        Mr, Kr = (np.array(a, dtype=float) for a in f_red(*th, *normalize(phys).as_array()))
        reduced = np.sort(scipy.linalg.eigvals(Kr, Mr).real) * time_scale(phys) ** 2
        assert finite.shape == (7,)
        np.testing.assert_allclose(finite, reduced, rtol=1e-8, atol=1e-8 * reduced.max())


def test_normalized_model_is_scale_free():
    # the physical condensed model equals the normalized one times m3 ℓ3² (M) and Kb3 ℓ3² (K)
    rng = np.random.default_rng(11)
    physical = condense.condense(linearize(E))
    coupled = symbolic_model("coupled")
    fp = sp.lambdify(list(ANGLES) + list(E.parameters), [physical.M, physical.K], "numpy")
    fn = sp.lambdify(list(ANGLES) + list(coupled.parameters), [coupled.M, coupled.K], "numpy")
    for _ in range(3):
        th = rng.uniform(-np.pi, np.pi, 3)
        phys = _random_physical(rng)
        Mp, Kp = (np.array(a, dtype=float) for a in fp(*th, *phys.as_array()))
        Mn, Kn = (np.array(a, dtype=float) for a in fn(*th, *normalize(phys).as_array()))
        np.testing.assert_allclose(Mp, Mn * phys["m3"] * phys["l3"] ** 2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Kp, Kn * phys["Kb3"] * phys["l3"] ** 2, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["tangential", "radial", "coupled"])
def test_condensed_M_positive_definite_and_K_semidefinite(name):
    model = symbolic_model(name)
    f = sp.lambdify(list(model.angles) + list(model.parameters), [model.M, model.K], "numpy")
    rng = np.random.default_rng(5)
    for _ in range(20):
        th = rng.uniform(-np.pi, np.pi, 3)
        p = NormalizedParameters(values=rng.uniform(0.05, 5.0, 7))
        M, Kn = (np.array(a, dtype=float) for a in f(*th, *p.as_array()))
        np.testing.assert_allclose(M, M.T, atol=0, rtol=0)
        np.testing.assert_allclose(Kn, Kn.T, rtol=1e-14, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-10 * np.abs(M).max()
        assert np.linalg.eigvalsh(Kn).min() > -1e-12 * np.abs(Kn).max()
        n_joint = sum(c.startswith("theta") for c in model.coordinates)
        assert np.sum(np.abs(np.linalg.eigvalsh(Kn)) < 1e-12 * np.abs(Kn).max()) == n_joint  # rigid modes


def test_modified_energies_flow_downstream():
    # scaling a stiffness in U: link 2 twice as stiff is k -> 2k in the radial model
    Kb2 = E.symbol("Kb2")
    stiffer = E.with_energies(U=E.U.subs(Kb2, 2 * Kb2))
    Kr = symbolic_model("radial", stiffer).K
    expected = symbolic_model("radial").K.subs(K, 2 * K)
    assert (Kr - expected).applyfunc(sp.cancel).is_zero_matrix
    assert symbolic_model("radial", stiffer).source_hash != symbolic_model("radial").source_hash


def test_modified_energies_with_new_parameter():
    # a payload rotary inertia at joint 3 turning with the joint rate (like J3): adds to j3
    Jp, jp = sp.Symbol("Jp", positive=True), sp.Symbol("jp", positive=True)
    m3, l3, _ = E.reference_scales
    qd = {s.name: s for s in E.velocities}
    T = E.T + sp.Rational(1, 2) * Jp * qd["theta3_dot"] ** 2
    import dataclasses

    e2 = E.with_energies(T=T, parameters=(Jp,), normalization={Jp: jp * m3 * l3**2})
    e2 = dataclasses.replace(e2, normalized_parameters=E.normalized_parameters + (jp,))
    Mr = symbolic_model("radial", e2).M
    assert (Mr - symbolic_model("radial").M.subs(J3, J3 + jp)).applyfunc(sp.expand).is_zero_matrix


def test_rotary_tip_inertia_makes_condensation_fail_clearly():
    # an end-effector with rotary inertia turning with link 3's tip: φ_z3 is no longer massless
    qd = {s.name: s for s in E.velocities}
    Jt = sp.Symbol("Jt", positive=True)
    w = qd["theta2_dot"] + qd["theta3_dot"] + qd["phi_z2_dot"] + qd["phi_z3_dot"]
    e2 = E.with_energies(T=E.T + sp.Rational(1, 2) * Jt * w**2, parameters=(Jt,))
    assert symbolic_model("full13", e2).M.shape == (13, 13)
    with pytest.raises(FlexredValueError, match="phi_z2|phi_z3"):
        symbolic_model("radial", e2)


def test_normalize_rejects_normalized_input():
    with pytest.raises(FlexredValueError, match="already normalized"):
        condense.normalize(derive(E).condensed["radial"], E)


def test_symbolic_model_contract_and_cache():
    for name, n, m in (("full13", 13, 3), ("tangential", 3, 1), ("radial", 4, 2), ("coupled", 7, 3)):
        model = symbolic_model(name)
        assert model is symbolic_model(name)  # cached
        assert model.M.shape == model.K.shape == (n, n) and model.B.shape == (n, len(model.inputs)) == (n, m)
        assert model.C.shape == (len(model.outputs), n) and not model.B.flags.writeable
        assert model.angles == ANGLES
        assert (model.M.free_symbols | model.K.free_symbols) <= set(model.angles) | set(model.parameters)
        assert len(model.source_hash) == 64
    assert symbolic_model("radial").outputs == ("theta2", "vbar_y2", "theta3", "vbar_y3")
    assert symbolic_model("radial").inputs == ("taubar2", "taubar3")
    assert [str(p) for p in symbolic_model("coupled").parameters] == ["j1", "j2", "j3", "m", "l", "k", "kt"]
    assert len({symbolic_model(n).source_hash for n in ("full13", "tangential", "radial", "coupled")}) == 4
    with pytest.raises(FlexredValueError, match="name='planar'.*allowed"):
        symbolic_model("planar")


def test_printed_vbar_z3_leaves_a_massive_tip_rotation():
    # with the printed v̄_z3 (φ_z2 in place of φ_x2), varying φ_x2 at fixed (θ, v̄) moves only φ_x2,
    # and that moves the tip mass: it is not a massless direction (erratum S2.2-3)
    lin = linearize(E)
    i = [s.name for s in E.coordinates].index("phi_x2")
    column = lin.M[:, i]
    assert not all(is_trig_zero(x, ANGLES) for x in column)


def test_radial_model_agrees_with_the_independent_planar_derivation_of_identify():
    # models/manipulator/identify.py derives the radial model by hand for a planar arm;
    # the 13-coordinate derivation condensed here must give the same numbers
    from flexred.models.manipulator.identify import RadialParameters, radial_matrices

    model = symbolic_model("radial")
    f = sp.lambdify(list(model.angles) + list(model.parameters), [model.M, model.K], "numpy")
    rng = np.random.default_rng(13)
    for _ in range(5):
        th = rng.uniform(-np.pi, np.pi, 3)
        p = NormalizedParameters(values=rng.uniform(0.1, 3.0, 7))
        M, Kn = (np.array(a, dtype=float) for a in f(*th, *p.as_array()))
        Mh, Kh = radial_matrices(th[2], RadialParameters.from_array([p[n] for n in ("j2", "j3", "m", "l", "k")]))
        np.testing.assert_allclose(M, Mh, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(Kn, Kh, rtol=1e-13, atol=1e-13)


def test_derive_rejects_non_energies():
    from flexred.errors import FlexredTypeError

    with pytest.raises(FlexredTypeError, match="Energies is required"):
        derive("T - U")
