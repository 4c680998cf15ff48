"""The loaded static equilibrium of a chain's links (link_statics) and prescribed joint motions (link_prescribed)."""

from __future__ import annotations

import doctest
import importlib

import numpy as np
import pytest

from flexred.errors import FlexredValueError
from flexred.models.link_prescribed import prescribed_joint_motion, quintic_angle
from flexred.models.link_statics import loaded_equilibrium
from flexred.models.links import flexible_link, locked_linearization, planar_chain

G = 9.81


def _link(n_modes=4, gravity=(0.0, -G)):
    return planar_chain([flexible_link(1.0, 60.0, 0.4, tip_mass=0.1, n_modes=n_modes)], gravity=gravity)


def test_horizontal_sag_is_the_cantilever_formula():
    """Gravity across a horizontal cantilever: w(L) = q L⁴/(8 EI) + P L³/(3 EI) (Euler–Bernoulli, exact for the
    polynomial modes, which contain the quartic), and the gradient vanishes at the solution."""
    eq = loaded_equilibrium(_link(), [0.0])
    expected = -(0.4 * G / (8 * 60.0) + 0.1 * G / (3 * 60.0))
    assert eq.outputs["defl1"] == pytest.approx(expected, rel=1e-12)
    assert eq.iterations <= 3  # U is quadratic in e: one Newton step, one to confirm


def test_straight_equilibrium_is_locked_linearization():
    """Hanging, the equilibrium is straight and the linearization is locked_linearization's (two code paths)."""
    chain = _link()
    eq = loaded_equilibrium(chain, [-np.pi / 2])
    assert np.abs(eq.deflection).max() < 1e-14
    np.testing.assert_allclose(eq.frequencies(), locked_linearization(chain, [-np.pi / 2]).frequencies(), rtol=1e-12)


def test_bad_angles_and_a_failed_newton_are_refused():
    chain = _link()
    with pytest.raises(FlexredValueError, match="1 joint angles"):
        loaded_equilibrium(chain, [0.0, 0.1])
    with pytest.raises(FlexredValueError, match=r"angles_rad=\[0.3\].*did not converge"):
        loaded_equilibrium(chain, [0.3], max_iterations=1)


def test_held_joints_stay_in_the_loaded_equilibrium():
    """A 'motion' that holds the joint, started from the static sag, stays there (the two functions agree)."""
    chain = _link(n_modes=3)
    eq = loaded_equilibrium(chain, [0.4])
    run = prescribed_joint_motion(chain, lambda t: [quintic_angle(t, 0.4, 0.4, 1.0)], np.linspace(0.0, 0.5, 6),
                                  e0=eq.deflection)  # fmt: skip
    np.testing.assert_allclose(run.e, np.tile(eq.deflection, (6, 1)), atol=1e-10 * np.abs(eq.deflection).max())


def test_prescribed_motion_refuses_bad_input():
    chain = _link(n_modes=2, gravity=None)
    with pytest.raises(FlexredValueError, match="increasing"):
        prescribed_joint_motion(chain, lambda t: [t], [0.0, 0.0])
    with pytest.raises(FlexredValueError, match="1 angles"):
        prescribed_joint_motion(chain, lambda t: [t, t], [0.0, 1.0])
    with pytest.raises(FlexredValueError, match="e0 and e_dot0 need 2 values"):
        prescribed_joint_motion(chain, lambda t: [t], [0.0, 1.0], e0=[0.0])


@pytest.mark.parametrize("module", ["flexred.models.link_statics", "flexred.models.link_prescribed",
                                    "flexred.models.examples.gravity_arm"])  # fmt: skip
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


def test_the_exudyn_model_says_what_is_missing(monkeypatch):
    """Without exudyn the cross-check model names the extra to install (the import is lazy)."""
    import sys

    from flexred.models.examples import gravity_arm_exudyn

    monkeypatch.setitem(sys.modules, "exudyn", None)
    with pytest.raises(ImportError, match=r"crosscheck"):
        gravity_arm_exudyn.exudyn_loaded_equilibrium((0.0, 0.0), 2)
