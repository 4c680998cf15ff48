"""The box certificate (issue 17, item 3): proven between grid points, never where the loop fails.

Independent checks: the interval enclosures against dense sampling of the coefficient functions;
the certified intervals against closed loops built here (numpy eigenvalues at many angles inside
them); a loop that is unstable on part of the box (a stiffness ``cos θ`` that changes sign at 90°)
must not be certified there.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.codegen.affine import AffineModel, TrigBasis
from flexred.models.errors import DimensionError, FlexredValueError
from flexred.reduction.box_certificate import certify_box, interval_basis


def _basis_one_angle() -> TrigBasis:
    """f = (1, cos θ, sin θ, cos² θ, cos θ sin θ, 1/(2 + cos θ), cos θ/(2 + cos θ))."""
    cos_p = np.array([[0], [1], [0], [2], [1], [0], [1]])
    sin_p = np.array([[0], [0], [1], [0], [1], [0], [0]])
    den = np.array([-1, -1, -1, -1, -1, 0, 0])
    return TrigBasis(
        angle_names=("theta",),
        cos_powers=cos_p,
        sin_powers=sin_p,
        denominator=den,
        den_coef=np.array([[2.0, 1.0]]),
        den_cos_powers=np.array([[[0], [1]]]),
        den_sin_powers=np.array([[[0], [0]]]),
    )


@pytest.mark.parametrize("width_deg", [0.5, 10.0, 120.0])
def test_the_enclosure_contains_every_sampled_value(width_deg):
    basis = _basis_one_angle()
    rng = np.random.default_rng(1)
    for lo_deg in rng.uniform(-360.0, 360.0, 25):
        lo, hi = np.radians([lo_deg]), np.radians([lo_deg + width_deg])
        f_lo, f_hi = interval_basis(basis, lo, hi)
        samples = basis(np.linspace(lo[0], hi[0], 2001)[:, None])
        assert (samples >= f_lo - 1e-15).all() and (samples <= f_hi + 1e-15).all()
        if width_deg == 0.5:  # shrinks with the box: every |f'| <= 2 here, the interval products at most double it
            assert ((f_hi - f_lo) <= 4.0 * (hi[0] - lo[0]) + 1e-12).all(), f_hi - f_lo


def test_enclosure_bad_input():
    basis = _basis_one_angle()
    with pytest.raises(DimensionError, match=r"shape \(1,\)"):
        interval_basis(basis, [0.0, 1.0], [1.0, 2.0])
    with pytest.raises(FlexredValueError, match="lower <= upper"):
        interval_basis(basis, [1.0], [0.0])


def _sign_changing_arm() -> AffineModel:
    """q'' + 0.5 q' + (cos θ) q = u, y = q: stable exactly where cos θ > 0."""
    basis = TrigBasis(
        angle_names=("theta",),
        cos_powers=np.array([[0], [1]]),
        sin_powers=np.array([[0], [0]]),
        denominator=np.array([-1, -1]),
        den_coef=np.zeros((0, 0)),
        den_cos_powers=np.zeros((0, 0, 1)),
        den_sin_powers=np.zeros((0, 0, 1)),
    )
    return AffineModel(
        basis=basis,
        M=np.array([[[1.0]], [[0.0]]]),
        K=np.array([[[0.0]], [[1.0]]]),
        D=np.array([[[0.5]], [[0.0]]]),
        B=np.array([[1.0]]),
        C=np.array([[[1.0]], [[0.0]]]),
        coordinates=("q",),
        inputs=("u",),
        outputs=("y",),
    )


def _closed_loop_stable(model: AffineModel, theta_rad: float, gain: float) -> bool:
    M, K, D = (x[0] for x in model.evaluate(np.array([[theta_rad]])))
    C = model.C_at(np.array([[theta_rad]]))[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros_like(M), np.eye(len(M))], [-Minv @ (K - model.B * gain @ C), -Minv @ D]])
    return bool(np.linalg.eigvals(A).real.max() < 0)


def test_never_certified_where_the_loop_is_unstable_and_proven_where_it_is_not():
    model = _sign_changing_arm()
    certificate = certify_box(
        model,
        [np.zeros((1, 1)), np.zeros((1, 1))],
        angle="theta",
        grid_deg=[0.0, 60.0],
        box_deg=(0.0, 100.0),
        max_depth=8,
    )
    certified = [c for c in certificate.cells if c.certified]
    assert certified, certificate
    assert max(np.degrees(c.upper) for c in certified) <= 90.0  # unstable beyond 90 deg: never proven there
    assert 0.6 < certificate.certified_fraction < 0.9
    assert sum(c.upper - c.lower for c in certificate.cells) == pytest.approx(np.radians(100.0), rel=1e-12)
    for c in certified:  # independent check inside every proven interval
        for theta in np.linspace(c.lower, c.upper, 7):
            assert _closed_loop_stable(model, theta, 0.0)
    assert (
        "frozen theta" in certificate.statement
        and "not a statement about a time-varying angle" in certificate.statement
    )


def test_a_stabilizing_static_gain_widens_the_proven_part():
    """u = -2 y (positive-feedback gain -2) adds stiffness 2: stable on the whole box (cos θ + 2 > 0)."""
    model = _sign_changing_arm()
    certificate = certify_box(
        model,
        lambda deg: -2.0 * np.ones((1, 1)),
        angle="theta",
        grid_deg=[0.0, 60.0, 120.0],
        box_deg=(0.0, 180.0),
        max_depth=6,
    )
    assert certificate.certified_fraction == 1.0
    assert all(_closed_loop_stable(model, t, -2.0) for t in np.radians(np.linspace(0.0, 180.0, 181)))


def test_certify_box_bad_input():
    model = _sign_changing_arm()
    zero = np.zeros((1, 1))
    with pytest.raises(FlexredValueError, match="angle must be one of the model's angles"):
        certify_box(model, [zero], angle="q2", grid_deg=[0.0])
    with pytest.raises(DimensionError, match=r"one per grid point \(2\), got 1"):
        certify_box(model, [zero], angle="theta", grid_deg=[0.0, 10.0])
    with pytest.raises(FlexredValueError, match="increasing"):
        certify_box(model, [zero, zero], angle="theta", grid_deg=[10.0, 0.0])
    with pytest.raises(DimensionError, match="controller must have 1 outputs and 1 inputs"):
        certify_box(model, [np.zeros((2, 1))] * 2, angle="theta", grid_deg=[0.0, 10.0])
    with pytest.raises(FlexredValueError, match="must contain the grid"):
        certify_box(model, [zero], angle="theta", grid_deg=[0.0], box_deg=(5.0, 10.0))
