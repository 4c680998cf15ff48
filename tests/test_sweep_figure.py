"""The sweep's summary figure: a fixed number of artists whatever the grid, only meaningful panels.

The old figure drew one line per configuration (40,000 lines, ~17 s of a 19 s radial sweep). The
tests here count the figure's artists for small and large synthetic datasets (built directly as
xarray Datasets with the variables of ``docs/sweep.md``, so that no sweep has to run), check the
panels against what the dataset holds, and run one small real sweep of each kind of model.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D

from flexred.reduction.sweep.summary import dependent_angles, plot_summary, summary_figure, time_symbol

ROOT = Path(__file__).resolve().parent.parent


def synthetic(n2: int, n3: int, *, depends=("theta2", "theta3"), bound=True, step=True, n=4, n_rigid=2, order=7):
    """A sweep-like dataset on an n2 x n3 grid whose M, K depend on the angles in ``depends``."""
    th2 = np.linspace(0.0, 90.0, n2)
    th3 = np.linspace(0.0, 180.0, n3)
    g2, g3 = np.meshgrid(np.radians(th2), np.radians(th3), indexing="ij")
    f = 1.0 + 0.0 * g2
    if "theta2" in depends:
        f = f + 0.3 * np.cos(g2)
    if "theta3" in depends:
        f = f + 0.5 * np.sin(g3) ** 2
    M = np.eye(n) * f[..., None, None]
    K = np.broadcast_to(np.diag(np.r_[np.zeros(n_rigid), np.arange(1, n - n_rigid + 1) ** 2.0]), M.shape).copy()
    freqs = np.sqrt(np.diagonal(K, axis1=-2, axis2=-1) / f[..., None])
    hsv = np.sort(np.exp(-np.arange(2 * n))[None, None, :] * f[..., None], axis=-1)[..., ::-1].copy()
    hsv[..., -1] *= 1e-3
    bound_values = 2 * hsv[..., order:].sum(axis=-1) if bound else np.full(f.shape, np.nan)
    step_values = 1e-3 * f if step else np.full(f.shape, np.nan)
    dims = ("theta2", "theta3")
    ds = xr.Dataset(
        {
            "M": (dims + ("coordinate", "coordinate_col"), M),
            "K": (dims + ("coordinate", "coordinate_col"), K),
            "frequencies": (dims + ("mode",), freqs),
            "n_rigid": (dims, np.full(f.shape, n_rigid)),
            "hsv": (dims + ("hsv_index",), hsv),
            "bound": (dims, bound_values),
            "step_error": (dims, step_values),
            "step_error_rel": (dims, step_values),
            "status": (dims, np.zeros(f.shape, dtype=int)),
            "n_rhp_poles": (dims, np.zeros(f.shape, dtype=int)),
        },
        coords={"theta2": th2, "theta3": th3, "hsv_index": np.arange(1, 2 * n + 1), "mode": np.arange(n)},
        attrs={
            "model": "synthetic", "method": "shifted_bt", "shift": 0.2, "horizon": 5.0 if step else np.nan,
            "time_unit": "normalized time τ = ω t", "order_requested": order, "n_states_full": 2 * n,
        },
    )  # fmt: skip
    return ds


def artists(fig: Figure) -> dict[str, int]:
    """Lines, collections, images and patches over all axes of ``fig`` (colorbars included)."""
    counts = {"lines": 0, "collections": 0, "images": 0, "patches": 0, "axes": len(fig.axes)}
    for ax in fig.axes:
        counts["lines"] += sum(isinstance(a, Line2D) for a in ax.get_children())
        counts["collections"] += sum(isinstance(a, Collection) for a in ax.get_children())
        counts["images"] += sum(isinstance(a, AxesImage) for a in ax.get_children())
        counts["patches"] += len(ax.patches)
    return counts


def data_axes(fig: Figure):
    """The panels (axes that are not colorbars)."""
    return [ax for ax in fig.axes if not hasattr(ax, "_colorbar")]


@pytest.mark.parametrize("depends", [("theta2", "theta3"), ("theta3",)], ids=["coupled-like", "radial-like"])
def test_the_number_of_artists_does_not_grow_with_the_grid(depends):
    small = artists(summary_figure(synthetic(2, 5, depends=depends)))
    large = artists(summary_figure(synthetic(40, 50, depends=depends)))  # 2,000 configurations
    assert small == large
    assert large["lines"] + large["collections"] + large["images"] < 40


def test_the_saved_figure_is_built_from_a_fixed_number_of_artists(tmp_path, monkeypatch):
    """Through plot_summary (what `flexred sweep` calls): the figure it saves, for 10 and 2,000 configurations."""
    saved = []
    original = Figure.savefig

    def recording(self, *args, **kwargs):
        saved.append(artists(self))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", recording)
    for n2, n3 in ((2, 5), (40, 50)):
        path = plot_summary(synthetic(n2, n3), tmp_path / f"s{n2}.png")
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(saved) == 2 and saved[0] == saved[1]


def test_dependent_angles_are_read_from_M_and_K():
    assert dependent_angles(synthetic(3, 4, depends=("theta2", "theta3"))) == ("theta2", "theta3")
    assert dependent_angles(synthetic(3, 4, depends=("theta3",))) == ("theta3",)
    assert dependent_angles(synthetic(3, 4, depends=("theta2",))) == ("theta2",)
    assert dependent_angles(synthetic(3, 4, depends=())) == ()
    assert dependent_angles(synthetic(1, 4, depends=("theta2", "theta3"))) == ("theta3",)  # one θ2 value


def test_dependence_is_found_in_any_block_of_the_grid():
    """Read in blocks (bounded memory for large sweeps): a change in the last θ2 slice only is found."""
    from flexred.reduction.sweep.summary import _varies

    ds = synthetic(9, 4, depends=("theta3",))
    M = ds.M.values.copy()
    M[-1, 2] *= 1.0 + 1e-9
    changed = ds.assign(M=(ds.M.dims, M))
    for block in (1, 16, 1 << 22):
        assert not _varies(ds.M, "theta2", block_values=block)
        assert _varies(changed.M, "theta2", block_values=block)
    assert dependent_angles(changed) == ("theta2", "theta3")


def test_a_model_depending_on_one_angle_is_drawn_as_curves_over_that_angle():
    fig = summary_figure(synthetic(6, 11, depends=("theta3",)))
    panels = data_axes(fig)
    assert not any(isinstance(a, (AxesImage,)) for ax in panels for a in ax.get_children())
    maps = [ax for ax in panels if ax.get_xlabel() == "θ3 [deg]"]
    assert len(maps) == 3  # frequencies, bound, step error
    for ax in maps:
        assert ax.get_xlim() == (0.0, 180.0)  # the axis ends where the grid ends
        # curves, not one line per θ2 value: 2 flexible frequencies, or one line
        assert len(ax.lines) in (1, 2)


def test_a_model_depending_on_both_angles_is_drawn_as_maps_ending_at_the_grid():
    ds = synthetic(7, 9)
    fig = summary_figure(ds)
    maps = [ax for ax in data_axes(fig) if ax.get_ylabel() == "θ2 [deg]"]
    assert len(maps) == 3
    for ax in maps:
        assert ax.get_xlim() == (0.0, 180.0) and ax.get_ylim() == (0.0, 90.0)
        assert len(ax.images) + len(ax.collections) == 1


def test_non_uniform_grids_are_drawn_as_one_mesh():
    ds = synthetic(7, 9)
    ds = ds.assign_coords(theta3=np.array([0.0, 1.0, 5.0, 20.0, 50.0, 90.0, 120.0, 170.0, 180.0]))
    maps = [ax for ax in data_axes(summary_figure(ds)) if ax.get_ylabel() == "θ2 [deg]"]
    assert all(len(ax.collections) == 1 and not ax.images and ax.get_xlim() == (0.0, 180.0) for ax in maps)


def test_hsv_panel_shows_percentile_bands():
    ds = synthetic(20, 30)
    (ax,) = [ax for ax in data_axes(summary_figure(ds)) if ax.get_xlabel() == "index k"]
    assert ax.get_xlim() == (1.0, 8.0)
    assert len(ax.collections) == 2  # min-max and 5-95 % bands
    median = [line for line in ax.lines if line.get_label() == "median"][0]
    hsv = ds.hsv.values.reshape(-1, 8)
    np.testing.assert_allclose(median.get_ydata(), np.median(hsv, axis=0), rtol=1e-12)
    band = ax.collections[0].get_paths()[0].vertices[:, 1]  # min-max: the lowest and highest values
    assert np.isclose(band.min(), hsv.min(), rtol=1e-12) and np.isclose(band.max(), hsv.max(), rtol=1e-12)


@pytest.mark.parametrize("bound,step,panels", [(True, True, 4), (False, True, 3), (True, False, 3), (False, False, 2)])
def test_no_empty_panels(bound, step, panels):
    fig = summary_figure(synthetic(4, 5, bound=bound, step=step))
    axes = data_axes(fig)
    assert len(axes) == panels
    titles = " | ".join(ax.get_title() for ax in axes)
    assert ("bound" in titles) == bound and ("step error" in titles) == step
    for ax in axes:  # every panel draws something
        assert ax.lines or ax.collections or ax.images


def test_titles_say_the_units_and_the_horizon():
    fig = summary_figure(synthetic(4, 5))
    text = " | ".join([ax.get_title() for ax in data_axes(fig)] + [fig.get_suptitle()])
    assert "rad/time" not in text
    assert "rad per unit of τ" in text
    assert "0 ≤ τ ≤ 5" in text
    assert time_symbol(synthetic(2, 2).assign_attrs(time_unit="s")) == "t"


@pytest.fixture(scope="module")
def radial_sweep():
    from flexred.reduction.sweep import sweep

    return sweep("radial", theta2="0:90:3", theta3="0:180:7", order=7, progress=False)


def test_real_radial_sweep_is_drawn_over_theta3(radial_sweep, tmp_path):
    assert dependent_angles(radial_sweep) == ("theta3",)  # the radial model does not depend on θ2 (docs/sweep.md)
    fig = summary_figure(radial_sweep)
    assert {ax.get_xlabel() for ax in data_axes(fig)} == {"θ3 [deg]", "index k"}
    assert plot_summary(radial_sweep, tmp_path / "r.png").stat().st_size > 10_000


def test_real_coupled_sweep_is_drawn_over_both_angles():
    from flexred.reduction.sweep import sweep

    ds = sweep("coupled", theta2="0:90:3", theta3="0:180:4", method="shifted_bt", horizon=None, progress=False)
    assert dependent_angles(ds) == ("theta2", "theta3")
    axes = data_axes(summary_figure(ds))
    assert len(axes) == 3  # frequency, HSVs, bound; no step-error panel without step responses
    ds = sweep("coupled", theta2="0:90:3", theta3="0:180:4", method="structure_bt", order=10, progress=False)
    titles = [ax.get_title() for ax in data_axes(summary_figure(ds))]
    assert len(titles) == 3 and not any("bound" in t for t in titles)  # structure_bt has no a-priori bound


@pytest.mark.slow
def test_the_notebook_shows_its_figures_under_the_agg_backend(tmp_path):
    """Executed as CI runs it (MPLBACKEND=Agg): every plotting cell has a PNG output."""
    import nbclient
    import nbformat

    nb = nbformat.read(ROOT / "notebooks" / "sweep.ipynb", as_version=4)
    env_backend = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"
    try:
        nbclient.NotebookClient(
            nb, kernel_name="python3", timeout=300, resources={"metadata": {"path": str(tmp_path)}}
        ).execute()
    finally:
        if env_backend is None:
            os.environ.pop("MPLBACKEND")
        else:
            os.environ["MPLBACKEND"] = env_backend
    code = [c for c in nb.cells if c.cell_type == "code"]
    last_lines = [c.source.rstrip().splitlines()[-1] for c in code]
    plotting = [c for c, last in zip(code, last_lines) if last == "fig" or last.startswith("summary_figure(")]
    assert len(plotting) >= 4
    for cell in plotting:
        assert any("image/png" in out.get("data", {}) for out in cell.outputs), cell.source[:80]
    assert not any("n_rhp_poles" in c.source and "pcolormesh" in c.source for c in code)
