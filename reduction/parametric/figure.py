"""Figure of the validation errors over the box (matplotlib object-oriented API)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_errors"]


def plot_errors(report, path=None, title: str = "", *, record: bool = False):
    """Write a PNG of the relative H∞ errors of the parametric model, local models and element-wise
    interpolation at the validation configurations (1 angle: lines over θ; 2 angles: three maps).

    Returns the path written, or the ``matplotlib.figure.Figure`` when ``path`` is None."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    theta = np.degrees(report.theta)
    series = (
        ("parametric (one global basis)", report.parametric),
        ("local reductions, same order", report.local),
        ("element-wise interpolation", report.elementwise),
    )
    names = report.angle_names or tuple(f"angle{i + 1}" for i in range(theta.shape[1]))
    if theta.shape[1] == 1:
        fig = Figure(figsize=(7, 4))
        ax = fig.add_subplot()
        order = np.argsort(theta[:, 0])
        for label, err in series:
            ax.semilogy(theta[order, 0], err[order], marker=".", label=f"{label}: max {err.max():.3g}")
        for s in np.degrees(report.samples[:, 0]):
            ax.axvline(s, color="0.85", lw=0.8, zorder=0)
        ax.set_xlabel(f"{names[0]} [deg]")
        ax.set_ylabel(f"relative H∞ error on Re s = {report.shift:g}")
        ax.legend(fontsize=8)
    else:
        fig = Figure(figsize=(13, 4), layout="constrained")
        axes = fig.subplots(1, 3, sharex=True, sharey=True)
        values = np.concatenate([e for _, e in series])
        norm = LogNorm(vmin=max(values.min(), 1e-16), vmax=values.max())
        for ax, (label, err) in zip(axes, series):
            sc = ax.scatter(theta[:, 0], theta[:, 1], c=np.maximum(err, norm.vmin), norm=norm, s=18, cmap="viridis")
            ax.set_title(f"{label}\nmax {err.max():.3g}", fontsize=9)
            ax.set_xlabel(f"{names[0]} [deg]")
        axes[0].plot(np.degrees(report.samples[:, 0]), np.degrees(report.samples[:, 1]), "r+", label="greedy samples")
        axes[0].legend(fontsize=7, loc="upper right")
        axes[0].set_ylabel(f"{names[1]} [deg]")
        fig.colorbar(sc, ax=axes, label=f"relative H∞ error on Re s = {report.shift:g}")
    fig.suptitle(title or f"order {report.order}, method {report.method}", fontsize=10)
    if path is None:
        return fig
    from flexred.output import save_figure

    return save_figure(fig, Path(path), dpi=110, record=record)
