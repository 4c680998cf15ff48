"""ArmModel.source_hash: arms that differ in one field each get different hashes (issue 14 item 5).

The hash keys the code cache and the sweep's resume check: two arms with equal hashes silently
share generated code and stored results. Each variant below changes exactly one thing of a base
arm (numeric affine terms, a symbolic part, damping, names, units, ...); every pair must differ,
and an arm rebuilt from the same content must hash equal.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import sympy as sp

from flexred.models.arm.examples import elastic_two_link_matrices
from flexred.models.arm.spec import Damping
from flexred.models.arm.terms import AffineMatrix


@pytest.fixture(scope="module")
def base():
    return dataclasses.replace(elastic_two_link_matrices(), damping=Damping("rayleigh", 0.01, 1e-4), _cache={})


def _nudged_terms(X: AffineMatrix, k: int, factor: float = 1.0 + 2.0**-40) -> AffineMatrix:
    """``X`` with one entry of its numeric ``X_k`` scaled by ``factor`` (a change in the last bits)."""
    terms = list(X.terms)
    f, Xk = terms[k]
    Xk = np.array(Xk)
    i, j = np.unravel_index(np.argmax(np.abs(Xk)), Xk.shape)
    Xk[i, j] *= factor
    terms[k] = (f, Xk)
    return AffineMatrix(X.shape, X.symbolic, tuple(terms))


def _variants(arm):
    q1, q2 = arm.angles
    C = arm.C
    yield "base", arm
    yield "name", dataclasses.replace(arm, name=arm.name + "_b", _cache={})
    # numeric X_k of the affine terms (arm.terms.AffineMatrix.digest)
    yield "M X_0", dataclasses.replace(arm, M=_nudged_terms(arm.M, 0), _cache={})
    yield "M X_1", dataclasses.replace(arm, M=_nudged_terms(arm.M, 1), _cache={})
    yield "K X_0", dataclasses.replace(arm, K=_nudged_terms(arm.K, 0), _cache={})
    # coefficient function f_k and symbolic part S
    terms = list(arm.M.terms)
    terms[1] = (sp.sin(q2), terms[1][1])
    yield "M f_1", dataclasses.replace(arm, M=AffineMatrix(arm.M.shape, arm.M.symbolic, tuple(terms)), _cache={})
    yield "C symbolic", dataclasses.replace(arm, C=AffineMatrix(C.shape, C.symbolic * 2, C.terms), _cache={})
    B = np.array(arm.B)
    B[0, 0] += 1e-12
    yield "B", dataclasses.replace(arm, B=B, _cache={})
    # damping: every field of the spec
    yield "damping alpha", dataclasses.replace(arm, damping=Damping("rayleigh", 0.02, 1e-4), _cache={})
    yield "damping beta", dataclasses.replace(arm, damping=Damping("rayleigh", 0.01, 2e-4), _cache={})
    yield "damping modal", dataclasses.replace(arm, damping=Damping("modal", ratios=(0.02,)), _cache={})
    yield "damping modal 2", dataclasses.replace(arm, damping=Damping("modal", ratios=(0.03,)), _cache={})
    yield "undamped", dataclasses.replace(arm, damping=None, _cache={})
    # names and units
    yield "coordinates", dataclasses.replace(arm, coordinates=("q1", "q2", "d1", "e2"), _cache={})
    yield "inputs", dataclasses.replace(arm, inputs=("tau1", "tau3"), _cache={})
    yield "outputs", dataclasses.replace(arm, outputs=("tip_x", "tip_z"), _cache={})
    yield "units", dataclasses.replace(arm, units=dataclasses.replace(arm.units, time="ms"), _cache={})


def test_arms_differing_in_one_field_each_have_different_hashes(base):
    """Kills arm/model.py source_hash ignoring the damping and arm/terms.py's digest ignoring numeric X_k."""
    variants = dict(_variants(base))
    hashes = {label: arm.source_hash for label, arm in variants.items()}
    equal = [(a, b) for a, b in itertools.combinations(hashes, 2) if hashes[a] == hashes[b]]
    assert not equal, f"equal source_hash for {equal}"
    assert len({arm for arm in variants.values()}) == len(variants)  # __hash__/__eq__ follow source_hash


def test_the_same_content_hashes_equal(base):
    rebuilt = dataclasses.replace(
        base, M=AffineMatrix(base.M.shape, base.M.symbolic, tuple((f, np.array(X)) for f, X in base.M.terms)), _cache={}
    )
    assert rebuilt is not base and rebuilt.source_hash == base.source_hash and rebuilt == base
    assert base.with_damping(("rayleigh", 0.01, 1e-4)).source_hash == base.source_hash
    assert base.with_damping(("rayleigh", 0.01, 1.5e-4)).source_hash != base.source_hash


def test_the_affine_digest_sees_every_numeric_term(base):
    for k in range(len(base.M.terms)):
        assert _nudged_terms(base.M, k).digest() != base.M.digest()
    assert _nudged_terms(base.M, 0, 1.0).digest() == base.M.digest()
