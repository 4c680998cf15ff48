"""The box certificate of sampled-data loops (issue 17: dlqg, mpc): ZOH bounds and the discrete small-gain test.

Independent checks: the bounds of the change of exp(A dt) and of its input matrix against
scipy.linalg.expm at densely sampled angles of a cell; certified intervals against the sampled-data
loops built here (plain numpy: first-order form, ZOH by one block exponential, spectral radius) at
many frozen angles; a loop that a controller destabilizes on part of the box is never certified there.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from flexred.codegen.affine import AffineModel, TrigBasis
from flexred.models.errors import DimensionError, FlexredValueError
from flexred.reduction.box_certificate import cell_plant
from flexred.reduction.sampled_certificate import certify_sampled_box, zoh_change_bound


def _cos_basis() -> TrigBasis:
    """f = (1, cos θ)."""
    return TrigBasis(
        angle_names=("theta",),
        cos_powers=np.array([[0], [1]]),
        sin_powers=np.array([[0], [0]]),
        denominator=np.array([-1, -1]),
        den_coef=np.zeros((0, 0)),
        den_cos_powers=np.zeros((0, 0, 1)),
        den_sin_powers=np.zeros((0, 0, 1)),
    )


def _chain() -> AffineModel:
    """Two masses and a spring, free (a rigid mode, like the arm): M = diag(1, 1 + 0.3 cos θ),
    K = (4 + cos θ) [[1, -1], [-1, 1]], D = 0.05 [[1, -1], [-1, 1]], torque on mass 1, y = (q1, q2)."""
    L = np.array([[1.0, -1.0], [-1.0, 1.0]])
    return AffineModel(
        basis=_cos_basis(),
        M=np.array([np.eye(2), np.diag([0.0, 0.3])]),
        K=np.array([4.0 * L, L]),
        D=np.array([0.05 * L, np.zeros((2, 2))]),
        B=np.array([[1.0], [0.0]]),
        C=np.array([np.eye(2), np.zeros((2, 2))]),
        coordinates=("q1", "q2"),
        inputs=("u",),
        outputs=("y1", "y2"),
    )


def _first_order(model: AffineModel, theta: float):
    """(A, B, C) of x = [q; q'] at θ, plain numpy."""
    M, K, D = (x[0] for x in model.evaluate(np.array([[theta]])))
    C = model.C_at(np.array([[theta]]))[0]
    n, m = M.shape[0], model.B.shape[1]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    B = np.vstack([np.zeros((n, m)), np.linalg.solve(M, model.B)])
    return A, B, np.hstack([C, np.zeros_like(C)])


def _zoh(A, B, dt):
    n, m = B.shape
    E = sla.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return E[:n, :n], E[:n, n:]


def _sampled_radius(model, theta, ctrl, dt) -> float:
    """Spectral radius of the sampled-data loop at a frozen θ (ZOH, u[k] = Ck ξ + Dk y[k])."""
    A, B, C = _first_order(model, theta)
    Ad, Bd = _zoh(A, B, dt)
    Ak, Bk, Ck, Dk = ctrl
    Acl = np.block([[Ad + Bd @ Dk @ C, Bd @ Ck], [Bk @ C, Ak]])
    return float(np.abs(np.linalg.eigvals(Acl)).max())


@pytest.mark.parametrize("cell_deg, dt", [((20.0, 24.0), 0.1), ((80.0, 110.0), 0.5)])
def test_the_zoh_change_bounds_hold_against_expm_sampled_densely_in_a_cell(cell_deg, dt):
    model = _chain()
    lower, upper = np.radians([cell_deg[0]]), np.radians([cell_deg[1]])
    plant = cell_plant(model, lower, upper)
    zoh = zoh_change_bound(plant.A, plant.B, plant.d_A, plant.d_B, dt)
    T = plant.transform
    worst = np.zeros(5)
    for theta in np.linspace(lower[0], upper[0], 201):
        A, B, C = _first_order(model, theta)
        At, Bt, Ct = np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T  # the centre's coordinates
        Phi, Gamma = _zoh(At, Bt, dt)
        worst = np.maximum(
            worst,
            [
                np.linalg.norm(At - plant.A, 2),
                np.linalg.norm(Bt - plant.B, 2),
                np.linalg.norm(Ct - plant.C, 2),
                np.linalg.norm(Phi - zoh.Phi, 2),
                np.linalg.norm(Gamma - zoh.Gamma, 2),
            ],
        )
    bounds = np.array([plant.d_A, plant.d_B, plant.d_C, zoh.d_Phi, zoh.d_Gamma])
    assert (worst <= bounds).all(), (worst, bounds)
    # an upper bound, not a vacuous one (the input matrix's bound ignores that M⁻¹B is constant here: not checked)
    assert worst[3] > 0 and bounds[3] <= 10 * worst[3], (worst, bounds)


def test_the_zoh_bound_holds_for_random_perturbations_of_a_random_matrix():
    rng = np.random.default_rng(7)
    for _ in range(20):
        A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
        dt = float(rng.uniform(0.01, 0.5))
        E, F = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
        d_A, d_B = 0.1 * rng.uniform(), 0.1 * rng.uniform()
        E *= d_A / np.linalg.norm(E, 2)
        F *= d_B / np.linalg.norm(F, 2)
        zoh = zoh_change_bound(A, B, d_A, d_B, dt)
        Phi, Gamma = _zoh(A + E, B + F, dt)
        assert np.linalg.norm(Phi - zoh.Phi, 2) <= zoh.d_Phi
        assert np.linalg.norm(Gamma - zoh.Gamma, 2) <= zoh.d_Gamma
    with pytest.raises(FlexredValueError, match="dt must be"):
        zoh_change_bound(A, B, 0.1, 0.1, 0.0)
    with pytest.raises(DimensionError, match="A must be square"):
        zoh_change_bound(A[:3], B, 0.1, 0.1, 0.1)


def test_the_zoh_bounds_are_attained_where_they_are_exact():
    """A = 0, E = d_A I, F = d_B B/‖B‖: e^{d_A dt} - 1 and ‖B‖ ∫(e^{d_A s} - 1) ds + d_B ∫ e^{d_A s} ds are the
    exact changes, so a bound that is smaller anywhere (a lost factor or term) fails here."""
    B = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    d_A, d_B, dt = 0.7, 0.3, 0.2
    zoh = zoh_change_bound(np.zeros((3, 3)), B, d_A, d_B, dt)
    Phi, Gamma = _zoh(d_A * np.eye(3), B + d_B * B / np.linalg.norm(B, 2), dt)
    exact_Phi, exact_Gamma = np.linalg.norm(Phi - np.eye(3), 2), np.linalg.norm(Gamma - dt * B, 2)
    assert exact_Phi <= zoh.d_Phi <= exact_Phi * (1 + 1e-8)
    assert exact_Gamma <= zoh.d_Gamma <= exact_Gamma * (1 + 1e-8)


def _dlqg_at(model, deg: float, dt: float):
    """A discrete LQG designed on the full chain at ``deg`` (reads y1, y2; drives u)."""
    import control

    from flexred.reduction.control.design import LQGWeights, design_dlqg

    A, B, C = _first_order(model, np.radians(deg))
    plant = control.ss(A, B, C, 0, inputs=["u"], outputs=["y1", "y2"])
    c = design_dlqg(plant, LQGWeights(sensors=("y1", "y2"), output_weights={"y1": 1.0, "y2": 1.0}), dt)
    return c.A, c.B, c.C, c.D


def test_a_dlqg_loop_certified_on_the_box_is_stable_at_200_frozen_angles():
    model, dt = _chain(), 0.1
    grid = [0.0, 45.0, 90.0]
    controllers = [_dlqg_at(model, g, dt) for g in grid]
    certificate = certify_sampled_box(model, controllers, angle="theta", grid_deg=grid, dt=dt, max_depth=3)
    assert certificate.certified_fraction == 1.0, certificate
    for theta in np.radians(np.linspace(0.0, 90.0, 200)):  # each angle with the controller of its cell
        ctrl = controllers[int(np.argmin(np.abs(np.radians(grid) - theta)))]
        assert _sampled_radius(model, theta, ctrl, dt) < 1.0
    assert "frozen theta" in certificate.statement and "zero-order hold" in certificate.statement
    assert "not a statement about a time-varying angle" in certificate.statement


def _destabilized() -> AffineModel:
    """q'' + 0.5 q' + q = u, y = (cos θ) q; with u = 2 y the stiffness is 1 - 2 cos θ: unstable below about 60°."""
    return AffineModel(
        basis=_cos_basis(),
        M=np.array([[[1.0]], [[0.0]]]),
        K=np.array([[[1.0]], [[0.0]]]),
        D=np.array([[[0.5]], [[0.0]]]),
        B=np.array([[1.0]]),
        C=np.array([[[0.0]], [[1.0]]]),
        coordinates=("q",),
        inputs=("u",),
        outputs=("y",),
    )


def test_a_loop_the_controller_destabilizes_inside_a_cell_is_never_certified_there():
    model, dt, gain = _destabilized(), 0.1, 2.0 * np.ones((1, 1))
    ctrl = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), gain)
    certificate = certify_sampled_box(
        model, lambda deg: gain, angle="theta", grid_deg=[30.0, 90.0, 150.0], box_deg=(0.0, 180.0), dt=dt, max_depth=6
    )
    angles = np.radians(np.linspace(0.0, 180.0, 181))
    radii = np.array([_sampled_radius(model, t, ctrl, dt) for t in angles])
    unstable = angles[radii >= 1.0]
    assert 0.9 < np.degrees(unstable.max()) < 62.0  # the independent picture: unstable from 0 to about 60 deg
    certified = [c for c in certificate.cells if c.certified]
    assert certified and 0.5 < certificate.certified_fraction <= 2.0 / 3.0, certificate.certified_fraction
    for c in certified:
        assert not ((unstable >= c.lower) & (unstable <= c.upper)).any(), np.degrees([c.lower, c.upper])
        assert all(_sampled_radius(model, t, ctrl, dt) < 1.0 for t in np.linspace(c.lower, c.upper, 9))
    assert sum(c.upper - c.lower for c in certificate.cells) == pytest.approx(np.pi, rel=1e-12)


