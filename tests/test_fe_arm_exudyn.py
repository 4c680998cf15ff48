"""Cross-check of the finite-element arm against Exudyn (independent multibody code, optional extra).

Exudyn builds the same arm from ANCF cable elements in absolute coordinates, rigid bodies and
constraints (models/examples/fe_arm_exudyn.py); at a common mesh the lowest flexible natural
frequencies must agree. Issue 9 asks for 1e-3 relative; the two discretizations span the same
bending space, so the remaining difference is the finite axial stiffness of the ANCF links
(~ 1 / axial_ratio = 1e-8 relative, measured ~5e-7) and rounding: we assert 1e-5.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("exudyn")

from flexred.models.examples.fe_arm import fe_arm  # noqa: E402
from flexred.models.examples.fe_arm_exudyn import exudyn_natural_frequencies  # noqa: E402

CONFIGURATIONS = [(0.0, 0.0), (0.5, np.pi / 3), (-0.2, 2.0)]


@pytest.mark.parametrize("theta", CONFIGURATIONS)
def test_natural_frequencies_agree_with_exudyn(theta):
    N = 10
    ours = fe_arm(N).second_order(theta).natural_frequencies()[2:10]
    theirs = exudyn_natural_frequencies(theta, N, count=8)
    np.testing.assert_allclose(theirs, ours, rtol=1e-5)


def test_the_cross_check_sees_the_joint_angle():
    """The frequencies change with theta2 by far more than the tolerance (the test can fail)."""
    a = exudyn_natural_frequencies((0.0, 0.0), 6, count=4)
    b = fe_arm(6).second_order((0.0, 2.0)).natural_frequencies()[2:6]
    assert np.abs(a / b - 1).max() > 1e-2
