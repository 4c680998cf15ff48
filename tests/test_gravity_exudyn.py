"""Cross-check of a gravity-loaded flexible two-link arm against Exudyn (issue 18, item 5; optional extra).

flexred: ``models/examples/gravity_arm.py`` (``planar_chain`` with gravity and foreshortening,
assumed modes), static equilibrium and linearization by ``link_statics.loaded_equilibrium``, slews
by ``link_prescribed.prescribed_joint_motion``. Exudyn: ``models/examples/gravity_arm_exudyn.py``
(geometrically exact ANCF cable elements, static Newton solve, tangent stiffness at the solution,
generalized-α for the slew). Nothing but the parameter values is shared.

The tolerance 1e-3 is issue 18's. Measured (docs/links.md): the straight configurations (hanging,
standing) agree to < 1e-6, the configurations with gravity across the link to ~2e-4: flexred's
link is second order in the deflection (1.4 % of its length here), Exudyn's is exact; the
difference scales with the square of the sag (benchmarks/gravity_exudyn.py).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip(
    "exudyn", reason="the Exudyn cross-check needs the crosscheck extra (pip install -e '.[crosscheck]')"
)

from flexred.models.examples.gravity_arm import gravity_arm_chain  # noqa: E402
from flexred.models.examples.gravity_arm_exudyn import exudyn_loaded_equilibrium, exudyn_prescribed_slew  # noqa: E402
from flexred.models.link_prescribed import prescribed_joint_motion, quintic_angle  # noqa: E402
from flexred.models.link_statics import loaded_equilibrium  # noqa: E402

# (q1, q2) [deg]: link 2 hanging, at -45°, horizontal, at +45°, standing
CONFIGURATIONS = [(-60.0, -30.0), (-60.0, 15.0), (30.0, -30.0), (30.0, 15.0), (60.0, 30.0)]
N_MODES, N_ELEMENTS = 8, 16


@pytest.mark.parametrize("angles_deg", CONFIGURATIONS)
def test_static_deflection_and_frequencies_agree_with_exudyn(angles_deg):
    angles = np.deg2rad(angles_deg)
    ours = loaded_equilibrium(gravity_arm_chain(n_modes=N_MODES), angles)
    theirs = exudyn_loaded_equilibrium(angles, N_ELEMENTS, count=3)
    np.testing.assert_allclose(theirs.frequencies, ours.frequencies(3), rtol=1e-3)
    # the sag: 1e-3 relative where gravity acts across the link; none (1e-9 m) where it acts along it
    np.testing.assert_allclose(theirs.deflection, ours.outputs["defl2"], rtol=1e-3, atol=1e-9)


def test_the_cross_check_sees_the_gravity_preload():
    """The test above can fail: without foreshortening (no geometric stiffness of the preload) the hanging and
    standing first frequencies are the same, and differ from Exudyn's by far more than 1e-3."""
    chain = gravity_arm_chain(n_modes=N_MODES, foreshortening=False)
    for angles_deg in (CONFIGURATIONS[0], CONFIGURATIONS[-1]):
        angles = np.deg2rad(angles_deg)
        plain = loaded_equilibrium(chain, angles).frequencies(1)
        theirs = exudyn_loaded_equilibrium(angles, N_ELEMENTS, count=1).frequencies
        assert abs(plain[0] / theirs[0] - 1) > 5e-3
    hanging = exudyn_loaded_equilibrium(np.deg2rad(CONFIGURATIONS[0]), N_ELEMENTS, count=1).frequencies[0]
    standing = exudyn_loaded_equilibrium(np.deg2rad(CONFIGURATIONS[-1]), N_ELEMENTS, count=1).frequencies[0]
    assert hanging / standing - 1 > 1e-2


def test_slew_tip_deflection_history_agrees_with_exudyn():
    """Both joints slewed from the horizontal sag (q = 0, 0) to (60°, -30°) in 0.5 s by a quintic, then held;
    link 2's tip deflection history over 1 s, RMS relative difference: measured 7.1e-3 (the tip swings to 7 %
    of the length, where the second-order link and Exudyn's exact one differ by ~(0.07)²; finer meshes, steps
    and tolerances do not lower it: benchmarks/gravity_exudyn.py). Issue 18 asks for a few percent."""
    start, stop, duration, t_end, dt = (0.0, 0.0), np.deg2rad([60.0, -30.0]), 0.5, 1.0, 2e-3
    chain = gravity_arm_chain(n_modes=4)
    grid = np.arange(0.0, t_end + dt / 2, dt)
    ours = prescribed_joint_motion(
        chain,
        lambda t: [quintic_angle(t, start[k], stop[k], duration) for k in range(2)],
        grid,
        e0=loaded_equilibrium(chain, start).deflection,
        rtol=1e-6,
        atol=1e-9,
    ).outputs["defl2"]

    def angles(t):
        tau = min(max(t / duration, 0.0), 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        return tuple(start[k] + (stop[k] - start[k]) * s for k in range(2))

    run = exudyn_prescribed_slew(angles, t_end, 8, step=dt)
    theirs = np.interp(grid, run.t, run.deflection)
    rms = np.sqrt(np.mean((theirs - ours) ** 2)) / np.sqrt(np.mean(ours**2))
    assert rms < 1e-2
    # the slew moves the tip well beyond its static sag (the check sees the dynamics)
    assert np.abs(ours).max() > 1.5 * abs(ours[0])
