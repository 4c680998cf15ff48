"""Modal damping in the box certificate: the rigorous per-cell bound of its change (issue 17, item 4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh

from flexred.models.errors import FlexredValueError
from flexred.models.second_order import modal_damping
from flexred.reduction.box_certificate import certify_box, interval_basis, modal_damping_bound


@pytest.fixture(scope="module")
def radial_affine():
    from flexred.codegen.affine import affine_decomposition
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    return affine_decomposition("radial", ("theta3",), DEFAULT_NORMALIZED, fixed={"theta2": np.radians(60.0)})


@pytest.mark.parametrize("cell_deg", [(40.0, 45.0), (0.0, 20.0), (150.0, 180.0)])
def test_the_bound_exceeds_every_sampled_change_of_the_modal_damping(radial_affine, cell_deg):
    zeta = 0.01
    a, b = np.radians(cell_deg)
    c = 0.5 * (a + b)
    M_c, K_c, _ = (x[0] for x in radial_affine.evaluate(np.array([[c]])))
    w2, Phi = eigh(K_c, M_c)
    f_c = radial_affine.basis(np.array([[c]]))[0]
    lo, hi = interval_basis(radial_affine.basis, [a], [b])
    phi = np.maximum(np.abs(lo - f_c), np.abs(hi - f_c))
    two = lambda X: np.linalg.norm(X, 2)  # noqa: E731
    mu = phi @ [two(Phi.T @ Mk @ Phi) for Mk in radial_affine.M]
    kappa = phi @ [two(Phi.T @ Kk @ Phi) for Kk in radial_affine.K]
    omega = np.sqrt(np.clip(w2, 0, None))
    coarse = modal_damping_bound(zeta, mu, kappa, float(omega.max()))  # the square-root bound alone
    bound = modal_damping_bound(zeta, mu, kappa, float(omega.max()), float(omega[2:].min()))  # 2 exact rigid modes
    D_c = Phi.T @ modal_damping(M_c, K_c, zeta) @ Phi  # independent: numpy's modal damping at each angle
    worst = 0.0
    for theta in np.linspace(a, b, 41):
        M, K, _ = (x[0] for x in radial_affine.evaluate(np.array([[theta]])))
        worst = max(worst, two(Phi.T @ modal_damping(M, K, zeta) @ Phi - D_c))
    assert worst > 0 and worst <= bound <= coarse
    assert bound < 40 * worst  # and not vacuous: within a factor of the sampled change on these cells


def test_a_loop_shaping_controller_is_proven_on_a_modally_damped_cell_and_sampled_loops_agree(radial_affine):
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.algorithms.gap import stability_margin
    from flexred.reduction.loopshape import loop_shaping_design, roll_off

    def plant(theta3_deg):
        theta = np.radians([[theta3_deg]])
        M, K, _ = (x[0] for x in radial_affine.evaluate(theta))
        return SecondOrderModel(
            M,
            K,
            radial_affine.B,
            radial_affine.C_at(theta)[0],
            inputs=radial_affine.inputs,
            outputs=radial_affine.outputs,
            damping=modal_damping(M, K, 0.01),
        ).to_statespace()

    G = plant(90.0)
    K_plant = loop_shaping_design(G, W1={u: 0.3 * roll_off(3.0) for u in G.input_labels}).controller
    box = certify_box(
        radial_affine,
        lambda a: K_plant,
        angle="theta3",
        grid_deg=[90.0],
        box_deg=(89.5, 90.5),
        max_depth=2,
        modal_damping=0.01,
    )
    assert box.certified_fraction == 1.0
    for theta3 in (89.5, 90.2, 90.5):  # independent: the numpy modal damping at sampled angles, closed loop stable
        assert stability_margin(plant(theta3), K_plant).internally_stable
    with pytest.raises(FlexredValueError, match="modal_damping must be"):
        certify_box(radial_affine, lambda a: K_plant, angle="theta3", grid_deg=[90.0], modal_damping=-0.1)
    with pytest.raises(FlexredValueError, match="modal_damping with stiffness"):
        certify_box(
            radial_affine,
            lambda a: K_plant,
            angle="theta3",
            grid_deg=[90.0],
            modal_damping=0.01,
            stiffness=np.eye(radial_affine.n),
        )
