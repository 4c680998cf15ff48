"""The figure of ``flexred closedloop``: closed-loop stability and cost ratio over the swept angle, and the slew."""

from __future__ import annotations

from pathlib import Path


def plot_closed_loop(grid, path: Path, slew=None, *, software: str = "flexred closedloop") -> Path:
    """The figure of a closed-loop grid: stability and cost ratio over the swept angle (and the slew), PNG at ``path``."""
    import numpy as np
    from matplotlib.figure import Figure

    axis = grid.angle_names.index(grid.axis)
    x = grid.angles_deg[:, axis]
    fig = Figure(figsize=(7, 7.5 if slew is not None else 5), constrained_layout=True)
    axes = fig.subplots(3 if slew is not None else 2, 1)
    ax1, ax2 = axes[0], axes[1]
    ax2.sharex(ax1)
    if grid.dt is None:
        ax1.plot(x, [c.loop.max_real_part for c in grid.configurations], label="design on reduced model")
        ax1.plot(x, [c.full_loop.max_real_part for c in grid.configurations], "--", label="optimal LQG on full model")
        ax1.set_ylabel("max Re(s) closed loop [1/s]")
        ax1.axhline(0, color="k", lw=0.5)
    else:
        ax1.plot(x, [c.loop.spectral_radius for c in grid.configurations], label="design on reduced model")
        ax1.plot(
            x, [c.full_loop.spectral_radius for c in grid.configurations], "--", label="optimal dLQG on full model"
        )
        ax1.set_ylabel("spectral radius closed loop")
        ax1.axhline(1, color="k", lw=0.5)
    ax1.legend()
    ax1.set_title(f"{grid.design} on {grid.method} order {grid.order}, closed around the full {grid.model} model")
    ratio = np.array([c.cost_ratio for c in grid.configurations])
    ax2.semilogy(x, np.where(np.isfinite(ratio), ratio, np.nan), "o-", ms=3)
    ax2.set_ylabel("cost ratio (design / optimal on full model)")
    ax2.set_xlabel(f"{grid.axis} [deg]")
    if slew is not None:
        ax3 = axes[2]
        label = "tip deflection v̄_y3 [ℓ3]" if slew.deflection == "vbar_y3" else f"{slew.deflection}"
        if getattr(slew, "about_equilibrium", False):  # gravity: the coordinate itself, its static sag included
            label += " (static deflection under gravity included)"
        ax3.plot(slew.time, slew.coordinates[slew.deflection], label=label)
        ax3.plot(
            slew.time,
            np.radians(1) * 0 + (slew.coordinates[grid.axis] - np.radians(slew.target_deg[axis])),
            label=f"{grid.axis} - target [rad]",
        )
        ax3.set_xlabel("t [s]")
        ax3.legend()
        ax3.set_title(
            f"nonlinear plant: slew {slew.start_deg[axis]:g} -> {slew.target_deg[axis]:g} deg"
            f" ({'stable' if slew.stable else 'NOT settled'})"
        )
    from flexred.output import save_figure

    return save_figure(fig, path, metadata={"Software": f"{software} (matplotlib)"})
