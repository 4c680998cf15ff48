"""Normalized coprime factors and ``ncf_bt`` (issue 17, item 1) against independent references.

* the factors are checked by their defining identities at sample frequencies (G = N M⁻¹ = M̃⁻¹ Ñ,
  N~N + M~M = I, ÑÑ~ + M̃M̃~ = I), evaluated directly from the realizations;
* the Hankel singular values from the Lyapunov balancing of the factor (SLICOT SB03OD) against the
  closed form sqrt(λ(XZ) / (1 + λ(XZ))) from the two Riccati solutions;
* the a-priori bound against the measured error of the factors (H∞ norm by SLICOT AB13DD,
  ``control.linfnorm``, and a dense grid) and the measured ν-gap (flexred's ``nu_gap`` and the
  numpy brute force of tests/_gap_reference.py), on the report's radial model (undamped and with 1 %
  modal damping) at several orders and on seeded random stable and unstable systems.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from _gap_reference import chordal_direct
from flexred.errors import FlexredTypeError, FlexredValueError, MinimalityError, StabilityError
from flexred.reduction.algorithms.gap import nu_gap
from flexred.reduction.reductors.methods import METHODS, get_method
from flexred.reduction.reductors.ncf import NCFReductionResult, ncf_balanced_truncation, normalized_coprime_factors


def _response(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


@pytest.fixture(scope="module")
def radial():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    return codegen.load("radial").second_order(np.radians([0.0, 60.0, 60.0]), DEFAULT_NORMALIZED)


def _random(seed, n=6, m=2, p=3, shift=0.0, d=False):
    rng = np.random.default_rng(seed)
    return (
        rng.standard_normal((n, n)) - shift * np.eye(n),
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        0.5 * rng.standard_normal((p, m)) if d else np.zeros((p, m)),
    )


def _plants(radial):
    return {
        "radial": radial.to_statespace(),
        "radial-damped": radial.with_modal_damping(0.01).to_statespace(),
        "random-stable": _random(1, shift=4.0),
        "random-unstable": _random(2),
        "random-feedthrough": _random(3, d=True),
    }


@pytest.mark.parametrize("name", ["radial", "radial-damped", "random-stable", "random-unstable", "random-feedthrough"])
def test_factors_are_normalized_coprime_factors(radial, name):
    plant = _plants(radial)[name]
    ncf = normalized_coprime_factors(plant)
    A, B, C, D = ncf.A, ncf.B, ncf.C, ncf.D
    p, m = D.shape
    assert np.linalg.eigvals(ncf.right_graph_symbol()[0]).real.max() < 0
    assert np.linalg.eigvals(ncf.left_graph_symbol()[0]).real.max() < 0
    for w in (0.03, 0.7, 3.1, 8.0, 40.0):  # not at a pole on the axis (0, 8.25, 12.7 for the radial model)
        s = 1j * w
        G = _response(A, B, C, D, s)
        NM = _response(*ncf.right_graph_symbol(), s)
        N, M = NM[:p], NM[p:]
        NMt = _response(*ncf.left_graph_symbol(), s)
        Nt, Mt = NMt[:, :m], NMt[:, m:]
        scale = max(1.0, np.abs(G).max())
        np.testing.assert_allclose(N @ np.linalg.inv(M), G, atol=1e-8 * scale)
        np.testing.assert_allclose(np.linalg.solve(Mt, Nt), G, atol=1e-8 * scale)
        np.testing.assert_allclose(NM.conj().T @ NM, np.eye(m), atol=1e-9)
        np.testing.assert_allclose(NMt @ NMt.conj().T, np.eye(p), atol=1e-9)


@pytest.mark.parametrize("name", ["radial", "radial-damped", "random-unstable", "random-feedthrough"])
def test_hankel_singular_values_match_the_riccati_closed_form(radial, name):
    plant = _plants(radial)[name]
    result = ncf_balanced_truncation(plant, 3)
    closed_form = normalized_coprime_factors(plant).hankel_singular_values()
    np.testing.assert_allclose(result.hankel_singular_values, closed_form, atol=1e-9)
    assert result.hankel_singular_values.max() < 1.0


def _factor_error(plant, result):
    """The truncated factor from the projection (V, W) and the full factor: their difference system."""
    ncf = normalized_coprime_factors(plant)
    Af, Bf, Cf, Df = ncf.left_graph_symbol()
    V, W = result.projection.V, result.projection.W
    Ar, Br, Cr = W.T @ Af @ V, W.T @ Bf, Cf @ V
    n, r = Af.shape[0], Ar.shape[0]
    A = np.block([[Af, np.zeros((n, r))], [np.zeros((r, n)), Ar]])
    return control.ss(A, np.vstack([Bf, Br]), np.hstack([Cf, -Cr]), np.zeros_like(Df))


@pytest.mark.parametrize(
    "name, orders",
    [
        ("radial", (2, 4, 6, 7)),
        ("radial-damped", (2, 4, 6, 7)),
        ("random-stable", (2, 4)),
        ("random-unstable", (2, 4, 5)),
        ("random-feedthrough", (3, 5)),
    ],
)
def test_measured_gap_within_the_a_priori_bound(radial, name, orders):
    plant = _plants(radial)[name]
    for order in orders:
        result = ncf_balanced_truncation(plant, order)
        hsv = result.hankel_singular_values
        assert result.factor_error_bound == pytest.approx(2 * hsv[order:].sum(), rel=1e-12)
        assert result.gap_bound == min(1.0, result.factor_error_bound)
        # factor error: AB13DD, and a dense grid as a check of the norm itself
        factor_error = _factor_error(plant, result)
        norm = float(control.linfnorm(factor_error)[0])
        assert norm <= result.factor_error_bound * (1 + 1e-8) + 1e-12, (name, order, norm)
        grid = np.geomspace(1e-3, 1e3, 2001)
        sampled = max(
            np.linalg.svd(_response(*(np.asarray(getattr(factor_error, x)) for x in "ABCD"), 1j * w), compute_uv=False)[
                0
            ]
            for w in grid
        )
        assert sampled <= norm * (1 + 1e-8)
        # the measured ν-gap: flexred's search and the numpy brute force of the chordal distance
        gap = nu_gap(plant, result.reduced)
        assert gap.value <= result.gap_bound + 1e-9, (name, order, gap.value, result.gap_bound)
        assert gap.value <= norm + 1e-9
        # the direct formula loses ~eps |P|² to cancellation (|P| ~ 1/ω² near the rigid poles: 1e-5 noise at
        # ω = 1e-3), so the brute force starts at ω = 0.05 (|P| <= 1e3, error <= 1e-10)
        extra = [gap.frequency] if 0.05 < gap.frequency < np.inf else []
        reference = chordal_direct(plant, result.reduced, np.concatenate([np.geomspace(0.05, 1e3, 3001), extra]))
        assert reference.max() <= gap.max_chordal_distance + 1e-9


def test_bound_is_informative_on_a_scaled_radial_model(radial):
    """The report's normalized radial model (1 % damping) has NCF Hankel singular values 0.91 ... 0.42 and
    a bound of 1 up to order 6; with its outputs scaled by 0.01 (a constant output weight) the bound is
    0.42 at order 6 and 0.21 at order 7, and it holds."""
    full = radial.with_modal_damping(0.01).to_statespace()
    scaled = (np.asarray(full.A), np.asarray(full.B), 0.01 * np.asarray(full.C), np.asarray(full.D))
    values = []
    for order in (6, 7):
        result = ncf_balanced_truncation(scaled, order)
        gap = nu_gap(scaled, result.reduced)
        values.append((result.gap_bound, gap.value))
        assert result.gap_bound < 1.0
        assert gap.value <= result.gap_bound
    assert values[1][0] < values[0][0]


def test_rigid_and_undamped_modes_need_no_shift(radial):
    result = get_method("ncf_bt")(radial, 6, 0.2)
    assert isinstance(result, NCFReductionResult) and result.shift == 0.0 and result.error_bound is None
    assert result.method == "ncf_bt"
    # the same reduced model whatever shift is passed (it is not used)
    other = get_method("ncf_bt")(radial, 6, 0.0)
    np.testing.assert_allclose(other.reduced.A, result.reduced.A, atol=1e-12)


def test_uncontrollable_mode_on_the_axis_is_refused_clearly():
    A = np.diag([0.0, -1.0, 0.0])
    B = np.array([[1.0], [1.0], [0.0]])  # the third mode (pole at 0) is not excited
    C = np.ones((1, 3))
    with pytest.raises(StabilityError, match=r"\(A, B\) is not stabilizable: modes \[0"):
        ncf_balanced_truncation((A, B, C, np.zeros((1, 1))), 1)
    with pytest.raises(StabilityError, match=r"\(C, A\) is not detectable"):
        ncf_balanced_truncation((A, np.ones((3, 1)), np.array([[1.0, 1.0, 0.0]]), np.zeros((1, 1))), 1)


def test_stable_uncontrollable_mode_is_allowed_but_not_kept():
    A = np.diag([0.0, -1.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])
    C = np.ones((1, 3))
    plant = (A, B, C, np.zeros((1, 1)))
    result = ncf_balanced_truncation(plant, 2)  # exact: the minimal order is 2
    G = control.ss(*plant)
    for s in (0.5j, 2j):
        np.testing.assert_allclose(result.reduced(s), G(s), rtol=1e-9)
    # order 3 of a 4-state plant with two uncontrollable stable modes keeps a zero Hankel singular value
    four = (np.diag([0.0, -1.0, -3.0, -4.0]), np.array([[1.0], [1.0], [0.0], [0.0]]), np.ones((1, 4)), np.zeros((1, 1)))
    with pytest.raises(MinimalityError):
        ncf_balanced_truncation(four, 3)


def test_bad_arguments():
    G = control.tf([1.0], [1.0, 0.0, 1.0])
    with pytest.raises(FlexredValueError, match="order must be in 1 .. 1"):
        ncf_balanced_truncation(G, 2)
    with pytest.raises(FlexredTypeError, match="order must be an integer"):
        ncf_balanced_truncation(G, 1.0)
    with pytest.raises(FlexredValueError, match="shift must be a finite number >= 0"):
        ncf_balanced_truncation(G, 1, -0.1)
    with pytest.raises(FlexredTypeError, match="sys"):
        ncf_balanced_truncation("plant", 1)
    assert METHODS["ncf_bt"] is ncf_balanced_truncation


def test_numbers_printed_in_docs_robust(radial):
    """docs/robust.md's example and table (1 % damping; outputs unweighted and scaled by 0.01), 3 digits."""
    full = radial.with_modal_damping(0.01).to_statespace()
    result = get_method("ncf_bt")(full, 7, 0.0)
    gap = nu_gap(full, result.reduced)
    assert (round(result.gap_bound, 3), round(gap.value, 3)) == (0.837, 0.760)
    # the chordal distance is flat to 1e-12 from ω = 0 to about 0.2 rad/s: the worst frequency is not
    # well determined there (0 with the default BLAS, 0.216 with OPENBLAS_CORETYPE=Prescott)
    assert gap.frequency < 0.5 and gap.winding_condition is True
    for plant, rows in (
        (radial.to_statespace(), ((5, 1.0, 0.971), (6, 1.0, 0.800), (7, 0.841, 0.763))),
        (full, ((5, 1.0, 0.969), (6, 1.0, 0.797), (7, 0.837, 0.760))),
    ):
        for order, bound, value in rows:
            result = ncf_balanced_truncation(plant, order)
            assert (round(result.gap_bound, 3), round(nu_gap(plant, result.reduced).value, 3)) == (bound, value)
    scaled = (np.asarray(full.A), np.asarray(full.B), 0.01 * np.asarray(full.C), np.asarray(full.D))
    for order, bound, value in ((5, 0.922, 0.484), (6, 0.423, 0.210), (7, 0.209, 0.208)):
        result = ncf_balanced_truncation(scaled, order)
        assert (round(result.gap_bound, 3), round(nu_gap(scaled, result.reduced).value, 3)) == (bound, value)
    from flexred.reduction.reductors.ncf import optimal_stability_margin

    assert round(optimal_stability_margin(ncf_balanced_truncation(scaled, 6).reduced), 3) == 0.383
