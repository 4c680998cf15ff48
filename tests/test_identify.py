"""Identification of the radial model's parameters from Example 2's printed NUM/DEN.

Reference values: the 19 non-zero coefficients of NUM_ij and DEN printed in section 4,
Example 2 of CMU-RI-TR-92-08, each with 5 significant digits (models/report/example2.py).
A computed coefficient "reproduces" a printed one when, rounded to 5 significant digits, it
equals the printed value.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.errors import FlexredTypeError, FlexredValueError, ParameterError
from flexred.models.manipulator import identify as idf
from flexred.models.report import example2 as rep

THETA3 = np.deg2rad(60.0)


@pytest.fixture(scope="module")
def fit():
    return idf.identify_radial_parameters()


def _round(value: float, digits: int) -> float:
    return float(f"{value:.{digits - 1}e}")


def test_printed_data_has_19_values_of_5_digits():
    printed, digits, labels, index = idf.printed_full_model_data()
    assert printed.shape == (19,) and len(labels) == 19 and len(index) == 19
    assert set(digits.tolist()) == {5}
    assert np.all(printed != 0)


def test_identified_parameters_reproduce_every_printed_coefficient_at_5_digits(fit):
    num, den = idf.full_model_coefficients(THETA3, idf.RadialParameters.from_array(fit.x))
    n_checked = 0
    for i, row in enumerate(rep.FULL_NUMERATORS):
        for j, poly in enumerate(row):
            printed, digits = poly.coefficients(), poly.significant_digits()
            for p in range(poly.degree + 1):
                c = num[i, j, poly.degree - p]
                if p in digits:
                    assert _round(c, digits[p]) == printed[poly.degree - p], (poly.name, p, c)
                    n_checked += 1
                else:  # not printed: zero in the report; structural zero of the model
                    assert abs(c) <= 1e-9 * np.max(np.abs(num[i, j])), (poly.name, p, c)
    printed = rep.FULL_DENOMINATOR.coefficients()
    for p, d in rep.FULL_DENOMINATOR.significant_digits().items():
        assert _round(den[8 - p], d) == printed[8 - p]
        n_checked += 1
    assert den[0] == pytest.approx(1.0, abs=1e-14)
    assert np.all(np.abs(den[[1, 3, 5, 6, 7, 8]]) <= 1e-9 * np.max(np.abs(den)))
    assert n_checked == 19
    assert fit.margin > 0.2  # the centre keeps >= 20 % of half a unit of the last digit free


def test_identification_is_unique_from_random_starts(fit):
    rng = np.random.default_rng(0)
    for _ in range(3):
        start = np.exp(rng.normal(0.0, 1.0, 5))
        other = idf.identify_radial_parameters(x0=start)
        assert np.all(other.x >= fit.lower * (1 - 1e-9)) and np.all(other.x <= fit.upper * (1 + 1e-9))


def test_ranges_bracket_the_centre_and_are_tight(fit):
    assert np.all(fit.lower < fit.x) and np.all(fit.x < fit.upper)
    assert np.all((fit.upper - fit.lower) / fit.x < 5e-4)  # all five fixed to better than 0.05 %
    # the end points of each range still reproduce the print up to the linearization error
    assert np.all(fit.endpoint_errors <= 1.005)
    # a vector clearly outside a range does not reproduce the print
    printed, digits, _, index = idf.printed_full_model_data()
    h = idf.half_units(printed, digits)
    for a in range(5):
        x = fit.x.copy()
        x[a] = fit.upper[a] + 2 * (fit.upper[a] - fit.lower[a])
        num, den = idf.full_model_coefficients(THETA3, idf.RadialParameters.from_array(x))
        comp = np.array([den[e[1]] if e[0] == "den" else num[e[1], e[2], e[3]] for e in index])
        assert np.max(np.abs(comp - printed) / h) > 1.0, idf.RADIAL_PARAMETER_NAMES[a]


def test_equal_links_and_stiffnesses_are_consistent_with_the_print(fit):
    # l = l2/l3 = 1 and k = Kb2/Kb3 = 1 lie inside the identified ranges
    names = list(fit.names)
    for name in ("l", "k"):
        a = names.index(name)
        assert fit.lower[a] <= 1.0 <= fit.upper[a]


# ---------------------------------------------------------------------------------------------
# The radial model: independent numerical checks of the closed-form M̄_r, K̄_r


def _tip_positions(q, theta3, l):
    """Planar positions (units of l3) of m2 and m3 for q = [θ2, v̄2, φ2, θ3-offset, v̄3rel]."""
    th2, v2, phi2, dth3, v3rel = q
    e1 = np.array([np.cos(th2), np.sin(th2)])
    n1 = np.array([-np.sin(th2), np.cos(th2)])
    p2 = l * e1 + v2 * n1
    alpha = th2 + phi2 + theta3 + dth3
    p3 = p2 + np.array([np.cos(alpha), np.sin(alpha)]) + v3rel * np.array([-np.sin(alpha), np.cos(alpha)])
    return p2, p3


def test_mass_matrix_from_numerical_kinematics():
    rng = np.random.default_rng(1)
    for _ in range(3):
        params = idf.RadialParameters(*np.exp(rng.normal(0, 0.5, 5)))
        theta3 = rng.uniform(-np.pi, np.pi)
        M, _ = idf.radial_matrices(theta3, params)
        # velocities of the masses as linear maps of q̄' = [θ2', v̄2', θ3', v̄3'] at rest:
        # v̄3 = v3rel + φ2 (units of l3), so v3rel' = v̄3' - φ2' and φ2 drops out.
        h = 1e-6
        q0 = np.array([0.3, 0.0, 0.0, 0.0, 0.0])
        maps = {"m2": np.zeros((2, 4)), "m3": np.zeros((2, 4))}
        # columns: derivative along each generalized velocity direction
        directions = [
            np.array([1, 0, 0, 0, 0.0]),  # θ2
            np.array([0, 1, 0, 0, 0.0]),  # v̄2
            np.array([0, 0, 0, 1, 0.0]),  # θ3
            np.array([0, 0, 0, 0, 1.0]),  # v̄3 (at fixed φ2)
        ]
        for col, d in enumerate(directions):
            pp = _tip_positions(q0 + h * d, theta3, params.l)
            pm = _tip_positions(q0 - h * d, theta3, params.l)
            maps["m2"][:, col] = (pp[0] - pm[0]) / (2 * h)
            maps["m3"][:, col] = (pp[1] - pm[1]) / (2 * h)
        # φ2 with v3rel compensating (v̄3 fixed) moves nothing to first order
        d = np.array([0, 0, 1, 0, -1.0])
        pp, pm = _tip_positions(q0 + h * d, theta3, params.l), _tip_positions(q0 - h * d, theta3, params.l)
        assert np.allclose((pp[1] - pm[1]) / (2 * h), 0, atol=1e-8)
        expected = params.m * maps["m2"].T @ maps["m2"] + maps["m3"].T @ maps["m3"]
        expected[0, 0] += params.j2
        expected[2, 2] += params.j3
        np.testing.assert_allclose(M, expected, rtol=1e-8, atol=1e-8)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_stiffness_matrix_is_the_static_condensation_of_the_cantilever_energies():
    rng = np.random.default_rng(2)
    for _ in range(3):
        params = idf.RadialParameters(*np.exp(rng.normal(0, 0.5, 5)))
        _, K = idf.radial_matrices(0.7, params)
        k, l = params.k, params.l  # noqa: E741
        # strain energy / (Kb3 l3^2) in [v̄2, v̄3, φ2, φ3], v3rel = v̄3 - φ2:
        # 2 k (3 v̄2² - 3 l v̄2 φ2 + l² φ2²) + 2 (3 v3rel² - 3 v3rel φ3 + φ3²)
        Kb = lambda kk, ll: 2 * kk * np.array([[6, -3 * ll], [-3 * ll, 2 * ll**2]])  # noqa: E731
        T = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 1, -1, 0], [0, 0, 0, 1.0]])  # [v̄2, φ2, v3rel, φ3]
        H = np.zeros((4, 4))
        H[:2, :2] = Kb(k, l)
        H[2:, 2:] = Kb(1.0, 1.0)
        Hq = T.T @ H @ T  # in [v̄2, v̄3, φ2, φ3]
        Kc = Hq[:2, :2] - Hq[:2, 2:] @ np.linalg.solve(Hq[2:, 2:], Hq[2:, :2])
        np.testing.assert_allclose(K[np.ix_([1, 3], [1, 3])], Kc, rtol=1e-12)
        assert np.all(K[[0, 2], :] == 0) and np.all(K[:, [0, 2]] == 0)
        np.testing.assert_array_equal(K, K.T)


def test_printed_asymmetric_stiffness_cannot_reproduce_the_print():
    """The print's K̄_r[4,2] = -13kℓ/Δ2 (instead of -18kℓ/Δ2) does not fit the printed numbers."""
    printed, digits, labels, index = idf.printed_full_model_data()

    def fun(x):
        params = idf.RadialParameters.from_array(x)
        M, K = idf.radial_matrices(THETA3, params)
        K = K.copy()
        K[3, 1] = -13 * params.k * params.l / (4 * params.k * params.l**2 + 3)
        num, den = idf.second_order_transfer_coefficients(M, K, idf.RADIAL_B, idf.RADIAL_C)
        return np.array([den[e[1]] if e[0] == "den" else num[e[1], e[2], e[3]] for e in index])

    with pytest.raises(FlexredValueError, match="no unknowns reproduce"):
        idf.fit_to_printed_digits(fun, printed, digits, idf.RADIAL_PARAMETER_NAMES, np.ones(5), labels=labels)


