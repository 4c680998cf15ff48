r"""Summary of a sweep dataset: a few lines of text, and a figure whose cost does not grow with the grid.

:func:`summary_lines` gives the text `flexred sweep` prints; :func:`summary_figure` /
:func:`plot_summary` the figure it writes.

One matplotlib artist per configuration (a line per HSV curve) costs about 0.4 ms each to build
and draw: 40,000 configurations took 17 s, more than the sweep. Every panel here is a fixed
number of artists whatever the grid size:

* the decay of the shifted Hankel singular values as percentile bands over the configurations
  (median line, 5-95 % band, min-max band: three artists);
* maps only over the angles the model depends on -- one image over (θ2, θ3) when it depends on
  both, curves over the one angle otherwise (the radial model: over θ3) -- read from the
  dataset's ``M`` and ``K`` (a model that does not depend on an angle has bitwise-equal ``M``,
  ``K`` along it, see ``docs/sweep.md``);
* a panel only for what was computed: no bound panel for a method without an a-priori bound,
  no step-error panel for a sweep without step responses.

Axes end where the grid ends; titles say the units (the manipulator models run in normalized time
τ = ωt, so frequencies are in rad per unit of τ) and the step-response horizon.

Examples
--------
>>> from flexred.reduction.sweep.api import sweep                                  # doctest: +SKIP
>>> from flexred.reduction.sweep.summary import summary_figure, plot_summary    # doctest: +SKIP
>>> ds = sweep("radial", theta2="0:90:10", theta3="0:180:37", progress=False)  # doctest: +SKIP
>>> fig = summary_figure(ds)               # a matplotlib Figure (object-oriented API, no pyplot)
>>> plot_summary(ds, "radial.png")         # the same figure as a PNG file
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = [
    "ANGLE_AXES",
    "HSV_PERCENTILES",
    "summary_lines",
    "dependent_angles",
    "time_symbol",
    "summary_figure",
    "plot_summary",
]

#: the grid axes of a sweep dataset, in the order of the dataset's dimensions
ANGLE_AXES = ("theta2", "theta3")

#: the percentiles of the HSV bands (outer band, inner band, median)
HSV_PERCENTILES = (0.0, 5.0, 50.0, 95.0, 100.0)

#: relative difference below which M, K count as equal along an angle (the sweep's models that
#: do not depend on an angle give bitwise-equal M, K along it)
_EQUAL_RTOL = 1e-12

_LABELS = {"theta2": "θ2 [deg]", "theta3": "θ3 [deg]"}


def grid_axes(ds) -> tuple[str, ...]:
    """The grid dimensions of a sweep dataset: :data:`ANGLE_AXES`, or an arm sweep's own (``grid_axes``)."""
    axes = ds.attrs.get("grid_axes")
    if axes is None:
        return ANGLE_AXES
    return (axes,) if isinstance(axes, str) else tuple(str(a) for a in np.atleast_1d(axes))


def _label(axis: str) -> str:
    return _LABELS.get(axis, f"{axis} [deg]")


