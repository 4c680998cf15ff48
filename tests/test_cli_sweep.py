"""``flexred sweep`` on the command line: the default main job, options, and clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexred.reduction.cli import main


def _radial_available() -> bool:
    try:
        from flexred import codegen

        codegen.load("radial")
        from flexred.reduction.sweep import _default_parameters

        _default_parameters(codegen.load("radial"))
    except Exception:  # noqa: BLE001 - any failure means: the generated model is not there yet
        return False
    return True


needs_radial = pytest.mark.skipif(not _radial_available(), reason="the generated radial model (codegen/models) is not available")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flexred.reduction.cli", "sweep", *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--theta2", "0:90:0"], "COUNT must be >= 1"),
        (["--theta3", "180:0:5"], "STOP (0.0) must not be smaller than START (180.0)"),
        (["--theta2", "nan:1:2"], "must be finite"),
        (["--theta2="], "theta2 is empty"),
        (["--theta3", "0:180:-1"], "COUNT must be >= 1, got -1"),
        (["--order", "8"], "order = 8 must satisfy 1 <= order < 8 (the number of states of the radial model)"),
        (["--tol", "0"], "tol must be > 0"),
        (["--shift", "0"], "shift must be > 0, got shift=0.0"),
        (["--shift", "-0.5"], "shift must be > 0, got shift=-0.5"),
        (["--executor", "dask"], "needs scheduler"),
        (["--method", "nope"], "unknown reduction method 'nope'"),
        (["--param", "oops"], "NAME=VALUE"),
    ],
)
def test_bad_input_is_a_clear_error_with_status_2(args, message, capsys, tmp_path):
    status = main(["sweep", *args, "--out", str(tmp_path / "x.nc"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("flexred sweep: error: ") and message in err
    assert not (tmp_path / "x.nc").exists() and not (tmp_path / "x.nc.partial").exists()


def test_unknown_model_is_rejected_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--model", "radiall"])
    assert exc.value.code == 2
    assert "invalid choice: 'radiall'" in capsys.readouterr().err


def test_help_documents_the_options(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = capsys.readouterr().out
    for option in ("--model", "--theta2", "--theta3", "--order", "--tol", "--shift", "--method", "--out", "--scheduler", "--quiet"):
        assert option in out


@needs_radial
def test_no_arguments_runs_the_default_sweep_into_flexred_sweep(tmp_path):
    result = _cli(cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "flexred-sweep" / "radial.nc"
    assert out.is_file() and (tmp_path / "flexred-sweep" / "radial.png").is_file()
    from flexred.reduction.sweep_store import open_sweep

    ds = open_sweep(out)
    assert ds.attrs["model"] == "radial" and ds.attrs["shift"] == 0.2
    # the default method is the structure-preserving one, at the largest order it accepts, no DC correction
    assert ds.attrs["method"] == "structure_bt" and ds.attrs["order_requested"] == 6 and ds.attrs["dc_correction"] == 0
    assert (ds.status.values == 0).all() and (ds.n_rhp_poles.values == 0).all()
    assert np.all(ds.D_r.values == 0.0)  # strictly proper, as the plant
    assert ds.sizes["theta2"] == 10 and ds.sizes["theta3"] == 37
    assert "configurations" in result.stdout


@needs_radial
def test_brief_example_and_mismatch_refusal(tmp_path):
    args = ["--model", "radial", "--theta2", "0:90:4", "--theta3", "0:180:7", "--method", "shifted_bt", "--order", "7", "--shift",
            "0.2", "--out", "r.nc", "--quiet"]
    first = _cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = _cli(*args, cwd=tmp_path)  # the same sweep: done
    assert again.returncode == 0, again.stderr
    other = _cli(*[a if a != "7" else "6" for a in args], cwd=tmp_path)  # --order 6 into the same file
    assert other.returncode == 2
    assert "flexred sweep: error:" in other.stderr and "belongs to a different sweep" in other.stderr
    from flexred.reduction.sweep_store import open_sweep

    ds = open_sweep(tmp_path / "r.nc")
    assert ds.attrs["order_requested"] == 7


@needs_radial
def test_radial_results_do_not_depend_on_theta2():
    from flexred.reduction.sweep import sweep

    ds = sweep("radial", theta2="0:90:4", theta3="0:180:7", order=7, shift=0.2, method="shifted_bt", progress=False)
    for var in ("hsv", "bound", "step_error", "poles_full"):
        values = ds[var].values
        ref = np.broadcast_to(values[:1], values.shape)
        assert np.allclose(values, ref, rtol=1e-9, atol=1e-12 * np.nanmax(np.abs(values))), var
    assert not np.allclose(ds.hsv.values[0, 0], ds.hsv.values[0, 3])  # but they do depend on θ3


@needs_radial
@pytest.mark.parametrize(
    "param, message",
    [
        # a negative inertia makes M indefinite; codegen refuses non-positive physical parameters even
        # before M is built, the sweep's own check (tests/test_sweep.py, test double) comes after it
        ("j3=-2", "j3"),
        ("zz=1", "are not parameters of the radial model"),
        ("k=nan", "non-finite"),
    ],
)
def test_bad_parameter_values_are_rejected_before_work(param, message, capsys, tmp_path):
    status = main(["sweep", "--param", param, "--theta2", "0", "--theta3", "0:180:3", "--out", str(tmp_path / "p.nc"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("flexred sweep: error: ") and message in err, err
    if param.startswith("j3"):  # either refusal names the value and what is allowed
        assert param.split("=")[1] in err and ("> 0" in err or "not positive definite" in err), err
    assert not (tmp_path / "p.nc").exists() and not (tmp_path / "p.nc.partial").exists()


@needs_radial
@pytest.mark.parametrize("tol", ["10", "1.0"])
def test_tol_picks_the_smallest_order_whose_bound_meets_it(tol, tmp_path, capsys):
    """``--tol``: per configuration the smallest order with 2 Σ_{k>r} σ_k ≤ TOL (the full order 2n,
    bound 0, where none smaller does: then the "reduced" model is the full one, step error ~ 0)."""
    from flexred.reduction.sweep_store import open_sweep

    out = tmp_path / "tol.nc"
    assert main(["sweep", "--theta2", "0", "--theta3", "0:180:7", "--tol", tol, "--shift", "0.2", "--method", "shifted_bt", "--out", str(out),
                 "--quiet"]) == 0, capsys.readouterr().err  # fmt: skip
    assert out.with_suffix(".png").is_file()  # the summary's log maps skip the zero bounds of the full order
    ds = open_sweep(out)
    tol = float(tol)
    assert ds.attrs["tol"] == tol and ds.attrs["order_requested"] == -1 and (ds.status.values == 0).all()
    hsv, orders = ds.hsv.values[0], ds.order.values[0]
    assert len(set(orders.tolist())) > 1  # the order really varies over θ3 on this grid
    for k, r in enumerate(orders):
        tails = [2 * hsv[k, q:].sum() for q in range(1, 9)]  # bound at orders 1..8
        assert r == 1 + next(q for q, b in enumerate(tails) if b <= tol)
        assert ds.bound.values[0, k] == pytest.approx(tails[r - 1], rel=1e-12, abs=0)
        assert np.isfinite(ds.A_r.values[0, k, :r, :r]).all() and np.isnan(ds.A_r.values[0, k, r:]).all()
        if r == 8:
            assert ds.bound.values[0, k] == 0.0 and ds.step_error_rel.values[0, k] < 1e-9


@needs_radial
def test_progress_bar_on_a_long_sweep_and_quiet_silences_everything(tmp_path):
    """A sweep longer than a second shows a tqdm bar on stderr; ``--quiet`` prints nothing at all."""
    import os

    from flexred.reduction.sweep import CHUNK_DELAY_ENV

    args = ["--theta2", "0:90:2", "--theta3", "0:180:8", "--chunk-size", "2", "--executor", "serial", "--no-plot"]
    env = dict(os.environ, **{CHUNK_DELAY_ENV: "0.2"})  # 8 chunks x 0.2 s: about 1.6 s

    def run(*extra, out):
        return subprocess.run([sys.executable, "-m", "flexred.reduction.cli", "sweep", *args, *extra, "--out", out], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300, env=env)  # fmt: skip

    loud = run(out="loud.nc")
    assert loud.returncode == 0, loud.stderr
    assert "flexred sweep radial" in loud.stderr and "16/16" in loud.stderr and "config" in loud.stderr
    assert "configurations" in loud.stdout
    quiet = run("--quiet", out="quiet.nc")
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == "" and quiet.stderr == ""
    assert (tmp_path / "quiet.nc").is_file()
