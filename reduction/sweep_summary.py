"""Summary of a sweep dataset: a few lines of text and a summary figure (PNG)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["summary_lines", "plot_summary"]


def grid_axes(ds) -> list[str]:
    """The grid dimensions of a sweep dataset (``theta2``, ``theta3`` for the built-in models)."""
    axes = ds.attrs.get("grid_axes", ["theta2", "theta3"])
    return [axes] if isinstance(axes, str) else [str(a) for a in np.atleast_1d(axes)]


def _angle_label(name: str) -> str:
    return {"theta1": "θ1", "theta2": "θ2", "theta3": "θ3"}.get(name, name)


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
        f"{float(ds.step_error_rel.max()):.3g}"
        if np.isfinite(ds.step_error_rel.values).any()
        else "step error: not computed",
        f"configurations whose reduced model has right-half-plane poles: {rhp} of {n2 * n3}; failed: {failed}",
    ]
    if rhp and ds.attrs.get("method") == "shifted_bt":
        lines.append("  (the report's method does not keep the poles on the jω axis; --method structure_bt or "
                     "rigid_modal does, see docs/compare.md)")
    if int(ds.attrs.get("certificate_computed", 0)) and np.isfinite(ds.certificate.values).any():
        lines.insert(3, f"certified bound of the step error on [0, {ds.attrs['horizon']:g}]: "
                        f"{float(ds.certificate.min()):.3g} .. {float(ds.certificate.max()):.3g} (absolute; the step "
                        f"error itself: {float(ds.step_error.min()):.3g} .. {float(ds.step_error.max()):.3g})")
    return lines


def plot_summary(ds, path: str | os.PathLike) -> Path:
    """Write a 2×2 summary figure (PNG) of a sweep: frequencies, HSVs, bound, step error."""
    # the object-oriented API: no pyplot state, and the caller's backend is left alone
    from matplotlib.figure import Figure

    path = Path(path)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    n_rigid = int(ds.n_rigid.max())
    first_flexible = ds.frequencies.isel(mode=min(n_rigid, ds.sizes["mode"] - 1))
    names = grid_axes(ds)
    extra = {a: 0 for a in names[2:]}  # a grid of more than two axes: the first slice of the others
    if extra:
        ds = ds.isel(extra)
        first_flexible = first_flexible.isel(extra)
    a2, a3 = (names[0], None) if len(names) == 1 else (names[0], names[1])
    th2 = ds[a2].values
    th3 = ds[a3].values if a3 is not None else np.zeros(1)
    l2, l3 = _angle_label(a2), _angle_label(a3 or "")
    time_unit = "time" if "grid_axes" not in ds.attrs else str(ds.attrs.get("time_unit", "time"))

    def _map(ax, values, title, log=False):
        if log:  # zero (a bound at the full order, --tol) or NaN (failed) stays blank
            values = np.asarray(values, dtype=float)
            positive = np.isfinite(values) & (values > 0)
            data = np.full(values.shape, np.nan)
            data[positive] = np.log10(values[positive])
        else:
            data = values
        if th2.size > 1 and th3.size > 1:
            mesh = ax.pcolormesh(th3, th2, data, shading="auto")
            fig.colorbar(mesh, ax=ax)
            ax.set_xlabel(f"{l3} [deg]")
            ax.set_ylabel(f"{l2} [deg]")
        else:
            x = th3 if th3.size > 1 else th2
            ax.plot(x, np.ravel(data), ".-")
            ax.set_xlabel(f"{l3} [deg]" if th3.size > 1 else f"{l2} [deg]")
        ax.set_title(title)

    _map(axes[0, 0], first_flexible.values, f"first flexible frequency [rad/{time_unit}]")
    hsv = ds.hsv.values.reshape(-1, ds.sizes["hsv_index"])
    axes[0, 1].semilogy(ds.hsv_index.values, hsv.T, color="C0", alpha=max(0.02, min(1.0, 5.0 / hsv.shape[0])))
    axes[0, 1].set_xlabel("index")
    axes[0, 1].set_title("shifted Hankel singular values, all configurations")
    _map(axes[1, 0], ds.bound.values, "log10 bound (H∞ on Re s = a)", log=True)
    _map(axes[1, 1], ds.step_error_rel.values, "log10 relative step error", log=True)
    outputs = ", ".join(str(o) for o in ds.output.values)
    inputs = ", ".join(str(i) for i in ds.input.values)
    fig.suptitle(f"flexred sweep: {ds.attrs['model']} model ({inputs} -> {outputs}), {ds.attrs['method']}, "
                 f"shift {ds.attrs['shift']:g}")
    fig.savefig(path, dpi=110)
    return path