def summary_lines(ds) -> list[str]:
    """A few lines describing a sweep dataset (for the CLI)."""
    sizes = [ds.sizes[a] for a in grid_axes(ds)]
    n2, n3 = (sizes[0], 1) if len(sizes) == 1 else (sizes[0], int(np.prod(sizes[1:])))
    failed = int((ds.status != 0).sum())
    rhp = int((ds.n_rhp_poles > 0).sum())
    orders = np.unique(ds.order.values)
    lines = [
        f"model {ds.attrs['model']}: {n2} x {n3} = {n2 * n3} configurations, method {ds.attrs['method']}, "
        f"shift {ds.attrs['shift']:g}, reduced orders {', '.join(str(int(o)) for o in orders)} of {ds.attrs['n_states_full']}",
        f"bound (H-inf on Re s = shift): {float(ds.bound.min()):.4g} .. {float(ds.bound.max()):.4g}"
        if np.isfinite(ds.bound.values).any()
        else "bound: none (method has no a-priori bound)",
        f"relative step error on [0, {ds.attrs['horizon']:g}]: {float(ds.step_error_rel.min()):.3g} .. "
        f"{float(ds.step_error_rel.max()):.3g}{_worst_channel(ds)}"
        if np.isfinite(ds.step_error_rel.values).any()
        else "step error: not computed",
        f"configurations whose reduced model has right-half-plane poles: {rhp} of {n2 * n3}; failed: {failed}",
    ]
    if rhp and ds.attrs.get("method") == "shifted_bt":
        lines.append(
            "  (the report's method does not keep the poles on the jω axis; --method structure_bt or "
            "rigid_modal does, see docs/compare.md)"
        )
    if int(ds.attrs.get("certificate_computed", 0)) and np.isfinite(ds.certificate.values).any():
        lines.insert(
            3,
            f"certified bound of the step error on [0, {ds.attrs['horizon']:g}]: "
            f"{float(ds.certificate.min()):.3g} .. {float(ds.certificate.max()):.3g} (absolute; the step "
            f"error itself: {float(ds.step_error.min()):.3g} .. {float(ds.step_error.max()):.3g})",
        )
    return lines


def _worst_channel(ds) -> str:
    """`` (per channel, each relative to its own peak; largest: tau -> y)`` for the summary line."""
    if "step_error_rel_channel" not in ds:
        return ""
    values = np.asarray(ds.step_error_rel_channel.transpose(..., "output", "input").values, dtype=float)
    flat = values.reshape(-1, values.shape[-2] * values.shape[-1])
    if not np.isfinite(flat).any():
        return ""
    _, channel = np.unravel_index(int(np.nanargmax(flat)), flat.shape)
    i, j = np.unravel_index(int(channel), values.shape[-2:])
    return f" (per input-output channel, each relative to its own peak; largest: {ds.input.values[j]} -> {ds.output.values[i]})"


def dependent_angles(ds) -> tuple[str, ...]:
    """The grid angles along which the sweep's model changes (``"theta2"``, ``"theta3"``).

    An angle counts when the grid has more than one value of it and ``M`` or ``K`` differ along
    it by more than ``1e-12`` relative (datasets without ``M``, ``K`` are judged by their
    ``frequencies`` and ``hsv``).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep dataset (:func:`flexred.reduction.sweep.sweep`).

    Returns
    -------
    tuple of str
        A sub-sequence of :data:`ANGLE_AXES`; ``("theta3",)`` for the radial model.
    """
    names = [v for v in ("M", "K") if v in ds] or [v for v in ("frequencies", "hsv") if v in ds]
    if "C" in ds and ds.C.ndim > 2:  # an arm whose sensors move with the configuration
        names.append("C")
    return tuple(
        axis
        for axis in grid_axes(ds)
        if ds.sizes.get(axis, 1) > 1 and any(axis in ds[name].dims and _varies(ds[name], axis) for name in names)
    )


def _varies(da, axis: str, block_values: int = 1 << 22) -> bool:
    """Whether ``da`` differs along ``axis`` from its first slice (read in blocks of ~32 MB)."""
    da = da.transpose(axis, ...)
    first = np.asarray(da.isel({axis: 0}).values, dtype=float)
    scale = max(float(np.nanmax(np.abs(first), initial=0.0)), np.finfo(float).tiny)
    step = max(1, block_values // max(first.size, 1))
    for start in range(1, da.sizes[axis], step):
        block = np.asarray(da.isel({axis: slice(start, start + step)}).values, dtype=float)
        if not (np.isnan(block) == np.isnan(first)).all():
            return True
        with np.errstate(invalid="ignore"):
            if np.nanmax(np.abs(block - first), initial=0.0) > _EQUAL_RTOL * scale:
                return True
    return False


def time_symbol(ds) -> str:
    """``"τ"`` for a model in normalized time τ = ωt (the manipulator models), else ``"t"``."""
    return "τ" if "τ" in str(ds.attrs.get("time_unit", "τ")) else "t"


def _uniform(x: np.ndarray) -> bool:
    if x.size < 3:
        return True
    d = np.diff(x)
    return bool(np.allclose(d, d[0], rtol=1e-6, atol=0.0))


def _positive(values: np.ndarray) -> np.ndarray:
    """Finite positive values as they are, everything else NaN (blank on a log scale)."""
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(values) & (values > 0), values, np.nan)


