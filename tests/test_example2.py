"""Example 2 of CMU-RI-TR-92-08: printed numbers, recovered shift, reduced model, CLI output.

Reference values: NUM_ij/DEN and NR_ij/DENR as printed in section 4, Example 2 (5 significant
digits each, models/report/example2.py). "Reproduced" means: the computed coefficient rounded to
the printed number of significant digits (5) equals the printed value; powers the report does
not print must vanish (|c| <= 1e-8 * largest coefficient of the polynomial).
"""

from __future__ import annotations

import json
import pathlib
import re

import numpy as np
import pytest

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.manipulator import identify as idf
from flexred.models.report import example2 as rep
from flexred.reduction.studies import example2 as ex2


@pytest.fixture(scope="module")
def fits():
    return ex2.identify_parameters_and_shift()


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    outdir = tmp_path_factory.mktemp("example2")
    return ex2.reproduce(outdir), outdir


# ---------------------------------------------------------------------------------------------
# The printed-number module


def _ocr_mantissas(ocr: str) -> list[str]:
    # "s^{2}.0660e" (NR_31, erratum E2-8) is the damaged "s + 2.0660e"
    return [a + "." + b for a, b in re.findall(r"(\d)\}?\.(\d{4})", ocr)]


def test_every_printed_value_has_provenance_and_5_digits():
    polys = rep.all_polynomials()
    assert len(polys) == 18
    for poly in polys:
        assert poly.source.startswith("CMU-RI-TR-92-08, section 4, Example 2")
        assert poly.ocr.startswith(poly.name.replace("_", "_{", 1) + "}") or poly.ocr.startswith(poly.name)
        literals = [lit for _, lit in poly.terms if lit != "1"]
        # every printed mantissa of the OCR line is stored, in order, and nothing else
        assert [lit.lstrip("-").split("e")[0] for lit in literals] == _ocr_mantissas(poly.ocr), poly.name
        assert set(poly.significant_digits().values()) == {5}
        if poly.output is not None:
            assert poly.output in rep.OUTPUTS and poly.input in rep.INPUTS
            assert any("i = output" in c for c in poly.corrections)
    # the OCR damage is recorded where it is
    damaged = {p.name: p for p in polys if any("E2-" in c and "E2-1" not in c for c in p.corrections)}
    assert {"NR_12", "NR_21", "NR_31", "NR_32", "NR_41"} <= set(damaged)
    assert "D + 03" in damaged["NR_21"].ocr and "s^{2}.0660e" in damaged["NR_31"].ocr


def test_index_convention_i_is_output():
    # NUM_12 = NUM_31 (θ2/τ3 = θ3/τ2, reciprocity); NUM_ij has j = 1..2 only
    np.testing.assert_array_equal(rep.FULL_NUMERATORS[0][1].coefficients(), rep.FULL_NUMERATORS[2][0].coefficients())
    assert len(rep.FULL_NUMERATORS) == 4 and all(len(r) == 2 for r in rep.FULL_NUMERATORS)


def test_printed_module_rejects_bad_terms():
    with pytest.raises(FlexredValueError, match="powers"):
        rep.PrintedPolynomial(name="X", terms=((9, "1.0"),), degree=8, ocr="X")


# ---------------------------------------------------------------------------------------------
# Shift recovery and the reduced model


def test_shift_from_the_printed_denominator(fits):
    full_fit, joint = fits
    a = ex2.shift_from_denominator(idf.RadialParameters.from_array(full_fit.x))
    # DENR's s^6 coefficient alone, with the parameters of NUM/DEN, fixes a to ~1e-5
    assert abs(a - joint.x[5]) < 1e-5
    assert joint.lower[5] < joint.x[5] < joint.upper[5]
    assert joint.upper[5] - joint.lower[5] < 5e-6
    # the report's shift was a = 0.2 (normalized): inside the recovered interval
    assert joint.lower[5] <= 0.2 <= joint.upper[5]


def test_joint_parameters_and_shift_reproduce_all_72_printed_coefficients(fits):
    full_fit, joint = fits
    assert joint.errors.size == 72
    assert joint.margin > 0  # every |error| < half a unit of the 5th digit
    # the joint parameters stay inside the ranges fixed by NUM/DEN alone
    assert np.all(joint.x[:5] >= full_fit.lower) and np.all(joint.x[:5] <= full_fit.upper)


