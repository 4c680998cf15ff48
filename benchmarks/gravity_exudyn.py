"""The tables of docs/links.md's Exudyn cross-check (issue 18, item 5): the gravity arm with the joints locked
at five configurations (static sag, lowest three frequencies about the loaded equilibrium, flexred vs Exudyn),
the scaling of the difference with the sag, and slews (tip deflection history, RMS relative difference).

    .venv/bin/python benchmarks/gravity_exudyn.py
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from flexred.models.examples.gravity_arm import GravityArmParameters, gravity_arm_chain
from flexred.models.examples.gravity_arm_exudyn import exudyn_loaded_equilibrium, exudyn_prescribed_slew
from flexred.models.link_prescribed import prescribed_joint_motion, quintic_angle
from flexred.models.link_statics import loaded_equilibrium

CONFIGURATIONS = [(-60.0, -30.0, "hanging"), (-60.0, 15.0, "-45°"), (30.0, -30.0, "horizontal"), (30.0, 15.0, "+45°"),
                  (60.0, 30.0, "standing")]  # fmt: skip


def _rel(a, b):
    return abs(a / b - 1) if b != 0 else float("nan")


def locked(n_modes: int, n_elements: int, parameters: GravityArmParameters | None = None) -> None:
    p = GravityArmParameters() if parameters is None else parameters
    chain = gravity_arm_chain(p, n_modes=n_modes)
    print(f"flexred {n_modes} modes, Exudyn {n_elements} ANCF elements, g = {p.g:.4g} m/s²")
    print(
        "| q1, q2 [deg] (link 2) | sag flexred [mm] | sag Exudyn [mm] | rel. diff | ω1, ω2, ω3 flexred [rad/s] "
        "| ω1, ω2, ω3 Exudyn [rad/s] | rel. diff ω1, ω2, ω3 |"
    )
    print("|---|---|---|---|---|---|---|")
    for q1, q2, label in CONFIGURATIONS:
        angles = np.deg2rad([q1, q2])
        ours = loaded_equilibrium(chain, angles)
        theirs = exudyn_loaded_equilibrium(angles, n_elements, p, count=3)
        w, v = ours.frequencies(3), theirs.frequencies
        d_ours, d_theirs = ours.outputs["defl2"], theirs.deflection
        d_rel = (
            f"{_rel(d_theirs, d_ours):.1e}"
            if abs(d_ours) > 1e-12
            else f"(both < {max(abs(d_ours), abs(d_theirs)) * 1e3:.0e} mm)"
        )
        print(
            f"| {q1:.0f}, {q2:.0f} ({label}) | {d_ours * 1e3:.4f} | {d_theirs * 1e3:.4f} | {d_rel} | "
            f"{', '.join(f'{x:.4f}' for x in w)} | {', '.join(f'{x:.4f}' for x in v)} | "
            f"{', '.join(f'{_rel(a, b):.1e}' for a, b in zip(v, w))} |"
        )


def slew(q_start, q_stop, duration: float, t_end: float, n_modes: int, n_elements: int, dt: float,
         gravity: bool = True, rtol: float = 1e-6) -> None:  # fmt: skip
    start, stop = np.deg2rad(q_start), np.deg2rad(q_stop)
    chain = gravity_arm_chain(n_modes=n_modes, gravity=gravity)
    grid = np.arange(0.0, t_end + dt / 2, dt)
    tic = time.perf_counter()
    e0 = loaded_equilibrium(chain, start).deflection
    ours = prescribed_joint_motion(chain, lambda t: [quintic_angle(t, start[k], stop[k], duration) for k in range(2)],
                                   grid, e0=e0, rtol=rtol, atol=rtol * 1e-3).outputs["defl2"]  # fmt: skip
    t_ours = time.perf_counter() - tic

    def angles(t):
        tau = min(max(t / duration, 0.0), 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        return tuple(start[k] + (stop[k] - start[k]) * s for k in range(2))

    tic = time.perf_counter()
    run = exudyn_prescribed_slew(angles, t_end, n_elements, step=dt, gravity=gravity)
    t_theirs = time.perf_counter() - tic
    theirs = np.interp(grid, run.t, run.deflection)
    rms = np.sqrt(np.mean((theirs - ours) ** 2)) / np.sqrt(np.mean(ours**2))
    print(
        f"| {q_start} → {q_stop} in {duration} s, {t_end} s{'' if gravity else ', no gravity'} | {n_modes} / {n_elements} "
        f"| {dt * 1e3:g} | {np.abs(ours).max() * 1e3:.2f} | {np.abs(theirs).max() * 1e3:.2f} | {rms:.1e} "
        f"| {t_ours:.1f} / {t_theirs:.1f} |"
    )


if __name__ == "__main__":
    locked(8, 16)
    print()
    locked(10, 64)
    print()
    print("the difference against the sag (horizontal link, g scaled):")
    for factor in (1.0, 0.5, 0.25):
        p = dataclasses.replace(GravityArmParameters(), g=9.81 * factor)
        chain = gravity_arm_chain(p, n_modes=10)
        ours = loaded_equilibrium(chain, np.deg2rad([30.0, -30.0]))
        theirs = exudyn_loaded_equilibrium(np.deg2rad([30.0, -30.0]), 64, p, count=1)
        sag = ours.outputs["defl2"] / p.L2
        print(
            f"  g = {p.g:.4g}: sag/L = {sag:.2e}, rel. diff sag {_rel(theirs.deflection, ours.outputs['defl2']):.2e}, "
            f"ω1 {_rel(theirs.frequencies[0], ours.frequencies(1)[0]):.2e}, (sag/L)² = {sag**2:.2e}"
        )
    print()
    print(
        "| slew (q1, q2) [deg] | modes / elements | step [ms] | max \\|defl2\\| flexred [mm] | Exudyn [mm] | RMS rel. diff "
        "| time flexred / Exudyn [s] |"
    )
    print("|---|---|---|---|---|---|---|")
    slew((0.0, 0.0), (60.0, -30.0), 0.5, 1.0, 4, 8, 2e-3)  # the test's
    slew((0.0, 0.0), (60.0, -30.0), 0.5, 1.0, 5, 16, 1e-3, rtol=1e-7)  # finer
    slew((0.0, 0.0), (60.0, -30.0), 1.0, 2.0, 5, 16, 1e-3)  # slower: a quarter of the inertial load
    slew((0.0, 0.0), (90.0, -45.0), 1.0, 2.0, 5, 16, 1e-3)
    slew((0.0, 0.0), (90.0, -45.0), 1.0, 2.0, 5, 16, 1e-3, gravity=False)
