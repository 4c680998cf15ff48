"""Link builders (flexred.models.links, link_shapes): exact integrals, the chain against the
finite-element arm, and geometric stiffening against an independent finite-element reference
(flexred.models.examples.loaded_beam_fe: Hermite elements with the geometric stiffness matrix of the
axial load, converged to < 1e-6 at 40 elements)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.examples.fe_arm import FEArmParameters, fe_arm
from flexred.models.examples.loaded_beam_fe import loaded_cantilever_frequencies, loaded_cantilever_matrices
from flexred.models.link_shapes import shape_integrals
from flexred.models.links import flexible_link, joint, locked_linearization, planar_chain, rigid_link


def _flexible_frequencies(M, K, n_rigid, count=3):
    w2 = scipy.linalg.eigh(np.asarray(K), np.asarray(M), eigvals_only=True)
    return np.sqrt(w2[n_rigid : n_rigid + count])


def test_shape_integrals_are_exact_rationals_and_cached():
    s = shape_integrals("modes", "clamped", 3)
    assert s is shape_integrals("modes", "clamped", 3)  # computed once
    # ψ1 = ξ², ψ2 = 3ξ² - 2ξ³ (hand-integrated): ∫ψ1² = 1/5, ∫ψ1ψ2 = 4/15, ∫ψ1'' ψ1'' = 4, S11(1) = ∫(2ξ)² = 4/3
    assert s.mass[0][0] == Fraction(1, 5) and s.mass[0][1] == Fraction(4, 15)
    assert s.stiffness[0][0] == 4 and s.shortening[0][0] == Fraction(4, 3)
    assert s.moment[0] == Fraction(1, 4) and s.tip == (1, 1, 0)
    K = np.array(s.stiffness, dtype=float)
    assert np.count_nonzero(K - np.diag(np.diag(K))) == 0  # Legendre curvatures: diagonal stiffness
    # ∫ ξ S11 = ∫ ξ (4ξ³/3) = 4/15
    assert s.shortening_moment[0][0] == Fraction(4, 15)
    e = shape_integrals("elements", "clamped", 2)
    assert e.labels == ("w1", "s1", "w2", "s2") and e.powers == (0, 1, 0, 1) and e.tip == (0, 0, 1, 0)


def test_bad_link_arguments_are_refused():
    with pytest.raises(FlexredValueError, match="exactly one of n_modes and n_elements"):
        flexible_link(1.0, 1.0, 1.0)
    with pytest.raises(FlexredValueError, match="boundary='free'"):
        flexible_link(1.0, 1.0, 1.0, n_modes=2, boundary="free")
    with pytest.raises(FlexredValueError, match="EI must be > 0"):
        flexible_link(1.0, -1.0, 1.0, n_modes=2)
    with pytest.raises(FlexredTypeError, match="integer >= 1"):
        flexible_link(1.0, 1.0, 1.0, n_modes=2.5)
    with pytest.raises(FlexredValueError, match="gear_ratio must be > 0"):
        joint(gear_ratio=0.0)
    with pytest.raises(FlexredValueError, match="last link only"):
        planar_chain([flexible_link(1.0, 1.0, 1.0, n_modes=1, EI_out=1.0), rigid_link(1.0, 1.0)])
    with pytest.raises(FlexredValueError, match="one joint per link"):
        planar_chain([rigid_link(1.0, 1.0)], [joint(), joint()])
    chain = planar_chain([rigid_link(1.0, 1.0)])
    chain.outputs.clear()  # the caller's copy: the cached energies keep theirs
    assert planar_chain([rigid_link(1.0, 1.0)]).outputs and planar_chain([rigid_link(1.0, 1.0)]).T is chain.T
    with pytest.raises(FlexredTypeError, match="gravity"):
        planar_chain([rigid_link(1.0, 1.0)], gravity=(0.0, "down"))
    with pytest.raises(FlexredValueError, match="no equilibrium"):  # gravity across the link
        locked_linearization(planar_chain([flexible_link(1.0, 1.0, 1.0, n_modes=1)], gravity=(0.0, -9.81)), [0.0])


def _fe_geometry_chain(p: FEArmParameters, **count):
    links = [flexible_link(p.L1, p.EI1, p.rhoA1, tip_mass=p.m_joint, **count),
             flexible_link(p.L2, p.EI2, p.rhoA2, tip_mass=p.m_payload, tip_inertia=p.J_payload, **count)]  # fmt: skip
    return planar_chain(links, [joint(motor_inertia=p.J1), joint(motor_inertia=p.J2)])


def test_chain_of_elements_is_the_finite_element_arm():
    """The same discretization written two ways: planar_chain (energies, exact kinematics, sympy)
    and fe_arm (assembled matrices, a separate derivation) give the same frequencies."""
    p = FEArmParameters()
    chain = _fe_geometry_chain(p, n_elements=1)
    arm = chain.arm_model(outputs={"defl2": chain.outputs["defl2"]})  # one cheap sensor: a fast derivation
    theta = [0.0, 0.5]
    ours = arm.second_order(theta_rad=theta)
    ref = fe_arm(1, p).second_order(theta)
    np.testing.assert_allclose(
        _flexible_frequencies(ours.M, ours.K, 2), _flexible_frequencies(ref.M, ref.K, 2), rtol=1e-10
    )


def test_assumed_modes_converge_to_the_finite_element_arm():
    """Joints locked at θ = (0, 0.5 rad): assumed modes per link against the finite-element arm
    (40 elements per link, the rows and columns of the joint angles removed; its lowest frequencies
    move < 6e-7 from 20 to 40 elements, and finer meshes lose digits to the conditioning of the
    eigenproblem). Errors measured: 3 modes 1.2e-6, 7.5e-5, 1.1e-3; 5 modes 2.3e-8, 2.3e-8, 8.8e-6.
    (With the joints free, through ArmModel.from_energies: the table of docs/links.md.)"""
    p = FEArmParameters()
    theta = [0.0, 0.5]
    mats = fe_arm(40, p).matrices(theta)
    ref = _flexible_frequencies(mats["M"].toarray()[2:, 2:], mats["K"].toarray()[2:, 2:], 0)
    errors = []
    for n in (3, 5):
        lin = locked_linearization(_fe_geometry_chain(p, n_modes=n), theta)
        errors.append(np.abs(lin.frequencies(3) / ref - 1))
    assert np.all(errors[1] < errors[0])  # converging
    assert np.all(errors[1] < [1e-7, 1e-7, 2e-5])


@pytest.mark.parametrize("count", [{"n_modes": 3}, {"n_elements": 2}])
def test_pinned_and_clamped_frames_span_the_same_motions(count):
    """Polynomial shapes: the pinned (chord) frame with its free root slope spans the same
    displacements as the clamped (tangent) frame, so the frequencies are equal (hub and tip mass)."""
    freqs = []
    for boundary in ("clamped", "pinned"):
        chain = planar_chain([flexible_link(0.9, 30.0, 1.1, tip_mass=0.3, tip_inertia=0.002, boundary=boundary, **count)],
                             [joint(motor_inertia=2e-4, gear_ratio=10.0)])  # fmt: skip
        model = chain.arm_model(outputs={"defl1": chain.outputs["defl1"]}).second_order(theta_rad=[0.0])
        freqs.append(_flexible_frequencies(model.M, model.K, 1))
    np.testing.assert_allclose(freqs[0], freqs[1], rtol=1e-10)


def test_rigid_chain_is_the_textbook_two_link_arm():
    """Two rigid links with geared motors and a stator mass: M(q2) and the gravity torques against the
    formulas written by hand (rotor 2 turns at q1' + n2 q2', its stator on link 1)."""
    import sympy as sp

    l1, lc1, lc2, m1, m2, I1, I2, Jm1, Jm2, n1, n2, mj, g = (
        0.5,
        0.2,
        0.3,
        2.0,
        1.5,
        0.05,
        0.03,
        1e-4,
        2e-4,
        50.0,
        30.0,
        0.4,
        9.81,
    )
    chain = planar_chain([rigid_link(l1, m1, center_of_mass=lc1, inertia=I1), rigid_link(0.6, m2, center_of_mass=lc2, inertia=I2)],
                         [joint(Jm1, n1), joint(Jm2, n2, mass=mj)], gravity=(0.0, -g))  # fmt: skip
    q1, q2 = chain.coordinates
    v1, v2 = chain.velocities
    M = sp.hessian(chain.T, [v1, v2])
    a = m1 * lc1**2 + I1 + m2 * (l1**2 + lc2**2) + I2 + mj * l1**2
    b, c = m2 * l1 * lc2, m2 * lc2**2 + I2
    for angle in (0.0, 0.7, 2.5):
        expected = np.array([[a + 2 * b * np.cos(angle) + n1**2 * Jm1 + Jm2, c + b * np.cos(angle) + n2 * Jm2],
                             [c + b * np.cos(angle) + n2 * Jm2, c + n2**2 * Jm2]])  # fmt: skip
        np.testing.assert_allclose(np.array(M.subs(q2, angle), dtype=float), expected, rtol=1e-13)
    U = g * ((m1 * lc1 + (m2 + mj) * l1) * sp.sin(q1) + m2 * lc2 * sp.sin(q1 + q2))
    difference = sp.lambdify((q1, q2), chain.U_gravity - U)
    for angles in np.random.default_rng(0).uniform(-np.pi, np.pi, (5, 2)):
        assert abs(difference(*angles)) < 1e-13 * g * (m1 + m2 + mj)
    assert {k: {c: float(v) for c, v in d.items()} for k, d in chain.inputs.items()} == {
        "tau1": {q1: n1},
        "tau2": {q2: n2},
    }


@pytest.mark.parametrize("rate", [1.0, 4.0, 10.0])
def test_rotating_cantilever_frequencies_in_and_out_of_plane(rate):
    """A uniform cantilever (L = EI = ρA = 1, so Ω is the usual λ = Ω sqrt(ρA L⁴/EI)) on a hub of zero
    radius turning at Ω: the first three frequencies in the rotating frame, in the plane of rotation
    (centrifugal softening counted) and out of it, to 1e-3 against the FE reference. Without the
    foreshortening terms the out-of-plane frequencies stay at their Ω = 0 values (the test fails)."""
    chain = planar_chain([flexible_link(1.0, 1.0, 1.0, n_modes=7, EI_out=1.0)])
    lin = locked_linearization(chain, [0.0], [rate])
    assert not np.any(lin.G)
    for prefix, in_plane in (("e", True), ("v", False)):
        idx = [i for i, c in enumerate(lin.coordinates) if c.startswith(prefix)]
        w = np.sqrt(scipy.linalg.eigh(lin.K[np.ix_(idx, idx)], lin.M[np.ix_(idx, idx)], eigvals_only=True)[:3])
        ref = loaded_cantilever_frequencies(
            1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=rate, in_plane=in_plane
        )
        np.testing.assert_allclose(w, ref, rtol=1e-3)


def test_southwell_coefficients_and_the_published_table():
    """The reference itself: at λ = 1 the out-of-plane frequencies 3.6816, 22.1810, 61.8418 (the table
    of Wright et al. 1982 / Hodges & Rutkowski 1981, 4 decimals). The first-mode Southwell coefficient
    α = d(ω²)/d(Ω²) at Ω = 0 (first-order perturbation, φ₀ᵀ K₂ φ₀ / φ₀ᵀ M φ₀ with K = K₀ + Ω² K₂ exactly):
    1.193 out of plane and α - 1 = 0.193 in plane, for the FE reference and for the assumed modes."""
    ref = loaded_cantilever_frequencies(1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=1.0)
    np.testing.assert_allclose(ref, [3.6816, 22.1810, 61.8418], atol=6e-5)

    def southwell(M, K0, K1):
        w2, phi = scipy.linalg.eigh(K0, M)
        v = phi[:, 0]
        return float(v @ (K1 - K0) @ v / (v @ M @ v))

    fe = {}
    for in_plane in (False, True):
        M, K0 = loaded_cantilever_matrices(1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=0.0)
        _, K1 = loaded_cantilever_matrices(
            1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=1.0, in_plane=in_plane
        )
        fe[in_plane] = southwell(M, K0, K1)
    chain = planar_chain([flexible_link(1.0, 1.0, 1.0, n_modes=5, EI_out=1.0)])
    lin0, lin1 = locked_linearization(chain, [0.0], [0.0]), locked_linearization(chain, [0.0], [1.0])
    ours = {}
    for prefix, in_plane in (("v", False), ("e", True)):
        idx = np.ix_(*[[i for i, c in enumerate(lin0.coordinates) if c.startswith(prefix)]] * 2)
        ours[in_plane] = southwell(lin0.M[idx], lin0.K[idx], lin1.K[idx])
    assert abs(fe[False] - 1.193) < 5e-4 and abs(fe[True] - 0.193) < 5e-4
    assert abs(ours[False] - fe[False]) < 1e-5 and abs(ours[True] - fe[True]) < 1e-5


def test_tip_mass_and_an_outer_link_load_the_link_alike():
    """The centrifugal tension of a tip mass stiffens the link (FE reference with N = ρAΩ²(L² - x²)/2
    + m_t Ω² L); a point mass carried as the next link of the chain (a rigid link with its mass at its
    root, joint 2 held at 0) is the same load: the foreshortening of link 1 moves the next link's
    root (the hand-over between links)."""
    rate, m_t = 3.0, 0.5
    tip = planar_chain([flexible_link(1.0, 1.0, 1.0, tip_mass=m_t, n_modes=6)])
    outer = planar_chain(
        [flexible_link(1.0, 1.0, 1.0, n_modes=6), rigid_link(0.3, m_t, center_of_mass=0.0, inertia=0.0)]
    )
    w_tip = locked_linearization(tip, [0.0], [rate]).frequencies(3)
    w_outer = locked_linearization(outer, [0.0, 0.0], [rate, 0.0]).frequencies(3)
    ref = loaded_cantilever_frequencies(
        1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=rate, in_plane=True, tip_mass=m_t
    )
    np.testing.assert_allclose(w_tip, ref, rtol=1e-3)
    np.testing.assert_allclose(w_outer, w_tip, rtol=1e-12)


@pytest.mark.parametrize("hanging", [True, False])
def test_gravity_loaded_link_hanging_and_standing(hanging):
    """A link with a tip mass clamped to a locked joint in a vertical plane, hanging down (tension:
    higher frequencies) or standing up (compression, a quarter of the self-weight buckling load:
    lower), first three frequencies to 1e-3 against the FE reference with the geometric stiffness of
    the gravity load. Hessian of U at the (straight) equilibrium."""
    g = 9.81
    chain = planar_chain([flexible_link(1.0, 5.0, 1.0, tip_mass=0.2, n_modes=6)], gravity=(0.0, -g))
    w = locked_linearization(chain, [-np.pi / 2 if hanging else np.pi / 2]).frequencies(3)
    ref = loaded_cantilever_frequencies(
        1.0, 5.0, 1.0, n_elements=40, load="gravity", g=g, tip_mass=0.2, hanging=hanging
    )
    unloaded = loaded_cantilever_frequencies(1.0, 5.0, 1.0, n_elements=40, load="gravity", g=0.0, tip_mass=0.2)
    np.testing.assert_allclose(w, ref, rtol=1e-3)
    assert (w[0] > 1.1 * unloaded[0]) if hanging else (w[0] < 0.8 * unloaded[0])


def test_without_foreshortening_the_linear_model_at_rest_is_unchanged():
    """The stiffening terms vanish at rest: the arm's M, K (no gravity) are the same either way."""
    mats = []
    for fs in (True, False):
        chain = planar_chain([rigid_link(0.4, 1.0), flexible_link(0.6, 20.0, 0.8, tip_mass=0.1, n_modes=2, foreshortening=fs)],
                             [joint(motor_inertia=1e-3), joint(motor_inertia=1e-4, gear_ratio=5.0, mass=0.3)])  # fmt: skip
        model = chain.arm_model(outputs={"defl2": chain.outputs["defl2"]}).second_order(theta_rad=[0.2, 0.7])
        mats.append((np.asarray(model.M), np.asarray(model.K)))
    np.testing.assert_allclose(mats[0][0], mats[1][0], rtol=1e-13)
    np.testing.assert_allclose(mats[0][1], mats[1][1], rtol=1e-13)