def test_reduced_model_reproduces_every_printed_nr_denr_coefficient(fits):
    _, joint = fits
    red = ex2.reduce_radial(idf.RadialParameters.from_array(joint.x[:5]), float(joint.x[5]))
    rows = ex2.compare_with_print(red.num, red.den, rep.REDUCED_NUMERATORS, rep.REDUCED_DENOMINATOR)
    printed_rows = [r for r in rows if r["digits"] is not None]
    assert len(printed_rows) == 53
    for r in printed_rows:
        assert float(f"{r['computed']:.4e}") == r["printed"], r
    bad = [r for r in rows if not r["ok"]]
    assert not bad
    # the factor s^2 of DENR and of NR_21, NR_22, NR_41, NR_42: the rigid double pole is kept
    assert abs(red.den[-1]) < 1e-8 * np.max(np.abs(red.den)) and abs(red.den[-2]) < 1e-8 * np.max(np.abs(red.den))


def test_reduced_model_has_the_printed_right_half_plane_pole(fits):
    _, joint = fits
    red = ex2.reduce_radial(idf.RadialParameters.from_array(joint.x[:5]), float(joint.x[5]))
    poles = np.linalg.eigvals(red.A)
    real_rhp = poles[(np.abs(poles.imag) < 1e-9) & (poles.real > 1e-3)]
    assert real_rhp.size == 1
    # real root of the printed quintic of DENR, and its uncertainty from the printed rounding
    quintic = rep.REDUCED_DENOMINATOR.coefficients()[:6]
    roots = np.roots(quintic)
    printed_pole = roots[np.argmin(np.abs(roots.imag) + (roots.real < 0))].real
    h = idf.half_units(quintic[1:], np.full(5, 5))
    dp = np.polyder(quintic)
    sensitivity = np.array([printed_pole ** (5 - q) for q in range(1, 6)]) / abs(np.polyval(dp, printed_pole))
    tolerance = float(np.sum(sensitivity * h))
    assert abs(real_rhp[0].real - printed_pole) <= tolerance
    assert 0.14 < real_rhp[0].real < 0.143


def test_printed_denr_is_unstable_whatever_its_rounding():
    """Erratum E2-9: the printed quintic of DENR has roots in the right half plane. First-order
    bound of each root's real part over the rounding box of its 5 printed coefficients (half a
    unit of the 5th digit each): the real root and the pair near ±8.25j are in the RHP for every
    polynomial that rounds to the print; the sign of the pair near ±12.73j is not fixed by it."""
    quintic = rep.REDUCED_DENOMINATOR.coefficients()[:6]
    h = idf.half_units(quintic[1:], np.full(5, 5))
    dp = np.polyder(quintic)
    roots = [z for z in np.roots(quintic) if z.imag >= 0]
    bounds = {}
    for z in roots:
        sensitivity = np.array([z ** (5 - q) for q in range(1, 6)]) / np.polyval(dp, z)
        bounds[round(float(z.imag))] = (float(z.real), float(np.sum(np.abs(sensitivity.real) * h)))
    assert sorted(bounds) == [0, 8, 13]
    for key in (0, 8):
        re, bound = bounds[key]
        assert re - bound > 0, (key, re, bound)
    re, bound = bounds[13]
    assert 0 < re < bound  # +1.0e-5 as printed, but within the rounding uncertainty (1.5e-5)


def test_full_model_hankel_singular_values_are_distinct(fits):
    # distinct HSVs: the truncation to 7 states (and hence NR/DENR) is unique
    _, joint = fits
    red = ex2.reduce_radial(idf.RadialParameters.from_array(joint.x[:5]), float(joint.x[5]))
    hsv = red.hankel_singular_values
    assert np.all(np.diff(hsv) < 0)
    assert np.min(-np.diff(hsv) / hsv[:-1]) > 1e-3


# ---------------------------------------------------------------------------------------------
# reproduce() / format_text() (the part `flexred reproduce example2` runs)


def test_reproduce_writes_figure_and_documented_keys(reproduced):
    result, outdir = reproduced
    json.dumps(result)  # JSON-serialisable
    png = outdir / "example2_figure4.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert set(result["parameters"]) == set(idf.RADIAL_PARAMETER_NAMES)
    assert isinstance(result["shift"], float)
    full_num = np.array(result["full"]["num"])
    red_num = np.array(result["reduced"]["num"])
    assert full_num.shape == (4, 2, 9) and len(result["full"]["den"]) == 9
    assert red_num.shape == (4, 2, 8) and len(result["reduced"]["den"]) == 8
    assert result["full"]["den"][0] == pytest.approx(1.0) and result["reduced"]["den"][0] == pytest.approx(1.0)
    assert result["full"]["summary"]["matched"] == 19 and result["reduced"]["summary"]["matched"] == 53
    # json key documentation is complete, in both directions
    doc = (pathlib.Path(__file__).parents[1] / "docs" / "reproduce.md").read_text(encoding="utf-8")
    doc = doc.split("### Example 2", 1)[1].split("\n## ", 1)[0]
    for key in result:
        assert f"`example2.{key}" in doc, key
    for part in ("full", "reduced"):
        for key in result[part]:
            assert f"`example2.{part}.{key}" in doc, f"{part}.{key}"
    documented = re.findall(r"`example2\.([A-Za-z0-9_.]+)(?:\[[ij]\])*`", doc)
    assert len(documented) >= 20
    for path in documented:
        node = result
        for name in path.split("."):
            assert isinstance(node, dict) and name in node, f"documented key example2.{path} is not produced"
            node = node[name]


