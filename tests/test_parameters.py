"""Validated, immutable parameter sets (models/manipulator/parameters.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexred.errors import FlexredTypeError, ParameterError
from flexred.models.manipulator.parameters import (
    DEFAULT_NORMALIZED,
    DEFAULT_PHYSICAL,
    NORMALIZED_NAMES,
    PHYSICAL_NAMES,
    NormalizedParameters,
    PhysicalParameters,
    normalize,
    physical_from_normalized,
    time_scale,
    torque_scale,
    validate_angles,
)

GOOD = {"j1": 0.5, "j2": 2.0, "j3": 1.5, "m": 0.7, "l": 1.3, "k": 4.0, "kt": 2.5}


def test_round_trip_and_read_only():
    p = NormalizedParameters.from_mapping(GOOD)
    assert p.as_dict() == GOOD and tuple(p.as_dict()) == NORMALIZED_NAMES
    with pytest.raises(ValueError):
        p.values[0] = 3.0  # read-only array
    with pytest.raises(AttributeError):
        p.values = np.ones(7)  # frozen
    assert p.replace(k=5.0)["k"] == 5.0 and p["k"] == 4.0
    np.testing.assert_array_equal(p.as_array(["k", "l"]), [4.0, 1.3])
    assert p == NormalizedParameters.from_mapping(GOOD) and hash(p) == hash(NormalizedParameters.from_mapping(GOOD))


@pytest.mark.parametrize(
    "value, pattern",
    [(-1.0, "negative"), (0.0, "zero"), (math.nan, "not finite"), (math.inf, "not finite"), (-math.inf, "not finite")],
)
def test_bad_values_are_named(value, pattern):
    with pytest.raises(ParameterError, match=rf"normalized parameter k={value!r} is {pattern}"):
        NormalizedParameters.from_mapping({**GOOD, "k": value})


def test_missing_and_unknown_names():
    with pytest.raises(ParameterError, match=r"missing normalized parameter\(s\) \['kt'\].*j1"):
        NormalizedParameters.from_mapping({n: v for n, v in GOOD.items() if n != "kt"})
    with pytest.raises(ParameterError, match=r"unknown normalized parameter\(s\) \['K'\]; allowed names"):
        NormalizedParameters.from_mapping({**GOOD, "K": 1.0})
    with pytest.raises(ParameterError, match="'mass' is not a normalized parameter"):
        NormalizedParameters.from_mapping(GOOD)["mass"]
    with pytest.raises(ParameterError, match="unknown"):
        NormalizedParameters.from_mapping(GOOD).replace(mass=1.0)
    with pytest.raises(ParameterError, match="need 7 values"):
        NormalizedParameters(values=np.ones(6))


def test_wrong_types():
    with pytest.raises(FlexredTypeError, match="'one'"):
        NormalizedParameters.from_mapping({**GOOD, "m": "one"})
    with pytest.raises(FlexredTypeError, match="True"):
        NormalizedParameters.from_mapping({**GOOD, "m": True})
    with pytest.raises(FlexredTypeError, match="mapping"):
        NormalizedParameters.from_mapping([1, 2, 3])
    with pytest.raises(FlexredTypeError, match="PhysicalParameters"):
        normalize(NormalizedParameters.from_mapping(GOOD))


def test_normalization_of_a_physical_set():
    phys = PhysicalParameters.from_mapping(
        {"J1": 2.0, "J2": 3.0, "J3": 4.0, "m2": 5.0, "m3": 2.0, "l2": 0.6, "l3": 0.5,
         "Kb2": 900.0, "Kb3": 300.0, "Kt2": 50.0, "Kt3": 40.0}
    )  # fmt: skip
    n = normalize(phys)
    assert n["j1"] == pytest.approx(2.0 / (2.0 * 0.25))
    assert n["m"] == pytest.approx(2.5) and n["l"] == pytest.approx(1.2) and n["k"] == pytest.approx(3.0)
    assert n["kt"] == pytest.approx(50.0 / (300.0 * 0.25))
    assert time_scale(phys) == pytest.approx(math.sqrt(150.0)) and torque_scale(phys) == pytest.approx(75.0)
    back = physical_from_normalized(n, m3=2.0, l3=0.5, Kb3=300.0, Kt3=40.0)
    np.testing.assert_allclose(back.as_array(), phys.as_array(), rtol=1e-14)
    with pytest.raises(ParameterError, match="l3=-1"):
        physical_from_normalized(n, l3=-1.0)


def test_defaults_are_consistent():
    assert tuple(DEFAULT_PHYSICAL.as_dict()) == PHYSICAL_NAMES
    assert DEFAULT_PHYSICAL["m3"] == DEFAULT_PHYSICAL["l3"] == DEFAULT_PHYSICAL["Kb3"] == 1.0
    np.testing.assert_allclose(normalize(DEFAULT_PHYSICAL).as_array(), DEFAULT_NORMALIZED.as_array(), rtol=1e-15)
    assert DEFAULT_NORMALIZED["j1"] == DEFAULT_NORMALIZED["j2"]  # documented choice


def test_validate_angles():
    np.testing.assert_array_equal(validate_angles([0, 1, 2]), [0.0, 1.0, 2.0])
    assert validate_angles(np.zeros((4, 3))).shape == (4, 3)
    with pytest.raises(ParameterError, match=r"angles\[1, 2\]=nan is not finite"):
        validate_angles([[0, 0, 0], [0, 0, np.nan]])
    with pytest.raises(ParameterError, match="inf"):
        validate_angles([0, np.inf, 0])
    with pytest.raises(ParameterError, match=r"shape \(2,\)"):
        validate_angles([0, 1])
    with pytest.raises(FlexredTypeError, match="not an array of numbers"):
        validate_angles(["a", "b", "c"])