def test_half_stiffness_convention_cannot_reproduce_the_print():
    """K̄_r must be the Hessian of U = 2 K_b (3v² - 3ℓvφ + ℓ²φ²), K_b = EI/ℓ³ (not of eq. 7 as printed)."""
    printed, digits, labels, index = idf.printed_full_model_data()

    def fun(x):
        M, K = idf.radial_matrices(THETA3, idf.RadialParameters.from_array(x))
        num, den = idf.second_order_transfer_coefficients(M, K / 2, idf.RADIAL_B, idf.RADIAL_C)
        return np.array([den[e[1]] if e[0] == "den" else num[e[1], e[2], e[3]] for e in index])

    with pytest.raises(FlexredValueError, match="no unknowns reproduce"):
        idf.fit_to_printed_digits(fun, printed, digits, idf.RADIAL_PARAMETER_NAMES, np.ones(5), labels=labels)


def test_stiffness_scale_as_a_sixth_unknown_is_two():
    """Erratum E2-3: fitting the scale of K̄_r (in units of the Hessian of ½·U_printed) together with
    the five parameters gives 2 (the exact cantilever energy), fixed to 1e-4 by the 19 NUM/DEN values."""
    printed, digits, labels, index = idf.printed_full_model_data()

    def fun(x):
        M, K = idf.radial_matrices(THETA3, idf.RadialParameters.from_array(x[:5]))
        num, den = idf.second_order_transfer_coefficients(M, K * x[5] / 2, idf.RADIAL_B, idf.RADIAL_C)
        return idf.pick_coefficients(num, den, index)

    fit = idf.fit_to_printed_digits(fun, printed, digits, idf.RADIAL_PARAMETER_NAMES + ("scale",), np.ones(6),
                                    labels=labels)  # fmt: skip
    assert fit.margin > 0
    assert fit.lower[5] <= 2.0 <= fit.upper[5] and fit.upper[5] - fit.lower[5] < 2e-4
    assert abs(fit.x[5] - 2.0) < 1e-4