def test_reported_models_from_generated_code_agree_with_the_closed_form(reproduced):
    """The reported models come from codegen.load('radial') (the sympy derivation)."""
    check = reproduced[0]["cross_check"]
    assert check["max_abs_difference_M"] <= 1e-13 and check["max_abs_difference_K"] <= 1e-13
    assert check["max_rel_difference_full_coefficients"] <= 1e-11
    assert check["max_rel_difference_reduced_coefficients"] <= 1e-8


def test_reproduce_step_responses_are_close(reproduced):
    result, _ = reproduced
    err = np.array(result["step"]["max_abs_error"])
    scale = np.array(result["step"]["max_abs_full"])
    # on [0, 10] the reduced model follows the full one within 6 % of each response's range
    assert np.all(err <= 0.06 * scale)


def test_format_text_lists_everything(reproduced):
    result, _ = reproduced
    text = ex2.format_text(result)
    assert "Recovered shift a = 0.2" in text
    assert "19/19 printed coefficients" in text and "53/53 printed coefficients" in text
    assert text.count(" yes") == 72 and " NO" not in text


def test_bad_input_raises():
    params = idf.RadialParameters(1, 1, 1, 1, 1)
    with pytest.raises(FlexredValueError, match="shift"):
        ex2.reduce_radial(params, -0.1)
    with pytest.raises(FlexredTypeError, match="outdir"):
        ex2.reproduce(3)
    with pytest.raises(FlexredValueError, match="bracket"):
        ex2.shift_from_denominator(params, bracket=(1.0, 0.5))
    with pytest.raises(FlexredValueError, match="NUM_11"):
        ex2.compare_with_print(np.zeros((4, 2, 5)), np.zeros(9), rep.FULL_NUMERATORS, rep.FULL_DENOMINATOR)
    with pytest.raises(FlexredValueError, match="horizon"):
        ex2.step_responses(None, None, horizon=-1.0)
    with pytest.raises(FlexredTypeError, match="full_model"):
        ex2.step_responses(params, None)
    with pytest.raises(FlexredTypeError, match="params"):
        ex2.generated_full_model([1, 1, 1, 1, 1])


def test_package_defaults_and_documented_ranges_are_the_computed_ones(fits):
    """DEFAULT_NORMALIZED, EXAMPLE2_SHIFT and the numbers of docs/errata.md (E2-4) come from the
    joint identification (not typed in independently): the stored defaults are its centre (to
    their 10 digits, 1e-9 relative), inside its ranges, and every value and range end point the
    erratum prints is the computed one rounded to the printed decimals."""
    from flexred.models.manipulator.parameters import CHOSEN_RANGES, DEFAULT_NORMALIZED, EXAMPLE2_RANGES, EXAMPLE2_SHIFT

    _, joint = fits
    stored = np.array([DEFAULT_NORMALIZED[n] for n in idf.RADIAL_PARAMETER_NAMES] + [EXAMPLE2_SHIFT])
    np.testing.assert_allclose(stored, joint.x, rtol=1e-9)
    assert np.all(joint.lower <= stored) and np.all(stored <= joint.upper)
    assert tuple(EXAMPLE2_RANGES) == joint.names
    # The end points are vertices of a linear program on the linearization at the centre; they are
    # defined only to that linearization's error: the nonlinear rounding error at them exceeds one
    # half unit by up to max(endpoint_errors) - 1 (3.2e-3 here), and bisecting the nonlinear
    # boundary along each centre-to-vertex segment moves the vertex by up to 1.3 (max ee - 1)
    # times the range's width (j2 lower; measured under Prescott and Haswell). The vertices
    # themselves move with the BLAS kernel's rounding in the finite-difference Jacobian (1e-10 to
    # 3e-8 relative). So each stored 8-digit end point is compared at 2 (max ee - 1) * width plus
    # half a unit of its 8th digit. Before: rtol 1e-7, failed under OPENBLAS_CORETYPE=Haswell on
    # another EPYC (m lower: stored 0.38460694, computed 0.3846068932; 1.2e-7 relative). Now
    # 1.4e-9 (j3) to 5.6e-7 (m, whose range is 8.7e-5 wide) relative: tighter than before for
    # j2, j3, l, a, looser for m, k; an end point wrong by 1.3 % of its range's width fails.
    linearization = 2.0 * (float(joint.endpoint_errors.max()) - 1.0) * (joint.upper - joint.lower)
    for bound, stored_side in ((joint.lower, 0), (joint.upper, 1)):
        stored_bound = np.array([EXAMPLE2_RANGES[n][stored_side] for n in joint.names])
        eighth_digit = 0.5 * 10.0 ** (np.floor(np.log10(np.abs(stored_bound))) - 7)
        assert np.all(np.abs(stored_bound - bound) <= linearization + eighth_digit), (
            stored_bound,
            bound,
            linearization,
        )
    for name, (lo, hi) in CHOSEN_RANGES.items():
        assert lo < DEFAULT_NORMALIZED[name] < hi, name

    errata = (pathlib.Path(__file__).parents[1] / "docs" / "errata.md").read_text(encoding="utf-8")
    entry = errata.split("**E2-4", 1)[1].split("**E2-5", 1)[0]
    number = r"(\d+\.\d+)"
    pattern = rf"(j2|j3|m|ℓ|k|a) = {number} \[{number}, {number}\]"
    found = {name: tuple(values) for name, *values in re.findall(pattern, entry.replace("**", ""))}
    assert set(found) == {"j2", "j3", "m", "ℓ", "k", "a"}, found
    names = {"ℓ": "l"}
    for name, texts in found.items():
        a = list(joint.names).index(names.get(name, name))
        for text, computed in zip(texts, (joint.x[a], joint.lower[a], joint.upper[a])):
            decimals = len(text.split(".")[1])
            assert abs(computed - float(text)) <= 0.5 * 10.0**-decimals * (1 + 1e-9), (name, text, computed)


