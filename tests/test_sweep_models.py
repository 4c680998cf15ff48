"""The sweep on the generated manipulator models: angle dependence, and Example 2 reproduced through it.

These use ``flexred.models.manipulator.symbolic`` and ``codegen`` directly (``flexred.codegen.from_symbolic`` with
a private cache), independent of the default parameter set.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from flexred.reduction.sweep import sweep

SHIFT = 0.2
#: radial-only parameters do not matter for j1, kt; arbitrary positive values for the others
PARAMS = dict(j1=0.5, j2=0.037, j3=0.013, m=0.38, l=1.0, k=1.0, kt=0.7)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from flexred import codegen
    from flexred.models.manipulator.symbolic import symbolic_model

    cache = tmp_path_factory.mktemp("codegen-cache")
    return {name: codegen.from_symbolic(symbolic_model(name), backend="casadi", cache_dir=cache, compile=False)
            for name in ("radial", "tangential", "coupled")}  # fmt: skip


def test_radial_depends_on_theta3_only(generated):
    ds = sweep(
        generated["radial"],
        theta2="0:90:4",
        theta3="0:180:7",
        shift=SHIFT,
        method="shifted_bt",
        params=PARAMS,
        progress=False,
    )
    for var in ("M", "K", "hsv", "A_r", "bound", "step_error", "poles_full", "poles_reduced"):
        values = ds[var].values
        assert np.array_equal(values, np.broadcast_to(values[:1], values.shape), equal_nan=True), var
    assert not np.allclose(ds.hsv.values[0, 0], ds.hsv.values[0, 3], rtol=1e-3)
    assert ds.attrs["order_requested"] == 7 and (ds.n_rigid.values == 2).all()


@pytest.mark.parametrize("name", ["tangential", "coupled"])
def test_tangential_and_coupled_depend_on_theta2_and_theta3(name, generated):
    ds = sweep(
        generated[name],
        theta2="10:80:3",
        theta3="20:160:3",
        shift=SHIFT,
        method="shifted_bt",
        params=PARAMS,
        horizon=None,
        progress=False,
    )
    f = ds.frequencies.values
    assert np.abs(f[0] - f[1]).max() > 1e-3 * f.max()  # along θ2
    assert np.abs(f[:, 0] - f[:, 1]).max() > 1e-3 * f.max()  # along θ3


def test_no_model_depends_on_theta1(generated):
    base = sweep(
        generated["coupled"],
        theta2=[30.0],
        theta3=[70.0],
        shift=SHIFT,
        method="shifted_bt",
        params=PARAMS,
        horizon=None,
        progress=False,
    )
    turned = sweep(generated["coupled"], theta2=[30.0], theta3=[70.0], theta1=123.0, shift=SHIFT, method="shifted_bt", params=PARAMS, horizon=None,
                   progress=False)  # fmt: skip
    assert np.allclose(turned.M.values, base.M.values, rtol=0, atol=1e-14 * np.abs(base.M.values).max())
    assert np.allclose(turned.hsv.values, base.hsv.values, rtol=1e-12)


def _round_to_printed(value: float, literal: str) -> bool:
    mantissa, exponent = literal.lower().split("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    half_unit = 0.5 * 10.0 ** (int(exponent) - decimals)
    return abs(value - float(literal)) <= half_unit * (1 + 1e-9)


def test_example2_denominators_through_the_sweep(generated):
    """At θ2 = θ3 = 60° with the parameters and shift identified from the print (reduction.studies),
    the sweep's full and reduced poles give DEN and DENR at the printed 5 significant digits
    (models/report/example2.py)."""
    from flexred.models.report import example2 as printed
    from flexred.reduction.studies.example2 import identify_parameters_and_shift

    _, joint = identify_parameters_and_shift()
    j2, j3, m, l, k, a = joint.x
    params = dict(PARAMS, j2=j2, j3=j3, m=m, l=l, k=k)
    ds = sweep(generated["radial"], theta2=[60.0], theta3=[60.0], order=printed.REDUCED_ORDER, shift=float(a), params=params, method="shifted_bt",
               progress=False)  # fmt: skip
    point = ds.isel(theta2=0, theta3=0)
    for poles, polynomial in (
        (point.poles_full.values, printed.FULL_DENOMINATOR),
        (point.poles_reduced.values, printed.REDUCED_DENOMINATOR),
    ):
        coefficients = np.real(np.poly(poles))  # monic, highest power first
        for power, literal in polynomial.terms:
            if literal == "1":  # the monic leading coefficient
                continue
            value = coefficients[polynomial.degree - power]
            assert _round_to_printed(value, literal), (polynomial.name, power, value, literal)
    # the real pole at +0.1412 and two flexible pairs with Re > 0 (about 7e-6 and 8e-4), as DENR's roots
    assert int(point.n_rhp_poles) == 5


def _documented_dependence() -> dict[str, tuple[set[str], set[str]]]:
    """model -> (angles it depends on, angles it does not), from the table of docs/sweep.md."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "sweep.md").read_text(encoding="utf-8")
    section = text[text.index("## Which angles each model depends on") :].split("\n## ")[0]
    table = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = re.match(r"`(\w+)`", cells[0]) if cells and cells[0].startswith("`") else None
        if name and len(cells) == 4:
            depends = re.sub(r"\(.*?\)", "", cells[2])  # the explanations in brackets name other symbols
            table[name.group(1)] = ({f"theta{d}" for d in re.findall(r"θ(\d)", depends)},
                                    {f"theta{d}" for d in re.findall(r"θ(\d)", cells[3])})  # fmt: skip
    return table


@pytest.mark.parametrize("name", ["radial", "tangential", "coupled"])
def test_docs_say_which_angles_each_model_depends_on(name, generated):
    """The table of docs/sweep.md against M, K of the generated model: each angle turned alone
    from random configurations changes M or K exactly when the table says the model depends on it."""
    depends, independent = _documented_dependence()[name]
    assert depends and depends.isdisjoint(independent) and depends | independent == {"theta1", "theta2", "theta3"}
    model = generated[name]
    rng = np.random.default_rng(17)
    base = rng.uniform(-np.pi, np.pi, size=(8, 3))
    M0, K0 = model.M_K_batch(base, PARAMS)
    scale = max(np.abs(M0).max(), np.abs(K0).max())
    for j, angle in enumerate(("theta1", "theta2", "theta3")):
        turned = base.copy()
        turned[:, j] += rng.uniform(0.3, 2.5, size=8)
        M1, K1 = model.M_K_batch(turned, PARAMS)
        change = max(np.abs(M1 - M0).max(), np.abs(K1 - K0).max())
        if angle in depends:
            assert change > 1e-6 * scale, (name, angle, change)
        else:
            assert change <= 1e-13 * scale, (name, angle, change)
