"""The tables of docs/links.md: assumed modes against the finite-element arm (joints free, through
ArmModel.from_energies), the rotating cantilever and the gravity-loaded link against the FE reference
with geometric stiffness, and the time to build the energies and the arm.

    .venv/bin/python benchmarks/links_tables.py
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg

from flexred.models.examples.fe_arm import FEArmParameters, fe_arm
from flexred.models.examples.loaded_beam_fe import loaded_cantilever_frequencies
from flexred.models.links import flexible_link, joint, locked_linearization, planar_chain


def flexible(M, K, skip, count=3):
    w2 = scipy.linalg.eigh(np.asarray(K), np.asarray(M), eigvals_only=True)
    return np.sqrt(w2[skip : skip + count])


def convergence():
    p = FEArmParameters()
    theta = [0.0, 0.5]
    mats = fe_arm(40, p).matrices(theta)
    ref = flexible(mats["M"].toarray(), mats["K"].toarray(), 2)
    print("| per link | ω1 [rad/s] | ω2 | ω3 | rel. error ω1, ω2, ω3 | energies + ArmModel [s] |")
    print("|---|---|---|---|---|---|")
    for label, count in [("modes", n) for n in (1, 2, 3, 4, 5, 6, 8)] + [("elements", n) for n in (1, 2, 4)]:
        start = time.perf_counter()
        links = [
            flexible_link(p.L1, p.EI1, p.rhoA1, tip_mass=p.m_joint, **{f"n_{label}": count}),
            flexible_link(p.L2, p.EI2, p.rhoA2, tip_mass=p.m_payload, tip_inertia=p.J_payload, **{f"n_{label}": count}),
        ]
        arm = planar_chain(links, [joint(motor_inertia=p.J1), joint(motor_inertia=p.J2)]).arm_model()
        model = arm.second_order(theta_rad=theta)
        elapsed = time.perf_counter() - start
        w = flexible(model.M, model.K, 2)
        err = np.full(3, np.nan)
        err[: w.size] = np.abs(w / ref[: w.size] - 1)
        cells = " | ".join(f"{v:.4f}" for v in w) + " | —" * (3 - w.size)
        print(f"| {count} {label} | {cells} | {', '.join(f'{e:.1e}' for e in err)} | {elapsed:.1f} |")
    print(f"| FE arm, 40 elements | {' | '.join(f'{v:.4f}' for v in ref)} | (reference) | |")


def southwell():
    chain = planar_chain([flexible_link(1.0, 1.0, 1.0, n_modes=7, EI_out=1.0)])
    print("| λ | plane | 7 modes ω1, ω2, ω3 | FE (40 elements) | max rel. error |")
    print("|---|---|---|---|---|")
    for rate in (0.0, 1.0, 4.0, 10.0):
        lin = locked_linearization(chain, [0.0], [rate])
        for prefix, in_plane in (("e", True), ("v", False)):
            idx = np.ix_(*[[i for i, c in enumerate(lin.coordinates) if c.startswith(prefix)]] * 2)
            w = np.sqrt(scipy.linalg.eigh(lin.K[idx], lin.M[idx], eigvals_only=True)[:3])
            ref = loaded_cantilever_frequencies(
                1.0, 1.0, 1.0, n_elements=40, load="centrifugal", rate=rate, in_plane=in_plane
            )
            print(
                f"| {rate:g} | {'in' if in_plane else 'out of'} | {', '.join(f'{v:.4f}' for v in w)} | "
                f"{', '.join(f'{v:.4f}' for v in ref)} | {np.abs(w / ref - 1).max():.1e} |"
            )


def gravity():
    print("| link | 6 modes ω1, ω2, ω3 [rad/s] | FE (40 elements) | max rel. error |")
    print("|---|---|---|---|")
    for label, angle, g in (
        ("no gravity", -np.pi / 2, 0.0),
        ("hanging", -np.pi / 2, 9.81),
        ("standing", np.pi / 2, 9.81),
    ):
        chain = planar_chain([flexible_link(1.0, 5.0, 1.0, tip_mass=0.2, n_modes=6)], gravity=(0.0, -g))
        w = locked_linearization(chain, [angle]).frequencies(3)
        ref = loaded_cantilever_frequencies(
            1.0, 5.0, 1.0, n_elements=40, load="gravity", g=g, tip_mass=0.2, hanging=label != "standing"
        )
        print(
            f"| {label} | {', '.join(f'{v:.4f}' for v in w)} | {', '.join(f'{v:.4f}' for v in ref)} | {np.abs(w / ref - 1).max():.1e} |"
        )


if __name__ == "__main__":
    convergence()
    print()
    southwell()
    print()
    gravity()