def test_round_values_l1_k1_m5_13_a02_are_consistent_with_the_whole_print():
    """ℓ = 1, k = 1, m = 5/13, a = 0.2 exactly, with j2, j3 fitted, reproduce all 72 coefficients."""
    pf, df, lf, idx_f = idf.printed_full_model_data()
    pr, dr, lr, idx_r = ex2.printed_reduced_model_data()

    pick = idf.pick_coefficients

    def fun(x):
        params = idf.RadialParameters(x[0], x[1], 5 / 13, 1.0, 1.0)
        num, den = idf.full_model_coefficients(ex2.THETA3, params)
        red = ex2.reduce_radial(params, 0.2)
        return np.concatenate([pick(num, den, idx_f), pick(red.num, red.den, idx_r)])

    # start from the printed NUM_32 leading coefficient 1/j3 and the NUM_11 one
    j3 = 1 / 74.510
    fit = idf.fit_to_printed_digits(
        fun, np.r_[pf, pr], np.r_[df, dr], ("j2", "j3"), np.array([0.04, j3]), labels=lf + lr
    )
    assert fit.margin > 0


def test_package_defaults_reproduce_all_72_printed_coefficients():
    """DEFAULT_NORMALIZED (and EXAMPLE2_SHIFT) as stored reproduce every printed NUM/DEN and
    NR/DENR coefficient at its printed 5 significant digits (half-unit test on each)."""
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED, EXAMPLE2_SHIFT

    pf, df, _, idx_f = idf.printed_full_model_data()
    pr, dr, _, idx_r = ex2.printed_reduced_model_data()
    d = DEFAULT_NORMALIZED
    params = idf.RadialParameters(d["j2"], d["j3"], d["m"], d["l"], d["k"])
    num, den = idf.full_model_coefficients(ex2.THETA3, params)
    red = ex2.reduce_radial(params, EXAMPLE2_SHIFT)

    pick = idf.pick_coefficients

    computed = np.r_[pick(num, den, idx_f), pick(red.num, red.den, idx_r)]
    printed = np.r_[pf, pr]
    # deviation in half units of the last printed digit: rounds to the print iff <= 1
    deviation = np.abs(computed - printed) / idf.half_units(printed, np.r_[df, dr])
    assert computed.size == 72
    assert np.all(deviation <= 1.0), np.max(deviation)


def test_cli_reproduce_example2_writes_png_and_json(tmp_path, capsys):
    from flexred.reduction.cli import main

    status = main(["reproduce", "example2", "--outdir", str(tmp_path / "fig"), "--json", str(tmp_path / "r.json")])
    assert status == 0
    data = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    result = data["example2"]
    for key in ("parameters", "shift", "full", "reduced"):
        assert key in result
    assert np.array(result["full"]["num"]).shape == (4, 2, 9)
    assert np.array(result["reduced"]["num"]).shape == (4, 2, 8)
    assert (tmp_path / "fig" / "example2_figure4.png").exists()
    assert "Recovered shift a =" in capsys.readouterr().out


def test_reproduction_modules_do_not_import_sympy():
    import subprocess
    import sys

    code = "import sys, flexred.reduction.studies.example2; sys.exit('sympy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