def _log_norm(values: np.ndarray):
    from matplotlib.colors import LogNorm, Normalize

    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    if lo == hi:
        lo, hi = lo / 2.0, hi * 2.0
    return LogNorm(lo, hi)


class _Panels:
    """Draws quantities of one sweep over the angles its model depends on (fixed artist count)."""

    def __init__(self, fig, ds):
        self.fig = fig
        self.ds = ds
        self.axes = dependent_angles(ds)
        if not self.axes:  # nothing varies: curves over the longest grid axis (flat), or one point
            longest = max(grid_axes(ds), key=lambda a: ds.sizes.get(a, 1))
            self.axes = (longest,)
        elif len(self.axes) > 2:  # an arm swept over more than two angles: maps over the first two
            self.axes = self.axes[:2]

    def _slice(self, da):
        """``da`` restricted to the dependent angles (first value of the others)."""
        drop = {a: 0 for a in grid_axes(self.ds) if a not in self.axes and a in da.dims}
        return da.isel(drop)

    def draw(self, ax, da, title: str, unit: str, log: bool = False, *, every_column: bool = False):
        """A map over (θ2, θ3) or curves over one angle of ``da`` (dims: the angles [, one more])."""
        da = self._slice(da)
        if len(self.axes) == 2:
            values = np.asarray(da.transpose(*self.axes).values, dtype=float)
            self._map(ax, values, unit, log)
        else:
            axis = self.axes[0]
            x = np.asarray(self.ds[axis].values, dtype=float)
            values = np.asarray(da.transpose(axis, ...).values, dtype=float).reshape(x.size, -1)
            if not every_column:
                values = values[:, :1]
            if log:
                values = _positive(values)
            ax.plot(x, values, ".-" if x.size <= 60 else "-", color=None if every_column else "C0")
            if log:
                ax.set_yscale("log")
            ax.set_xlabel(_label(axis))
            ax.set_ylabel(unit)
            if x.size > 1:
                ax.set_xlim(x[0], x[-1])
        ax.set_title(title, fontsize=10)

    def _map(self, ax, values: np.ndarray, unit: str, log: bool):
        a2, a3 = self.axes
        th2 = np.asarray(self.ds[a2].values, dtype=float)
        th3 = np.asarray(self.ds[a3].values, dtype=float)
        norm = None
        if log:
            values = _positive(values)
            norm = _log_norm(values)
        if _uniform(th2) and _uniform(th3):  # an image: drawing cost set by the pixels, not the grid
            d3 = (th3[-1] - th3[0]) / (th3.size - 1)
            d2 = (th2[-1] - th2[0]) / (th2.size - 1)
            mappable = ax.imshow(
                values, origin="lower", aspect="auto", interpolation="nearest", norm=norm,
                extent=(th3[0] - d3 / 2, th3[-1] + d3 / 2, th2[0] - d2 / 2, th2[-1] + d2 / 2),
            )  # fmt: skip
        else:
            mappable = ax.pcolormesh(th3, th2, values, shading="nearest", norm=norm)
        self.fig.colorbar(mappable, ax=ax, label=unit)
        ax.set_xlim(th3[0], th3[-1])
        ax.set_ylim(th2[0], th2[-1])
        ax.set_xlabel(_label(a3))
        ax.set_ylabel(_label(a2))


