"""Parametric reduced models (reduction/parametric): structure, validation, storage, bad input."""

import warnings

import numpy as np
import pytest

from flexred.codegen.affine import affine_decomposition
from flexred.models.errors import DimensionError, FlexredValueError
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.reduction.parametric import (
    AngleBox,
    ExtrapolationWarning,
    ParametricROM,
    ToleranceNotMetError,
    build_parametric,
    parse_angle_spec,
)


@pytest.fixture(scope="module")
def coupled_model():
    return affine_decomposition("coupled", ["theta2", "theta3"], DEFAULT_NORMALIZED)


@pytest.fixture(scope="module")
def coupled_box():
    return AngleBox.from_degrees({"theta2": (0, 90, 4), "theta3": (0, 180, 7)})


@pytest.fixture(scope="module")
def coupled_build(coupled_model, coupled_box):
    return build_parametric(coupled_model, coupled_box, order=10, n_check=12, n_validation=24, horizon=20.0)


def test_structure_kept_everywhere_in_the_box(coupled_build, coupled_box):
    """M_r ≻ 0, K_r ⪰ 0 with exactly-zero rigid rows, so every pole on the jω axis (dense θ)."""
    rom = coupled_build.rom
    theta = coupled_box.random(500, seed=11)
    mats = rom.matrices(theta)
    assert np.linalg.eigvalsh(mats.M).min() > 0
    eK = np.linalg.eigvalsh(mats.K)
    assert eK.min() >= -1e-12 * eK.max()
    nr = rom.n_rigid
    assert nr == 3 and not mats.K[:, :nr, :].any() and not mats.K[:, :, :nr].any()
    A = rom.state_matrices(theta[:50])[0]
    poles = np.linalg.eigvals(A)
    assert np.abs(poles.real).max() <= 1e-6 * np.abs(poles).max()


def test_rigid_modes_exact(coupled_build, coupled_model, coupled_box):
    """The rigid residue C Φ_r Φ_rᵀ B (G(s) ~ R0/s² at s → 0) of the reduced model equals the full one."""
    import scipy.linalg as sla

    rom = coupled_build.rom
    for t in coupled_box.random(5, seed=5):
        M, K, _ = (x[0] for x in coupled_model.evaluate(t[None]))
        mats = rom.matrices(t)
        res = []
        for Mx, Kx, Bx, Cx in (
            (M, K, coupled_model.B, coupled_model.C_at(t[None])[0]),
            (mats.M[0], mats.K[0], mats.B[0], mats.C[0]),
        ):
            w, Phi = sla.eigh(Kx, Mx)
            r = Phi[:, np.abs(w) <= 1e-9 * np.abs(w).max()]
            res.append(Cx @ r @ r.T @ Bx)
        np.testing.assert_allclose(res[1], res[0], rtol=0, atol=1e-10 * np.abs(res[0]).max())


def test_validation_errors(coupled_build):
    """Held-out error within 2x of local reductions at the same order, far below element-wise interpolation."""
    rep = coupled_build.report
    assert rep.parametric.shape == rep.local.shape == rep.elementwise.shape == (24,)
    assert rep.parametric.max() <= 2.0 * rep.local.max()
    assert rep.elementwise.max() > rep.parametric.max()
    s = rep.summary()
    assert s["order"] == 10 and s["method"] == "global" and s["max_validation_error"] == rep.parametric.max()
    assert rep.parametric_step is not None and np.all(np.isfinite(rep.parametric_step))


def test_statespace_names_and_consistency(coupled_build):
    rom = coupled_build.rom
    t = np.radians([30.0, 100.0])
    ss = rom.statespace(t)
    assert ss.nstates == 10 and ss.input_labels == list(rom.inputs) and ss.output_labels == list(rom.outputs)
    assert ss.state_labels[0] == "rigid1" and ss.state_labels[5] == "drigid1/dt"
    A = rom.state_matrices(t)[0][0]
    np.testing.assert_array_equal(ss.A, A)


def test_save_load_roundtrip_and_damage(coupled_build, tmp_path):
    rom = coupled_build.rom
    theta = np.radians([[10.0, 20.0], [80.0, 170.0]])
    for suffix in (".nc", ".mat"):
        path = tmp_path / f"rom{suffix}"
        (rom.save if suffix == ".nc" else rom.save_mat)(path)
        back = ParametricROM.load(path)
        assert back.checksum() == rom.checksum()
        np.testing.assert_array_equal(back.matrices(theta).M, rom.matrices(theta).M)
    # damaged: one coefficient changed in place (the file stays readable), and a truncated file
    import shutil

    import netCDF4

    bad = tmp_path / "damaged.nc"
    shutil.copy(tmp_path / "rom.nc", bad)
    with netCDF4.Dataset(bad, "a") as ds:
        ds["M"][0, 0, 0] = ds["M"][0, 0, 0] * (1 + 1e-9)
    with pytest.raises(FlexredValueError, match="is damaged"):
        ParametricROM.load(bad)
    cut = tmp_path / "cut.nc"
    cut.write_bytes((tmp_path / "rom.nc").read_bytes()[:2000])
    with pytest.raises(FlexredValueError, match="not a readable"):
        ParametricROM.load(cut)
    foreign = tmp_path / "foreign.nc"
    import xarray as xr

    xr.Dataset({"x": ("a", np.arange(3.0))}).to_netcdf(foreign)
    with pytest.raises(FlexredValueError, match="not a flexred parametric model"):
        ParametricROM.load(foreign)
    with pytest.raises(FlexredValueError, match="does not exist"):
        ParametricROM.load(tmp_path / "missing.nc")


def test_outside_box_refused_or_warned(coupled_build):
    rom = coupled_build.rom
    theta = np.radians([[95.0, 10.0]])
    with pytest.raises(FlexredValueError, match="theta2.*outside the box"):
        rom.matrices(theta)
    with pytest.warns(ExtrapolationWarning, match="extrapolating"):
        rom.matrices(theta, extrapolate=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rom.matrices(np.radians([[90.0, 180.0]]))  # on the boundary: inside
    with pytest.raises(DimensionError):
        rom.matrices(np.zeros((2, 3)))


def test_bad_build_input(coupled_model, coupled_box):
    with pytest.raises(FlexredValueError, match="order = 4: allowed are even orders from 6"):
        build_parametric(coupled_model, coupled_box, order=4)
    with pytest.raises(FlexredValueError, match="exactly one of order and tol"):
        build_parametric(coupled_model, coupled_box)
    with pytest.raises(FlexredValueError, match="box angles"):
        build_parametric(coupled_model, AngleBox.from_degrees({"theta3": (0, 90, 3)}), order=6)
    with pytest.raises(ToleranceNotMetError, match=r"best max held-out error is .* at order \d+"):
        build_parametric(
            coupled_model,
            coupled_box,
            tol=1e-9,
            n_check=4,
            n_validation=4,
            patience=1,
            max_samples=2,
            step_errors=False,
        )


def test_angle_box_and_spec_errors():
    assert parse_angle_spec(["theta3=0:180:19"]) == {"theta3": (0.0, 180.0, 19)}
    for bad in (["theta3=0:180"], ["theta3"], ["theta3=a:b:c"], ["theta3=0:1:2", "theta3=0:1:2"], []):
        with pytest.raises(FlexredValueError):
            parse_angle_spec(bad)
    for spec in ({"theta3": (10, 0, 5)}, {"theta3": (0, 0, 3)}, {"theta3": (0, 10, 1)}, {"theta3": (0, 10, 0)}):
        with pytest.raises(FlexredValueError, match="theta3"):
            AngleBox.from_degrees(spec)