def test_certify_sampled_box_bad_input():
    import control

    model = _destabilized()
    zero = np.zeros((1, 1))
    with pytest.raises(FlexredValueError, match="dt must be a finite sample time > 0, got dt=0"):
        certify_sampled_box(model, [zero], angle="theta", grid_deg=[0.0], dt=0)
    with pytest.raises(FlexredValueError, match="angle must be one of"):
        certify_sampled_box(model, [zero], angle="q2", grid_deg=[0.0], dt=0.1)
    with pytest.raises(DimensionError, match=r"one per grid point \(2\), got 1"):
        certify_sampled_box(model, [zero], angle="theta", grid_deg=[0.0, 10.0], dt=0.1)
    with pytest.raises(DimensionError, match="controller must have 1 outputs and 1 inputs"):
        certify_sampled_box(model, [np.zeros((2, 1))], angle="theta", grid_deg=[0.0], box_deg=(0.0, 1.0), dt=0.1)
    with pytest.raises(FlexredValueError, match="discrete at dt = 0.1"):
        certify_sampled_box(
            model, [control.ss(-1.0, 1.0, 1.0, 0.0)], angle="theta", grid_deg=[0.0], box_deg=(0.0, 1.0), dt=0.1
        )
    with pytest.raises(FlexredValueError, match="discrete at dt = 0.1"):
        certify_sampled_box(
            model, [control.ss(0.5, 1.0, 1.0, 0.0, 0.2)], angle="theta", grid_deg=[0.0], box_deg=(0.0, 1.0), dt=0.1
        )


