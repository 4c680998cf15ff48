"""The spin-up of Kane, Ryan & Banerjee (1987) on the nonlinear plant of a chain (docs/links.md): a
10 m beam (EI = 14,000 N m², ρA = 1.2 kg/m) on a hub of 1e6 kg m² driven through
Ω(t) = (Ω_s/T_s)(t - (T_s/2π) sin(2πt/T_s)) to Ω_s = 6 rad/s in T_s = 15 s, with and without
foreshortening; prints the tip deflection every 2 s and the wall time.

    .venv/bin/python benchmarks/links_spinup.py
"""

from __future__ import annotations

import time

import numpy as np

from flexred.errors import IntegrationError
from flexred.models.links import flexible_link, joint, planar_chain

RATE, DURATION, HORIZON, J_HUB = 6.0, 15.0, 20.0, 1e6


def main(n_modes: int = 3) -> None:
    t = np.arange(0.0, HORIZON + 1e-9, 0.05)
    alpha = np.where(t < DURATION, RATE / DURATION * (1.0 - np.cos(2.0 * np.pi * t / DURATION)), 0.0)
    torque = ((J_HUB + 1.2 * 10.0**3 / 3.0) * alpha)[:, None]
    for fs in (True, False):
        plant = planar_chain([flexible_link(10.0, 14000.0, 1.2, n_modes=n_modes, foreshortening=fs)],
                             [joint(motor_inertia=J_HUB)]).nonlinear_plant(compile=False)  # fmt: skip
        start = time.perf_counter()
        try:
            ds = plant.simulate(t, torque, theta0_rad=[0.0], rtol=1e-8, atol=1e-10)
            d = np.asarray(ds["defl1"])
            every = int(round(2.0 / 0.05))
            print(
                f"foreshortening={fs}: tip deflection [m] at t = 0, 2, ..., {HORIZON:g} s:",
                np.array2string(d[::every], precision=4),
                f"max |.| {np.abs(d).max():.4g} m, "
                f"final rate {float(ds['velocity'][-1, 0]):.4f} rad/s ({time.perf_counter() - start:.1f} s)",
            )
        except IntegrationError as exc:
            print(
                f"foreshortening={fs}: the integration failed at t = {exc.time:.3g} s ({time.perf_counter() - start:.1f} s)"
            )


if __name__ == "__main__":
    main()