def _hsv_bands(ax, ds, tau: str) -> None:
    """Median, 5-95 % and min-max of the shifted HSVs over all configurations (three artists)."""
    hsv = np.asarray(ds.hsv.values, dtype=float).reshape(-1, ds.sizes["hsv_index"])
    index = np.asarray(ds.hsv_index.values)
    rows = np.isfinite(hsv).all(axis=1)
    if rows.any():
        floor = np.finfo(float).eps * float(hsv[rows].max())
        lo, p5, med, p95, hi = np.maximum(np.percentile(hsv[rows], HSV_PERCENTILES, axis=0), floor)
        ax.fill_between(index, lo, hi, color="C0", alpha=0.18, lw=0, label="min-max")
        ax.fill_between(index, p5, p95, color="C0", alpha=0.40, lw=0, label="5-95 %")
        ax.semilogy(index, med, ".-", color="C0", label="median")
        order = int(ds.attrs.get("order_requested", -1))
        if 0 < order < index[-1]:
            ax.axvline(order + 0.5, color="k", ls="--", lw=0.8, label=f"order {order}")
        ax.legend(fontsize=8, loc="lower left")
    ax.set_xlim(index[0], index[-1])
    ax.set_xlabel("index k")
    ax.set_ylabel("σ_k [output unit / input unit]")
    n = int(rows.sum())
    ax.set_title(
        f"shifted Hankel singular values (a = {float(ds.attrs['shift']):g} per unit of {tau}), {n} configurations",
        fontsize=10,
    )


def step_error_by_output_kind(ds):
    """The relative step error per output kind: ``step_error_rel_channel`` maximized over the inputs
    and the outputs of each kind (``output_kind`` of an arm: position, velocity, acceleration; for
    a dataset without output kinds, each output is its own kind). Dims: the grid axes, ``kind``."""
    import xarray as xr

    channel = ds.step_error_rel_channel
    outputs = [str(o) for o in ds.output.values]
    kinds = [str(k) for k in ds.output_kind.values] if "output_kind" in ds.coords else outputs
    groups = list(dict.fromkeys(kinds))
    parts = [
        channel.isel(output=[i for i, k in enumerate(kinds) if k == g]).max(dim=("output", "input"), skipna=True)
        for g in groups
    ]
    return xr.concat(parts, dim="kind").assign_coords(kind=groups)


def _step_error_panel(drawer, ax, ds, tau: str, horizon: float) -> None:
    """The relative step error: a map of the max over channels (two angles) or one curve per output kind."""
    title = f"relative step error per channel (each to its own peak), max over 0 ≤ {tau} ≤ {horizon:g}"
    unit = "max|y_ij - y_r,ij| / max|y_ij|"
    if len(drawer.axes) == 2 or "step_error_rel_channel" not in ds:
        drawer.draw(ax, ds.step_error_rel, title + ", max over channels", unit, log=True)
        return
    by_kind = step_error_by_output_kind(ds)
    drawer.draw(ax, by_kind, title, unit, log=True, every_column=True)
    ax.legend([str(k) for k in by_kind.kind.values], fontsize=8, title="outputs", title_fontsize=8)


def _fixed_margins(fig, shape: tuple[int, int]) -> None:
    """Margins and gaps in inches for the summary's panels: the same room constrained layout gave
    them (the longest tick labels, axis labels, colorbars), without its text measurements (a third
    of the figure's cost)."""
    width, height = fig.get_size_inches()
    rows, cols = shape
    left, right, bottom, top = 0.75, 0.2, 0.55, 0.65  # y label + ticks, -, x label + ticks, title + suptitle
    panel_w = (width - left - right - (cols - 1) * 0.85) / cols  # gap: the next panel's y label and ticks
    panel_h = (height - bottom - top - (rows - 1) * 0.9) / rows  # gap: x label + ticks, the next title
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=0.85 / panel_w,
        hspace=0.9 / panel_h,
    )