def test_transfer_coefficients_agree_with_state_space_evaluation():
    rng = np.random.default_rng(3)
    params = idf.RadialParameters(*np.exp(rng.normal(0, 0.5, 5)))
    M, K = idf.radial_matrices(1.1, params)
    num, den = idf.second_order_transfer_coefficients(M, K, idf.RADIAL_B, idf.RADIAL_C)
    A, B, C = idf.radial_state_space(1.1, params)
    for s in (0.3 + 2.0j, 1.5 - 0.7j, 4.0j + 0.1):
        H = C @ np.linalg.solve(s * np.eye(8) - A, B)
        Hp = np.polyval(num.reshape(8, -1).T, s).T.reshape(4, 2) / np.polyval(den, s)
        np.testing.assert_allclose(Hp, H, rtol=1e-9)


def _h3_radial_model():
    """The derived radial model: ``symbolic_model("radial")`` (derived from the 13-coordinate energies)."""
    from flexred.models.manipulator.symbolic import symbolic_model  # no skip: the cross-check must run

    return symbolic_model("radial")


def test_independent_radial_model_agrees_with_symbolic_derivation():
    """Cross-check against the sympy derivation from the 13-coordinate energies (eqs. 6-12)."""
    import sympy as sp

    model = _h3_radial_model()
    np.testing.assert_array_equal(np.asarray(model.B, dtype=float), idf.RADIAL_B)
    symbols = {str(x): x for x in sp.Matrix(model.M).free_symbols | sp.Matrix(model.K).free_symbols}
    assert set(symbols) <= set(idf.RADIAL_PARAMETER_NAMES) | {"theta1", "theta2", "theta3"}, symbols
    rng = np.random.default_rng(4)
    for _ in range(4):
        values = dict(zip(idf.RADIAL_PARAMETER_NAMES, np.exp(rng.normal(0, 0.5, 5)).tolist()))
        angles = dict(zip(("theta1", "theta2", "theta3"), rng.uniform(-np.pi, np.pi, 3).tolist()))
        subs = {sym: (values | angles)[name] for name, sym in symbols.items()}
        M = np.array(sp.Matrix(model.M).subs(subs).evalf(), dtype=float)
        K = np.array(sp.Matrix(model.K).subs(subs).evalf(), dtype=float)
        M_ref, K_ref = idf.radial_matrices(angles["theta3"], idf.RadialParameters(**values))
        np.testing.assert_allclose(M, M_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(K, K_ref, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input


def test_bad_parameters_raise():
    with pytest.raises(ParameterError, match="j2"):
        idf.RadialParameters(-1.0, 1, 1, 1, 1)
    with pytest.raises(ParameterError, match=r"l: got 0.0, expected a finite number > 0"):
        idf.RadialParameters(1, 1, 1, 0.0, 1)
    with pytest.raises(ParameterError, match="j3: got inf"):
        idf.RadialParameters(1, float("inf"), 1, 1, 1)
    with pytest.raises(FlexredValueError, match=r"theta3_deg: got nan, expected a finite angle \[deg\]"):
        idf.identify_radial_parameters(theta3_deg=float("nan"))
    with pytest.raises(ParameterError, match="k"):
        idf.RadialParameters(1, 1, 1, 1, float("nan"))
    with pytest.raises(FlexredTypeError, match="m"):
        idf.RadialParameters(1, 1, "0.4", 1, 1)
    with pytest.raises(FlexredValueError, match="shape"):
        idf.RadialParameters.from_array([1, 2, 3])
    with pytest.raises(FlexredTypeError, match="params"):
        idf.radial_matrices(0.5, [1, 1, 1, 1, 1])
    with pytest.raises(FlexredValueError, match="theta3"):
        idf.radial_matrices(float("inf"), idf.RadialParameters(1, 1, 1, 1, 1))
    with pytest.raises(FlexredTypeError, match="theta3"):
        idf.radial_matrices("60", idf.RadialParameters(1, 1, 1, 1, 1))


def test_bad_fit_arguments_raise():
    fun = lambda x: x  # noqa: E731
    with pytest.raises(FlexredValueError, match="x0"):
        idf.fit_to_printed_digits(fun, np.ones(2), np.array([5, 5]), ("a", "b"), np.array([1.0, -1.0]))
    with pytest.raises(FlexredValueError, match="x0"):
        idf.fit_to_printed_digits(fun, np.ones(2), np.array([5, 5]), ("a", "b"), np.ones(3))
    with pytest.raises(FlexredValueError, match="digits"):
        idf.fit_to_printed_digits(fun, np.ones(2), np.array([5]), ("a", "b"), np.ones(2))
    with pytest.raises(FlexredValueError, match="printed"):
        idf.half_units(np.array([1.0, 0.0]), np.array([5, 5]))


def test_closed_form_matches_a_sympy_derivation_by_difference():
    """M̄_r = Hessian of T, K̄_r = static condensation of U over φ_z2, φ_z3 (sympy, simplify(diff) == 0)."""
    sp = pytest.importorskip("sympy")
    j2, j3, m, l, k, th3 = sp.symbols("j2 j3 m l k theta3", positive=True)
    c = sp.cos(th3)
    d = sp.symbols("th2d v2d th3d v3d")
    a_ = l * d[0] + d[1]  # m2 velocity / l3 along link 2's normal
    b_ = d[0] + d[2] + d[3]  # m3's extra velocity / l3 along link 3's normal
    T = sp.Rational(1, 2) * (j2 * d[0] ** 2 + j3 * d[2] ** 2 + m * a_**2 + a_**2 + b_**2 + 2 * c * a_ * b_)
    M = sp.hessian(T, d)
    v2, v3, p2, p3 = sp.symbols("v2 v3 phi2 phi3")
    v3rel = v3 - p2
    U = 2 * k * (3 * v2**2 - 3 * l * v2 * p2 + l**2 * p2**2) + 2 * (3 * v3rel**2 - 3 * v3rel * p3 + p3**2)
    H = sp.hessian(U, (v2, v3, p2, p3))
    Kc = H[:2, :2] - H[:2, 2:] * H[2:, 2:].inv() * H[2:, :2]
    delta2 = 4 * k * l**2 + 3
    K_expected = sp.Matrix(
        [[12 * k * (k * l**2 + 3) / delta2, -18 * k * l / delta2], [-18 * k * l / delta2, 12 * k * l**2 / delta2]]
    )
    assert sp.simplify(Kc - K_expected) == sp.zeros(2, 2)
    # and the numeric closed form equals the symbolic matrices at a few points
    rng = np.random.default_rng(5)
    for _ in range(2):
        vals = np.exp(rng.normal(0, 0.5, 5))
        angle = float(rng.uniform(-3, 3))
        subs = dict(zip((j2, j3, m, l, k), vals.tolist())) | {th3: angle}
        Mn, Kn = idf.radial_matrices(angle, idf.RadialParameters(*vals))
        np.testing.assert_allclose(np.array(M.subs(subs), dtype=float), Mn, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(np.array(Kc.subs(subs), dtype=float), Kn[np.ix_([1, 3], [1, 3])], rtol=1e-12)


def test_second_order_model_matches_the_state_space_used_in_the_fits():
    params = idf.RadialParameters(0.04, 0.013, 0.38, 1.0, 1.0)
    model = idf.radial_second_order(THETA3, params)
    assert model.n_rigid == 2 and model.outputs == ("theta2", "vbar_y2", "theta3", "vbar_y3")
    A, B, C = idf.radial_state_space(THETA3, params)
    A2, B2, C2, D2 = model.state_matrices()
    for s in (0.2 + 1.0j, 3.0j + 0.05):
        H1 = C @ np.linalg.solve(s * np.eye(8) - A, B)
        H2 = C2 @ np.linalg.solve(s * np.eye(8) - A2, B2)
        np.testing.assert_allclose(H1, H2, rtol=1e-12)
