"""Natural frequencies of the finite-element arm: flexred against Exudyn at a common mesh.

Prints, for N elements per link and three joint configurations, the lowest flexible natural
frequencies (rad/s) of :func:`flexred.models.examples.fe_arm.fe_arm` (floating frames, Hermite
beam elements, dense ``eigh`` of the assembled M(θ), K) and of
:func:`flexred.models.examples.fe_arm_exudyn.exudyn_natural_frequencies` (ANCF cables in absolute
coordinates, rigid bodies, constraints; Exudyn's ``ComputeODE2Eigenvalues``), and their largest
relative difference. Needs the ``crosscheck`` extra. Run: ``python benchmarks/fe_arm_crosscheck.py``.
"""

from __future__ import annotations

import sys

import numpy as np

from flexred.models.examples.fe_arm import fe_arm
from flexred.models.examples.fe_arm_exudyn import exudyn_natural_frequencies

CONFIGURATIONS = [(0.0, 0.0), (0.5, np.pi / 3), (-0.2, 2.0)]
COUNT = 6


def main() -> None:
    sizes = [int(x) for x in sys.argv[1:]] or [10, 20]
    for N in sizes:
        for theta in CONFIGURATIONS:
            ours = fe_arm(N).second_order(theta).natural_frequencies()[2 : 2 + COUNT]
            theirs = exudyn_natural_frequencies(theta, N, count=COUNT)
            rel = np.abs(theirs / ours - 1.0)
            print(f"N={N:3d} theta=({theta[0]:+.3f}, {theta[1]:+.3f}) flexred {np.array2string(ours, precision=4)}")
            print(f"{'':27s} exudyn  {np.array2string(theirs, precision=4)}  max rel diff {rel.max():.2e}")


if __name__ == "__main__":
    main()