def summary_figure(ds):
    """The summary figure of a sweep dataset as a :class:`matplotlib.figure.Figure`.

    Panels: the first flexible frequency, the HSV decay (percentile bands), the a-priori bound
    (only if the method has one) and the relative step error (only if step responses were
    computed), each over the angles the model depends on (:func:`dependent_angles`). The number of
    artists does not depend on the number of configurations.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep dataset (:func:`flexred.reduction.sweep.sweep`, :func:`flexred.reduction.sweep.open_sweep`).

    Returns
    -------
    matplotlib.figure.Figure
        Not attached to pyplot (no global state, the caller's backend is left alone).
    """
    from matplotlib.figure import Figure

    from flexred.reduction.sweep.log_labels import use_plain_log_labels

    tau = time_symbol(ds)
    panels = ["frequency", "hsv"]
    has_bound = "bound" in ds and bool(np.isfinite(ds.bound.values).any())
    horizon = float(ds.attrs.get("horizon", np.nan))
    has_step = "step_error_rel" in ds and bool(np.isfinite(ds.step_error_rel.values).any())
    panels += ["bound"] * has_bound + ["step"] * has_step
    shape = (2, 2) if len(panels) == 4 else (1, len(panels))
    fig = Figure(figsize=(11, 8) if shape == (2, 2) else (5.5 * len(panels), 4.2))
    _fixed_margins(fig, shape)  # before the colorbars, which take their room from their panel
    axes = np.ravel(fig.subplots(*shape, squeeze=False))
    drawer = _Panels(fig, ds)
    freq_unit = f"rad per unit of {tau}"
    if "grid_axes" in ds.attrs:  # an arm in its own units (e.g. rad/s)
        freq_unit = f"rad/{ds.attrs.get('time_unit', 'time')}"
    for ax, panel in zip(axes, panels):
        if panel == "frequency":
            n_rigid = int(ds.n_rigid.max())
            flexible = ds.frequencies.isel(mode=slice(min(n_rigid, ds.sizes["mode"] - 1), None))
            if len(drawer.axes) == 2:
                drawer.draw(ax, flexible.isel(mode=0), f"first flexible frequency [{freq_unit}]", freq_unit)
            else:
                drawer.draw(ax, flexible, f"flexible frequencies [{freq_unit}]", freq_unit, every_column=True)
        elif panel == "hsv":
            _hsv_bands(ax, ds, tau)
        elif panel == "bound":
            drawer.draw(
                ax, ds.bound, "a-priori bound 2Σσ of the H∞ error on Re s = a", "output unit / input unit", log=True
            )
        else:
            _step_error_panel(drawer, ax, ds, tau, horizon)
    n = int(np.prod([ds.sizes[a] for a in grid_axes(ds)]))
    failed = int((ds.status != 0).sum()) if "status" in ds else 0
    rhp = int((ds.n_rhp_poles > 0).sum()) if "n_rhp_poles" in ds else 0
    depends = " and ".join(a.replace("theta", "θ") for a in dependent_angles(ds)) or "neither grid angle"
    signals = ""
    if "grid_axes" in ds.attrs:  # an arm: its named inputs and sensors
        signals = f" ({', '.join(map(str, ds.input.values))} → {', '.join(map(str, ds.output.values))})"
    fig.suptitle(
        f"flexred sweep: {ds.attrs.get('model', '?')} model{signals} (depends on {depends}), {ds.attrs.get('method', '?')}, "
        f"shift {float(ds.attrs['shift']):g}; {n} configurations, {rhp} with right-half-plane poles, {failed} failed",
        fontsize=11,
    )
    use_plain_log_labels(fig)  # the same labels without matplotlib's mathtext parser (a third of the figure's cost)
    return fig


def plot_summary(ds, path: str | os.PathLike) -> Path:
    """Write :func:`summary_figure` of ``ds`` to ``path`` (PNG, 110 dpi, atomically); returns the path."""
    from flexred.output import save_figure

    return save_figure(summary_figure(ds), path, dpi=110, format="png")
