"""Certified lowest modes of the large route (reduction/reductors/large_modes.py, issue 16 item 1).

References: dense ``scipy.linalg.eigh`` of the same pencils (independent LAPACK computation); the
pyMOR balanced-truncation errors of the triple chain quoted in issue 16 (pyMOR 2026.1.1
``BTReductor``, measured on main 77c4fc3) and re-measured by ``benchmarks/large.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from flexred.models.examples.mess_benchmarks import triple_chain
from flexred.models.sparse_second_order import SparseSecondOrderModel
from flexred.reduction.reductors import large_modes
from flexred.reduction.reductors.large import (
    dropped_modes_bound,
    large_reduction,
    lowest_modes,
    sparse_frequency_response,
)
from flexred.reduction.reductors.large_modes import ModesNotCertifiedError, certified_lowest_modes, inertia_count


def repeated_chains(copies: int = 4, masses: int = 120) -> SparseSecondOrderModel:
    """``copies`` identical fixed-free spring chains side by side: every eigenvalue has multiplicity ``copies``."""
    chain = sp.diags([-np.ones(masses - 1), np.r_[2.0 * np.ones(masses - 1), 1.0], -np.ones(masses - 1)], [-1, 0, 1])
    K = sp.block_diag([100.0 * chain] * copies, format="csr")
    M = sp.identity(copies * masses, format="csr")
    n = copies * masses
    return SparseSecondOrderModel(M=M, K=K, B=np.ones((n, 1)), C=np.ones((1, n)))


def dense_lowest(model, k):
    return sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True, subset_by_index=(0, k - 1))


def test_exactly_repeated_eigenvalues_are_all_found():
    """Multiplicity 4 everywhere: a single-vector Krylov method from ones/sqrt(n) sees one vector per eigenspace."""
    model = repeated_chains()  # n = 480 >= DENSE_EIGH_BELOW: the block Krylov path
    modes = lowest_modes(model, 30)
    reference = dense_lowest(model, 30)
    np.testing.assert_allclose(modes.omega_squared, reference, rtol=1e-10)
    Phi = modes.basis
    np.testing.assert_allclose(Phi.T @ (model.M @ Phi), np.eye(30), atol=1e-12)
    np.testing.assert_allclose(model.K @ Phi, (model.M @ Phi) * modes.omega_squared, atol=1e-8 * reference[-1])
    cert = modes.certificate
    assert cert.method == "block shift-invert Krylov" and cert.complete and cert.count >= 30
    assert np.all(cert.residuals <= cert.residual_limits)


def test_triple_chain_lowest_modes_match_dense_eigh():
    """The issue's failure: 60 modes asked, the old Lanczos returned values reaching the 69th."""
    model = triple_chain()  # n = 1,501, chains 1 and 2 with the same stiffness-to-mass ratio
    modes = lowest_modes(model, 60)
    reference = dense_lowest(model, 60)
    np.testing.assert_allclose(modes.omega_squared, reference, rtol=1e-9)


def test_a_block_too_small_is_caught_by_the_count_and_enlarged(monkeypatch):
    """Block 3 < multiplicity 4: the residual-checked pairs are not the lowest, the inertia count says so."""
    model = repeated_chains()
    K, M = model.K, model.M
    monkeypatch.setattr(large_modes, "MIN_BLOCK", 1)
    calls = []
    real = large_modes.inertia_count

    def counting(*args):
        calls.append(real(*args)[0])
        return real(*args)

    monkeypatch.setattr(large_modes, "inertia_count", counting)
    values, _, cert = certified_lowest_modes(K, M, 2, -1e-3, dense=False)  # first block: 2 + 1 = 3 columns
    np.testing.assert_allclose(values, dense_lowest(model, 2), rtol=1e-10)
    assert cert.block_size > 3 and len(calls) >= 1
    monkeypatch.setattr(large_modes, "MAX_ENLARGE", 0)
    with pytest.raises(ModesNotCertifiedError, match="not certified|no clear gap"):
        certified_lowest_modes(K, M, 2, -1e-3, dense=False)


def test_disagreeing_count_is_refused(monkeypatch):
    model = triple_chain(150)
    monkeypatch.setattr(large_modes, "inertia_count", lambda K, M, tau: (10**6, "fake", float("nan")))
    with pytest.raises(ModesNotCertifiedError, match="eigenvalues below the cutoff"):
        lowest_modes(model, 20)


@pytest.mark.parametrize("dense_limit", [10**6, 0])  # dense Bunch-Kaufman, sparse SuperLU LDLT
def test_inertia_count_matches_dense_eigenvalues(monkeypatch, dense_limit):
    monkeypatch.setattr(large_modes, "DENSE_INERTIA_MAX", dense_limit)
    model = triple_chain(100)
    values = sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)
    for index in (0, 7, 60, 250):
        tau = 0.5 * (values[index] + values[index + 1])
        count, method, residual = inertia_count(model.K, model.M, tau)
        assert count == index + 1, method
        assert dense_limit or residual <= 1e-12