@pytest.mark.slow  # ~15 s on a loaded 2-core machine, half of it the radial arm's affine form from sympy
def test_closedloop_writes_the_sampled_box_certificate_for_dlqg(tmp_path):
    """``flexred closedloop --design dlqg``: a real certified_fraction (was null) with the theorem that proves it;
    every certified angle is checked here with plain numpy (ZOH of the servoed full model, the NetCDF's controllers)."""
    import json

    import xarray as xr

    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.cli import main

    out = tmp_path / "cl.json"
    args = ["closedloop", "--method", "shifted_bt", "--order", "6", "--design", "dlqg", "--dt", "0.05"]
    args += ["--servo", "1,3", "--alpha", "0.3", "--angle", "theta3=90:90.2:2", "--box-depth", "2", "--no-slew"]
    assert main(args + ["--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    certificate = summary["certificate"]
    assert summary["certified_fraction"] == certificate["certified_fraction"] == 1.0, certificate
    assert "certify_sampled_box" in certificate["theorem"] and "ZOH" in certificate["theorem"]
    assert "discrete small-gain theorem on the unit circle" in certificate["theorem"]
    assert "FROZEN" in certificate["theorem"] and "zero-order hold" in certificate["box_statement"]
    with xr.open_dataset(tmp_path / summary["controllers"]) as ds:
        grid = ds.theta3.values
        fixed = [float(ds.theta1[0]), float(ds.theta2[0])]
        sensors = [str(s) for s in ds.sensor.values]
        controllers = [tuple(ds[f"controller_{x}"].values[i] for x in "ABCD") for i in range(grid.size)]
    radial = codegen.load("radial")
    for deg in np.linspace(90.0, 90.2, 9):
        model = radial.second_order(np.radians(fixed + [deg]), DEFAULT_NORMALIZED)
        n, BBt = model.n, model.B @ model.B.T  # the servo u = v - 1 B^T q - 3 B^T q'
        A = np.block(
            [
                [np.zeros((n, n)), np.eye(n)],
                [-np.linalg.solve(model.M, model.K + BBt), -np.linalg.solve(model.M, 3 * BBt)],
            ]
        )
        B = np.vstack([np.zeros((n, model.n_inputs)), np.linalg.solve(model.M, model.B)])
        rows = [list(model.outputs).index(s) for s in sensors]
        Ad, Bd = _zoh(A, B, 0.05)
        Ak, Bk, Ck, Dk = controllers[int(np.argmin(np.abs(grid - deg)))]
        Cm = np.hstack([model.C, np.zeros_like(model.C)])[rows]
        assert np.abs(np.linalg.eigvals(np.block([[Ad + Bd @ Dk @ Cm, Bd @ Ck], [Bk @ Cm, Ak]]))).max() < 1.0
