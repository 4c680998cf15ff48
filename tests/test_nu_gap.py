"""ν-gap and stability margin (issue 17, item 2) against independent references.

References:

* closed forms derived by hand (each test says how) for first-order plants;
* brute force with numpy only (tests/_gap_reference.py): the chordal distance from the plants' own
  frequency responses on dense grids, and the winding number of det(I + P2~ P1) counted from the
  unwrapped phase on the indented Nyquist contour, with the pole counts η, η̄ from eigenvalues;
* the central H∞ loop-shaping controller (McFarlane and Glover 1990, D = 0 formula) for b_opt.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from _gap_reference import chordal_direct, response, rhp_poles, winding_number_indented
from flexred.errors import DimensionError, FlexredValueError, StabilityError
from flexred.reduction.algorithms.gap import chordal_distance, nu_gap, stability_margin
from flexred.reduction.reductors.ncf import normalized_coprime_factors, optimal_stability_margin

tf = control.tf


# --- closed forms ---------------------------------------------------------------------------


@pytest.mark.parametrize("k1, k2", [(3.0, 1.0), (0.5, 0.2), (2.0, 0.6), (10.0, 9.0)])
def test_first_order_gains_closed_form(k1, k2):
    """δν(k1/(s+1), k2/(s+1)): with x = |1/(jω+1)|² in (0, 1], κ² = (k1-k2)² x / ((1+k1²x)(1+k2²x)),
    maximal at x* = 1/(k1 k2) when k1 k2 >= 1 (value |k1-k2|/(k1+k2), ω* = sqrt(k1 k2 - 1)), else at
    ω = 0 (value |k1-k2|/sqrt((1+k1²)(1+k2²))); both stable, 1 + G2~G1 > 0 on the axis: wno 0."""
    result = nu_gap(tf([k1], [1.0, 1.0]), tf([k2], [1.0, 1.0]))
    if k1 * k2 >= 1:
        expected, omega = abs(k1 - k2) / (k1 + k2), np.sqrt(k1 * k2 - 1)
    else:
        expected, omega = abs(k1 - k2) / np.sqrt((1 + k1**2) * (1 + k2**2)), 0.0
    assert result.winding_condition is True and result.winding_number == 0
    np.testing.assert_allclose(result.value, expected, rtol=1e-10)
    np.testing.assert_allclose(result.frequency, omega, atol=1e-4 * max(omega, 1.0))


@pytest.mark.parametrize("eps", [0.1, 1e-3, 2.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_integrator_against_stable_and_unstable_first_order(eps, sign):
    """δν(1/s, 1/(s ± ε)) = ε / sqrt(1 + ε²) at ω = 0 (Vinnicombe's example: 1/s is close to both).

    κ² = ε² / ((ω² + 1)(ω² + ε² + 1)), maximal at ω = 0, the same for ±ε. Winding: 1 + G2~G1 has
    the zeros of s² ∓ εs - 1 (one in the RHP) and the poles 0 (indented, not enclosed) and ±ε, so
    wno = 1 - 1 = 0 with the stable 1/(s + ε) (η̄(G2) = 0) and wno = 1 - 0 = 1 with the unstable
    1/(s - ε) (η̄(G2) = 1); η(1/s) = 0: the condition holds in both cases."""
    G2 = tf([1.0], [1.0, sign * eps])
    result = nu_gap(tf([1.0], [1.0, 0.0]), G2)
    np.testing.assert_allclose(result.value, eps / np.sqrt(1 + eps**2), rtol=1e-9)
    assert result.frequency <= 1e-3  # κ is flat at 0 (κ(ω)/κ(0) = 1 - O(ω²)): ω is known to sqrt(rounding)
    assert result.winding_condition is True
    assert result.winding_number == (0 if sign > 0 else 1)
    assert (result.eta_1, result.eta_bar_2) == (0, 0 if sign > 0 else 1)


@pytest.mark.parametrize("k, expected, holds", [(2.0, 0.8, True), (0.5, 1.0, False)])
def test_unstable_against_stable_pole_closed_form(k, expected, holds):
    """δν(k/(s-1), k/(s+1)): κ = 2k / (1 + ω² + k²), sup 2k/(1+k²) = 0.8 at ω = 0 for k = 2 and 0.5.
    1 + G2~G1 = ((s-1)² - k²)/(s-1)²: zeros 1 ± k, double pole at 1; η(G1) = 1, η̄(G2) = 0. For
    k = 2 one zero (3) is in the RHP: wno = 1 - 2 = -1 and -1 + 1 - 0 = 0 holds, δν = 0.8; for
    k = 0.5 both (1.5, 0.5) are: wno = 0, 0 + 1 - 0 = 1 fails, δν = 1 although sup κ = 0.8."""
    result = nu_gap(tf([k], [1.0, -1.0]), tf([k], [1.0, 1.0]))
    assert result.winding_condition is holds
    assert result.winding_number == (-1 if holds else 0)
    np.testing.assert_allclose(result.max_chordal_distance, 0.8, rtol=1e-10)
    np.testing.assert_allclose(result.value, expected, rtol=1e-10)
    if not holds:
        assert "winding condition fails" in result.reason


def test_symmetric_and_transpose_invariant():
    rng = np.random.default_rng(5)
    A1, A2 = rng.standard_normal((4, 4)), rng.standard_normal((4, 4))
    B, C = rng.standard_normal((4, 2)), rng.standard_normal((3, 4))
    P1 = (A1, B, C, np.zeros((3, 2)))
    P2 = (A1 + 0.1 * A2, B, C, np.zeros((3, 2)))
    value = nu_gap(P1, P2).value
    np.testing.assert_allclose(nu_gap(P2, P1).value, value, rtol=1e-7)
    transpose = lambda P: (P[0].T, P[2].T, P[1].T, P[3].T)  # noqa: E731
    np.testing.assert_allclose(nu_gap(transpose(P1), transpose(P2)).value, value, rtol=1e-7)
    assert 0 < value < 1
    np.testing.assert_allclose(nu_gap(P1, P1).value, 0.0, atol=1e-7)


# --- brute force ----------------------------------------------------------------------------


def _random_plant(seed, n=4, m=2, p=2, shift=0.0, d=False):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - shift * np.eye(n)
    return (
        A,
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        0.3 * rng.standard_normal((p, m)) if d else np.zeros((p, m)),
    )


def _perturbed(P, seed, size):
    rng = np.random.default_rng(seed)
    A, B, C, D = P
    return (A + size * rng.standard_normal(A.shape), B + size * rng.standard_normal(B.shape), C, D)


PAIRS = {
    "stable": (_random_plant(1, shift=3.0), 0.3),
    "unstable": (_random_plant(2), 0.3),
    "unstable-far": (_random_plant(3), 1.5),
    "feedthrough": (_random_plant(4, d=True), 0.4),
    "nonsquare": (_random_plant(6, n=5, m=2, p=3), 0.3),
}


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_against_brute_force_grid_and_indented_winding(name):
    P1, size = PAIRS[name]
    P2 = _perturbed(P1, 10, size)
    result = nu_gap(P1, P2)
    # chordal distance from the plants' frequency responses on a dense grid: the search misses nothing
    grid = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 6001)])
    brute = chordal_direct(P1, P2, grid)
    assert brute.max() <= result.max_chordal_distance + 1e-9
    # and the reported worst frequency is a real one
    if np.isfinite(result.frequency):
        np.testing.assert_allclose(
            chordal_direct(P1, P2, [result.frequency])[0], result.max_chordal_distance, rtol=1e-8
        )
    # the winding condition counted on the indented contour, with eigenvalue pole counts
    wno = winding_number_indented(P1, P2)
    condition = wno + rhp_poles(P1, closed=False) - rhp_poles(P2, closed=True) == 0
    assert result.winding_number == wno
    assert result.winding_condition is condition
    assert result.value == (result.max_chordal_distance if condition else 1.0)


def test_plants_with_poles_on_the_axis_brute_force():
    """Rigid-body (double pole at 0) and undamped modes: the contour indented at 0 and ±2j, ±5j."""
    P1 = tf([1.0], [1.0, 0.0, 0.0]) + tf([0.5], [1.0, 0.0, 4.0]) + tf([0.2, 0.3], [1.0, 0.0, 25.0])
    P2 = tf([1.0], [1.0, 0.0, 0.0]) + tf([0.45], [1.0, 0.0, 4.2])
    result = nu_gap(P1, P2)
    wno = winding_number_indented(P1, P2, axis_poles=(0.0, 2.0, -2.0, 5.0, -5.0, np.sqrt(4.2), -np.sqrt(4.2)), rho=1e-4)
    condition = wno + rhp_poles(P1, closed=False) - rhp_poles(P2, closed=True, tol=1e-6) == 0
    assert result.winding_condition is condition and result.winding_number == wno
    # away from the poles the chordal distance matches the direct formula
    grid = np.geomspace(1e-2, 1e2, 4001)
    np.testing.assert_allclose(chordal_distance(P1, P2, grid), chordal_direct(P1, P2, grid), atol=1e-9)
    # at an axis pole of P1 that P2 does not have (ω = 5, P1 infinite) κ(∞, p2) = 1/sqrt(1 + |p2|²)
    p2 = response(control.ss(P2), 5j)[0, 0]
    np.testing.assert_allclose(chordal_distance(P1, P2, [5.0])[0], 1 / np.sqrt(1 + abs(p2) ** 2), rtol=1e-9)
    assert result.max_chordal_distance >= chordal_distance(P1, P2, [5.0])[0]
    assert result.value == (result.max_chordal_distance if condition else 1.0)


def test_lightly_damped_peak_is_found():
    """A mode with damping 1e-6 and a small residue that only P1 has (|P1| = 100 at 37 rad/s, the
    chordal distance above 0.5 only on a band of about 0.01 rad/s): the search finds the peak that a
    dense local brute-force grid finds, and a coarse logarithmic grid would miss it."""
    rigid = tf([1.0], [1.0, 1.0])
    w1, zeta = 37.0, 1e-6
    P1 = rigid + tf([2e-4 * w1**2], [1.0, 2 * zeta * w1, w1**2])
    result = nu_gap(P1, rigid)
    local = np.linspace(36.99, 37.01, 20001)
    brute = chordal_direct(P1, rigid, local)
    assert brute.max() > 0.99
    assert chordal_direct(P1, rigid, np.geomspace(1e-2, 1e3, 400)).max() < 0.5
    # 1e-7: near a factor pole of damping 1e-6 the graph symbols are evaluated to about 1e-8 (measured
    # 1.6e-8 against the direct formula, which is accurate to eps |P|² = 1e-12 here)
    assert result.max_chordal_distance >= brute.max() - 1e-7
    assert abs(result.frequency - 37.0) < 1e-3


def test_chordal_distance_one_on_the_axis_cannot_be_decided():
    """1/(s+1) and -1/(s+1): κ(0) = 2|g|/(1+|g|²) = 1 at ω = 0, det(I + P2* P1)(0) = 0: no guess."""
    result = nu_gap(tf([1.0], [1.0, 1.0]), tf([-1.0], [1.0, 1.0]))
    assert result.winding_condition is None and not result.winding_decided
    assert result.value == 1.0 and result.winding_number is None
    assert "cannot be decided" in result.reason
    np.testing.assert_allclose(result.max_chordal_distance, 1.0, atol=1e-9)


def test_poles_near_the_axis_do_not_confuse_the_winding_check():
    """1/s against 1/(s - 1e-10): δν = 1e-10 / sqrt(1 + 1e-20) (the closed form above), decided."""
    result = nu_gap(tf([1.0], [1.0, 0.0]), tf([1.0], [1.0, -1e-10]))
    assert result.winding_condition is True
    np.testing.assert_allclose(result.value, 1e-10, rtol=1e-3)


def test_nu_gap_bad_input():
    with pytest.raises(DimensionError, match="same numbers of outputs and inputs"):
        nu_gap(tf([1.0], [1.0, 1.0]), _random_plant(1))
    with pytest.raises(StabilityError, match="not stabilizable"):
        nu_gap(tf([1.0], [1.0, 1.0]), (np.zeros((2, 2)), np.array([[1.0], [0.0]]), np.ones((1, 2)), np.zeros((1, 1))))
    with pytest.raises(FlexredValueError, match="axis_rtol"):
        nu_gap(tf([1.0], [1.0, 1.0]), tf([1.0], [1.0, 2.0]), axis_rtol=-1.0)


# --- stability margin -----------------------------------------------------------------------


@pytest.mark.parametrize("k", [1.0, 2.0, 0.5, 10.0])
def test_stability_margin_closed_form_integrator(k):
    """P = 1/s, u = -k y: [I; K](I - PK)^{-1}[I P] = [1; -k][s, 1]/(s + k), norm
    sqrt(1 + k²) sup sqrt((ω² + 1)/(ω² + k²)) = sqrt(1 + k²) max(1, 1/k): b = min(k, 1)/sqrt(1 + k²)."""
    b = stability_margin(tf([1.0], [1.0, 0.0]), tf([-k], [1.0]))
    assert b.internally_stable
    np.testing.assert_allclose(b.value, min(k, 1.0) / np.sqrt(1 + k**2), rtol=1e-8)


def test_non_stabilizing_controller_gives_zero_and_says_so():
    b = stability_margin(tf([1.0], [1.0, 0.0]), np.array([[1.0]]))  # positive feedback u = +y
    assert b.value == 0.0 and not b.internally_stable and "not internally stable" in b.reason
    # a marginal loop (closed-loop pole at 0) is not internally stable either
    b0 = stability_margin(tf([1.0], [1.0, 0.0, 0.0]), tf([-1.0], [1.0]))  # 1/s² with -1: poles ±j
    assert b0.value == 0.0 and not b0.internally_stable


def test_stability_margin_bad_sizes():
    with pytest.raises(DimensionError, match="K must have 2 outputs"):
        stability_margin(_random_plant(1), np.zeros((3, 2)))


def _central_controller(P, gamma):
    """McFarlane-Glover central controller (D = 0, positive feedback) for gamma > gamma_min."""
    f = normalized_coprime_factors(P)
    A, B, C, X, Z = f.A, f.B, f.C, f.X, f.Z
    L = (1 - gamma**2) * np.eye(A.shape[0]) + X @ Z
    gain = gamma**2 * np.linalg.solve(L.T, Z @ C.T)
    return (A - B @ B.T @ X + gain @ C, gain, B.T @ X, np.zeros((B.shape[1], C.shape[0])))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optimal_margin_against_the_central_loop_shaping_controller(seed):
    """b_opt = sqrt(1 - ||[Ñ M̃]||_H²) >= b(P, K_γ) >= 1/γ for the central controller at γ = 1.01/b_opt,
    with b(P, K_γ) also checked by a dense frequency grid of the four-block transfer function."""
    P = _random_plant(seed, n=5, m=2, p=3)  # unstable
    b_opt = optimal_stability_margin(P)
    ncf = normalized_coprime_factors(P)
    np.testing.assert_allclose(b_opt, np.sqrt(1 - ncf.hankel_singular_values()[0] ** 2), rtol=1e-12)
    gamma = 1.01 / b_opt
    K = _central_controller(P, gamma)
    b = stability_margin(P, K)
    assert b.internally_stable
    assert 1 / gamma * (1 - 1e-9) <= b.value <= b_opt * (1 + 1e-9)
    peak = 0.0
    for w in np.concatenate([np.geomspace(1e-3, 1e3, 3001), [b.frequency]]):
        Pw, Kw = response(P, 1j * w), response(K, 1j * w)
        S = np.linalg.inv(np.eye(3) - Pw @ Kw)
        T = np.vstack([np.eye(3), Kw]) @ S @ np.hstack([np.eye(3), Pw])
        peak = max(peak, np.linalg.svd(T, compute_uv=False)[0])
    np.testing.assert_allclose(1 / peak, b.value, rtol=1e-6)


def test_optimal_margin_closed_form_first_order():
    """P = k/(s + a) realized as (-a, 1, k): X = sqrt(a² + k²) - a (-2aX - X² + k² = 0), Z = X / k²
    (-2aZ - k² Z² + 1 = 0), b_opt = 1/sqrt(1 + XZ) (realization-independent: XZ = (X/k)²)."""
    for k, a in ((1.0, 0.0), (2.0, 1.0), (3.0, -1.0)):
        X = np.sqrt(a**2 + k**2) - a
        expected = 1 / np.sqrt(1 + (X / k) ** 2)
        np.testing.assert_allclose(optimal_stability_margin(tf([k], [1.0, a])), expected, rtol=1e-10)
        np.testing.assert_allclose(
            optimal_stability_margin((np.array([[-a]]), np.array([[1.0]]), np.array([[k]]), np.zeros((1, 1)))),
            expected,
            rtol=1e-10,
        )


def test_controller_object_and_discrete_controller():
    from flexred.reduction.control.design import Controller, LQGWeights

    K = Controller(
        A=np.zeros((0, 0)),
        B=np.zeros((0, 1)),
        C=np.zeros((1, 0)),
        D=np.array([[-1.0]]),
        dt=None,
        inputs=("y",),
        outputs=("u",),
        design="lqg",
        weights=LQGWeights(),
    )
    np.testing.assert_allclose(stability_margin(tf([1.0], [1.0, 0.0]), K).value, 1 / np.sqrt(2), rtol=1e-9)
    Kd = Controller(
        A=np.zeros((1, 1)),
        B=np.zeros((1, 1)),
        C=np.zeros((1, 1)),
        D=np.array([[-1.0]]),
        dt=0.1,
        inputs=("y",),
        outputs=("u",),
        design="dlqg",
        weights=LQGWeights(),
    )
    with pytest.raises(FlexredValueError, match="continuous time"):
        stability_margin(tf([1.0], [1.0, 0.0]), Kd)