def _spin_up_torque(t, J, rate=6.0, duration=5.0):
    """The torque that drives a hub of inertia J [kg m²] through the spin-up of Kane, Ryan & Banerjee
    (1987), Ω(t) = (Ω_s/T_s)(t - (T_s/2π) sin(2π t/T_s)) for t < T_s, then Ω_s; here T_s = 5 s."""
    t = np.asarray(t, dtype=float)
    alpha = np.where(t < duration, rate / duration * (1.0 - np.cos(2.0 * np.pi * t / duration)), 0.0)
    return (J * alpha)[:, None]


@pytest.mark.slow
def test_spin_up_stays_bounded_only_with_geometric_stiffening():
    """The classic spin-up on the nonlinear plant: Kane's beam (L = 10 m, EI = 14,000 N m², ρA = 1.2
    kg/m, first frequency 3.8 rad/s) on a hub of 1e6 kg m² (so the hub follows the prescribed
    profile), driven from rest to 6 rad/s in 5 s, two assumed modes. With foreshortening the tip
    deflection peaks at 1.8 m during the spin-up and oscillates by < 0.1 m once the rate is
    constant (measured 1.77 m, 0.08 m); the linear-in-deflection energies soften the link below
    zero stiffness once Ω exceeds its first frequency and the deflection grows to hundreds of
    metres (measured 490 m at 6 s)."""
    t = np.arange(0.0, 6.0 + 1e-9, 0.05)
    J_hub = 1e6
    peak, after = {}, {}
    for fs in (True, False):
        chain = planar_chain(
            [flexible_link(10.0, 14000.0, 1.2, n_modes=2, foreshortening=fs)], [joint(motor_inertia=J_hub)]
        )
        plant = chain.nonlinear_plant(compile=False)
        ds = plant.simulate(t, _spin_up_torque(t, J_hub + 1.2 * 10.0**3 / 3.0), theta0_rad=[0.0], rtol=1e-6, atol=1e-8)
        deflection = np.abs(np.asarray(ds["defl1"]))
        peak[fs], after[fs] = deflection.max(), deflection[t > 5.0].max()
        if fs:
            assert abs(float(ds["velocity"][-1, 0]) - 6.0) < 1e-3  # the hub reached the rate
    assert peak[True] < 2.0 and after[True] < 0.15
    assert after[False] > 100.0


@pytest.mark.parametrize(
    "module",
    [
        "flexred.models.link_shapes",
        "flexred.models.link_specs",
        "flexred.models.links",
        "flexred.models.examples.loaded_beam_fe",
    ],
)
def test_docstring_examples_run(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


def test_symbolic_link_properties_are_parameters_of_the_arm():
    """A sympy symbol as EI (or length) stays a parameter: doubling EI scales every frequency by √2."""
    import sympy as sp

    EI, L = sp.Symbol("EI", positive=True), sp.Symbol("L", positive=True)
    chain = planar_chain([flexible_link(L, EI, 1.2, n_modes=3)], [joint(0.05)])
    arm = chain.arm_model(outputs={"defl1": chain.outputs["defl1"]}, parameters={EI: 60.0, L: 1.0})
    assert arm.parameter_names == ("EI", "L")
    base, stiffer = (arm.second_order(theta_rad=[0.0], params={"EI": value}) for value in (60.0, 120.0))
    np.testing.assert_allclose(_flexible_frequencies(stiffer.M, stiffer.K, 1) / _flexible_frequencies(base.M, base.K, 1),
                               np.sqrt(2.0), rtol=1e-12)  # fmt: skip
