"""The convergence tables of docs/urdf.md, *Spatial links*: a URDF link bending in two planes and twisting.

The references are those of tests/test_urdf_spatial.py (imported from there): the Euler-Bernoulli
cantilever, a Hermite finite-element cantilever with a tip body, the clamped-free shaft (with a tip
inertia: the root of β tan β = ρI_p L / J), and a model of 3D frame elements of the two-joint
spatial arm (shoulder about z, elbow about y, the flexible forearm, a hand on a locked wrist).

    .venv/bin/python benchmarks/spatial_links_tables.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import test_urdf_spatial as ref  # noqa: E402

from flexred.models.links import flexible_link  # noqa: E402
from flexred.models.urdf import urdf_energies  # noqa: E402


def locked_errors(n_modes: int, tip: bool):
    kw = dict(tip_mass=ref.TIP_MASS, tip_inertia=ref.TIP_INERTIA, tip_polar_inertia=ref.TIP_POLAR) if tip else {}
    link = flexible_link(ref.L, ref.EI, ref.RHO, n_modes=n_modes, EI_out=ref.EI_OUT, GJ=ref.GJ,
                         polar_inertia_per_length=ref.IP, **kw)  # fmt: skip
    lin = ref.locked_link(link, ref.L)
    scale = np.sqrt(ref.GJ / (ref.IP * ref.L**2))
    if tip:
        bend = ref.hermite_cantilever(
            ref.L, ref.EI_OUT, ref.RHO, 60, tip_mass=ref.TIP_MASS, tip_inertia=ref.TIP_INERTIA
        )
        ratio = ref.IP * ref.L / ref.TIP_POLAR
        beta = [
            brentq(lambda b: b * np.tan(b) - ratio, k * np.pi + 1e-9, k * np.pi + np.pi / 2 - 1e-9) for k in range(3)
        ]
    else:
        bend = ref.cantilever_roots() ** 2 * np.sqrt(ref.EI_OUT / (ref.RHO * ref.L**4))
        beta = (2 * np.arange(1, 4) - 1) * np.pi / 2
    k = min(3, n_modes)
    e_v = ref.block_frequencies(lin, "v")[:k] / bend[:k] - 1
    e_t = ref.block_frequencies(lin, "t")[:k] / (np.asarray(beta[:k]) * scale) - 1
    return e_v, e_t


def fmt(errors):
    return " / ".join(f"{e:.1e}" for e in errors) + " / —" * (3 - len(errors))


def locked_table():
    print("| n_modes | bending (either plane) ω1/ω2/ω3 | torsion | bending, tip body | torsion, tip inertia |")
    print("|---|---|---|---|---|")
    for n in range(2, 9):
        (bv, bt), (tv, tt) = locked_errors(n, False), locked_errors(n, True)
        print(f"| {n} | {fmt(bv)} | {fmt(bt)} | {fmt(tv)} | {fmt(tt)} |")


def arm_table():
    refs = {angles: ref.frame_model_frequencies(*angles, n_elements=48)[2:7] for angles in ((0.3, 0.0), (0.3, 0.8))}
    for angles, w in refs.items():
        w24 = ref.frame_model_frequencies(*angles)[2:7]
        print(
            f"frame model at {angles}: {np.round(w, 4).tolist()} rad/s; 24 vs 48 elements {np.abs(w24 / w - 1).max():.1e}"
        )
    print("| n_modes per field | coordinates | max rel. error, 5 lowest, elbow 0 | elbow 0.8 rad |")
    print("|---|---|---|---|")
    for n in (2, 3, 4, 6, 8):
        link = flexible_link(ref.FA_LENGTH, ref.EI, ref.RHO, n_modes=n, EI_out=ref.EI_OUT, GJ=ref.GJ,
                             polar_inertia_per_length=ref.IP, tip_mass=ref.FA_TIP_MASS, tip_inertia=ref.FA_TIP_INERTIA,
                             tip_polar_inertia=ref.FA_TIP_POLAR)  # fmt: skip
        E = urdf_energies(ref.spatial_arm_urdf(), flexible={"fore": link}, joints=["shoulder", "elbow"],
                          locked={"wrist": ref.HAND_ANGLE})  # fmt: skip
        errors = []
        for angles, w_ref in refs.items():
            lin = ref.free_linearization(E, angles)
            w = np.sqrt(np.abs(np.sort(ref.sl.eigh(lin.K, lin.M, eigvals_only=True))))[2:7]
            errors.append(np.abs(w / w_ref - 1).max())
        print(f"| {n} | {len(E.coordinates)} | {errors[0]:.1e} | {errors[1]:.1e} |")


if __name__ == "__main__":
    locked_table()
    arm_table()
