"""Slews of the nonlinear plant against linear models (issue 11 item 2), and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.models.nonlinear import nonlinear_plant
from flexred.models.nonlinear_slews import plot_slew_validity, quintic, rigid_slew_torques, slew_validity


@pytest.fixture(scope="module")
def plant():
    return nonlinear_plant()


def test_quintic_is_a_smooth_rest_to_rest_profile():
    s, ds, dds = quintic(np.array([0.0, 0.5, 1.0]))
    assert s.tolist() == [0.0, 0.5, 1.0]
    assert ds[[0, 2]].tolist() == [0.0, 0.0] and dds[[0, 2]].tolist() == [0.0, 0.0]
    assert ds[1] == pytest.approx(1.875)


def test_rigid_torques_move_the_rigid_arm_along_the_trajectory(plant):
    """Slow slew: the plant's joint ends where the rigid trajectory does (deflections are tiny)."""
    start, stop = np.radians([0.0, 60.0, 30.0]), np.radians([0.0, 60.0, 60.0])
    t = np.linspace(0.0, 40.0, 101)
    U = rigid_slew_torques(plant, 0.5 * (t[1:] + t[:-1]), start, stop, 40.0)
    assert np.abs(U[:, 0]).max() == 0.0  # in-plane motion needs no torque on joint 1
    ds = plant.simulate(t, U, start, rtol=1e-7, atol=1e-9)
    assert ds.theta3.values[-1] == pytest.approx(stop[2], abs=2e-3)
    assert abs(ds.theta2.values[-1] - start[1]) < 2e-3


def test_slow_slew_local_models_beat_the_frozen_model(plant, tmp_path):
    v = slew_validity(plant, durations=(40.0, 10.0), settle=2.0, dt=0.2, rtol=1e-7, atol=1e-9)
    err = v.errors
    assert err.dims == ("duration", "model") and list(err.model.values) == ["frozen", "local"]
    slow, fast = err.sel(duration=40.0), err.sel(duration=10.0)
    # slow: the plant is nearly linear about the rigid path, but not about the start configuration
    assert float(slow.sel(model="local")) < 0.01
    assert float(slow.sel(model="frozen")) > 3 * float(slow.sel(model="local"))
    # faster slews are worse for the local models (velocity terms and large deflections)
    assert float(fast.sel(model="local")) > float(slow.sel(model="local"))
    assert "| 40 |" in v.table()
    plot_slew_validity(v, tmp_path / "slews.png")
    assert (tmp_path / "slews.png").stat().st_size > 0


def test_extra_scheduled_model_equal_to_local_gives_the_same_error(plant):
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    coupled = codegen.load("coupled", "casadi", compile=False)
    c = np.zeros(7)
    c[coupled.coordinates.index("vbar_y3")] = 1.0

    def same_as_local(theta):
        M, K = coupled.M_K(theta, DEFAULT_NORMALIZED)
        return M, K, np.array(coupled.B), c

    v = slew_validity(plant, durations=(10.0,), settle=0.0, dt=0.2, extra_models={"copy": same_as_local},
                      rtol=1e-7, atol=1e-9)  # fmt: skip
    e = v.errors.sel(duration=10.0)
    assert float(e.sel(model="copy")) == pytest.approx(float(e.sel(model="local")), rel=1e-12)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(stop_deg=200.0), FlexredValueError, "outside the model's angle box"),
        (dict(start_deg=-10.0), FlexredValueError, "outside"),
        (dict(base_deg=(0.0, 190.0, 30.0)), FlexredValueError, "theta2"),
        (dict(dt=0.0), FlexredValueError, "dt"),
        (dict(dt=-0.1), FlexredValueError, "dt"),
        (dict(dt=float("nan")), FlexredValueError, "dt"),
        (dict(durations=(0.0,)), FlexredValueError, "durations"),
        (dict(joint="theta4"), FlexredValueError, "joint"),
        (dict(output="v_y3"), FlexredValueError, "output"),
        (dict(dt="0.1"), FlexredTypeError, "dt"),
    ],
)
def test_bad_slews_are_rejected(plant, kwargs, error, match):
    with pytest.raises(error, match=match):
        slew_validity(plant, **kwargs)


def test_parametric_adapter_maps_inputs_angles_and_output(plant):
    """With a stand-in for a ParametricROM (the radial model itself, unreduced)."""
    from types import SimpleNamespace

    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.models.nonlinear_slews import scheduled_from_parametric

    radial = codegen.load("radial", "casadi", compile=False)

    def matrices(theta):
        assert theta.shape == (1, 1)  # only θ3, the box's angle
        M, K = radial.M_K(np.r_[0.0, 0.0, theta[0, 0]], DEFAULT_NORMALIZED)
        return SimpleNamespace(M=M[None], K=K[None], B=np.array(radial.B)[None], C=np.eye(4)[None])

    rom = SimpleNamespace(matrices=matrices, inputs=radial.inputs, outputs=radial.coordinates,
                          box=SimpleNamespace(names=("theta3",)))  # fmt: skip
    f = scheduled_from_parametric(rom, plant, "vbar_y3")
    M, K, B, c = f(np.radians([0.0, 60.0, 45.0]))
    assert B.shape == (4, 3) and np.all(B[:, 0] == 0.0) and np.array_equal(B[:, 1:], radial.B)
    assert c.tolist() == [0.0, 0.0, 0.0, 1.0]
    v = slew_validity(plant, durations=(10.0,), settle=0.0, dt=0.2, extra_models={"radial": f}, rtol=1e-7, atol=1e-9)
    e = v.errors.sel(duration=10.0)
    # in-plane slew: the radial model is the coupled model's in-plane part, so it matches "local"
    assert float(e.sel(model="radial")) == pytest.approx(float(e.sel(model="local")), rel=1e-9)
    with pytest.raises(FlexredValueError, match="output"):
        scheduled_from_parametric(rom, plant, "tip")