def test_dropped_mode_bound_and_dc_value():
    """The in-band bound holds on a grid (against the full sparse response minus the k-mode one); the DC value is exact."""
    from flexred.models.examples.fe_arm import fe_arm

    from dataclasses import replace

    model = fe_arm(30, rayleigh=(0.0, 1e-4)).sparse_model([0.0, 1.0])  # n = 122, Rayleigh damping
    model = replace(model, C_acceleration=None, outputs=model.outputs[:-1])  # positions and velocities
    modes = lowest_modes(model, 20)
    shift = 2.0
    est = dropped_modes_bound(model, modes, shift)
    assert est.is_bound and 0 < est.dropped < est.dropped_whole_line
    s = shift + 1j * np.r_[0.0, np.geomspace(0.1, est.band, 200)]
    G = sparse_frequency_response(model, s)
    Gk = sparse_frequency_response(
        SparseSecondOrderModel(
            M=sp.identity(20, format="csr"),
            K=sp.diags(modes.omega_squared).tocsr(),
            damping=sp.csr_matrix(modes.damping),
            B=modes.input_matrix,
            C=modes.position_output,
            C_velocity=modes.velocity_output,
            C_acceleration=modes.acceleration_output,
        ),
        s,
    )
    worst = max(np.linalg.norm(g - gk, 2) for g, gk in zip(G, Gk))
    assert worst <= est.dropped
    assert worst >= 1e-3 * est.dropped  # the bound is not vacuous here
    # general damping: the DC value of the dropped modes, against a dense solve
    chain = triple_chain(60)
    modes = lowest_modes(chain, 20)
    est = dropped_modes_bound(chain, modes, 0.0)
    full = chain.C @ np.linalg.solve(chain.K.toarray(), chain.B)
    kept = modes.position_output @ (modes.input_matrix / modes.omega_squared[:, None])
    assert not est.is_bound
    assert est.dropped == pytest.approx(float(np.abs(full - kept).max()), rel=1e-8)


@pytest.mark.slow
def test_fe_arm_structure_bt_at_2002_coordinates():
    """Old code: 'ω² = 2561.88 neither clearly rigid nor flexible' at 60 and 100 modes."""
    from flexred.models.examples.fe_arm import fe_arm

    model = fe_arm(500, rayleigh=(0.0, 1e-4)).sparse_model([0.0, 1.0])
    assert model.n == 2002
    for k in (60, 100):
        out = large_reduction(model, 20, 2.0, method="structure_bt", n_modes=k)
        poles = np.linalg.eigvals(out.result.reduced.A)
        assert np.count_nonzero(np.abs(poles) <= 1e-9) == 4  # two rigid double poles, exact
        assert poles.real.max() <= 1e-12
        assert out.modes.n_rigid == 2 and out.modes.rigid_flexible_gap > 10
        assert out.error_estimate.truncation > 0 and np.isfinite(out.error_estimate.total)


#: pyMOR BTReductor's relative H∞ errors of the triple chain (issue 16, main 77c4fc3)
PYMOR_BT_ERROR = {20: 5.5e-4, 40: 6.2e-5}


@pytest.mark.slow
@pytest.mark.parametrize("order", [20, 40])
def test_triple_chain_reduces_within_1p2_of_pymor(order):
    """Old code: 8.4 % at both orders. Balanced truncation on the imaginary axis (shift 0, every mode damped)."""
    model = triple_chain()
    omega = np.geomspace(1e-4, 10.0, 3000)
    G = sparse_frequency_response(model, 1j * omega)[:, 0, 0]
    out = large_reduction(model, order, 0.0)
    r = out.result.reduced
    A, B, C, D = (np.asarray(x) for x in (r.A, r.B, r.C, r.D))
    I = np.eye(A.shape[0])
    Gr = np.array([(C @ np.linalg.solve(1j * w * I - A, B) + D)[0, 0] for w in omega])
    relative = np.abs(G - Gr).max() / np.abs(G).max()
    assert relative <= 1.2 * PYMOR_BT_ERROR[order]
    assert out.modes.certificate.complete


def test_bound_claimed_only_for_modes_at_the_nominal_residual():
    """The in-band bound assumes exact modes: on the stiff FE arm (residuals at their rounding level,
    far above RESIDUAL_RTOL) it is reported as an estimate, on the chain as a bound."""
    from dataclasses import replace

    from flexred.models.examples.fe_arm import fe_arm
    from flexred.models.examples.mess_benchmarks import mass_spring_damper_chain
    from flexred.reduction.reductors.large_modes import RESIDUAL_RTOL

    arm = fe_arm(120, rayleigh=(0.0, 1e-4)).sparse_model([0.0, 1.0])
    arm = replace(arm, C_velocity=None, C_acceleration=None, outputs=arm.outputs[:4])
    out = large_reduction(arm, 12, 2.0, n_modes=40)
    assert out.modes.certificate.residuals.max() > RESIDUAL_RTOL
    assert not out.error_estimate.is_bound and "not a bound" in out.error_estimate.note
    chain = mass_spring_damper_chain(150)
    out = large_reduction(chain, 12, 0.0, n_modes=60)
    assert out.modes.certificate.residuals.max() <= RESIDUAL_RTOL
    assert out.error_estimate.is_bound
