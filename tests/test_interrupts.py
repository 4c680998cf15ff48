"""A SIGINT during a casadi call is an interrupt, never a failed solve (issue 14, item 2.4).

casadi checks for Python signals inside its solvers and turns the ``KeyboardInterrupt`` of
Python's SIGINT handler into its own failure (``rhs failed: KeyboardInterrupt ...
CV_RHSFUNC_FAIL``): the plant then reported a failed integration (``IntegrationError``) and
``flexred closedloop`` exited 1. Every casadi solver call goes through
:func:`flexred.models.solver_calls.solver_call`, which delivers the signal after the call.
Tested with a real signal (``os.kill`` from a timer thread, or to a child process).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import casadi
import numpy as np
import pytest

from flexred.models.solver_calls import captured_stderr, interruptible, solver_call
from _child_signals import terminal_sigint

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


@pytest.fixture(autouse=True)
def python_sigint_handler():
    """Python's own SIGINT handler during each test, as in a terminal. A suite started as a
    background job has SIGINT ignored; the in-process tests would then wait for a signal that
    never arrives."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _slow_integrator():
    """A CVODES integration that takes seconds: a stiff oscillator over a long horizon, tight tolerances."""
    x = casadi.SX.sym("x", 2)
    ode = casadi.vertcat(x[1], -1e4 * x[0])
    return casadi.integrator(
        "slow",
        "cvodes",
        {"x": x, "ode": ode},
        0.0,
        1e5,
        {
            "abstol": 1e-14,
            "reltol": 1e-12,
            "max_num_steps": 10**9,
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
        },
    )


def _interrupt_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_an_interrupt_inside_a_casadi_integrator_is_a_keyboard_interrupt():
    F = _slow_integrator()
    timer = _interrupt_after(0.5)
    start = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            with solver_call():
                F(x0=[1.0, 0.0])
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 5.0  # casadi stopped at the interrupt, not at the end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is restored


def test_without_the_helper_casadi_swallows_the_interrupt():
    """The defect itself: casadi turns the interrupt into a RuntimeError (what the plant reported
    as a failed integration). If casadi ever stops doing this, the helper is still harmless."""
    F = _slow_integrator()
    timer = _interrupt_after(0.5)
    try:
        with pytest.raises(RuntimeError, match=r"CV_\w+_FAIL"), captured_stderr() as captured:
            F(x0=[1.0, 0.0])
    finally:
        timer.cancel()
    assert "failed: KeyboardInterrupt" in captured.text  # "rhs failed: KeyboardInterrupt"


@pytest.mark.slow
def test_the_plant_raises_keyboard_interrupt_not_integration_error():
    from flexred.models.nonlinear import nonlinear_plant

    plant = nonlinear_plant()  # the default right-hand side (compiled where a C compiler exists)
    x0 = plant.rest_state(np.radians([0.0, 60.0, 60.0]))
    x0[plant.coordinates.index("vbar_y3")] = 0.01  # a ringing tip: CVODES has work to do
    settings = dict(x0=x0, rtol=1e-12, atol=1e-14, max_steps=10**9)
    probe = np.linspace(0.0, 10.0, 101)  # the same number of samples: the same integrator
    plant.simulate(probe, np.zeros(3), **settings)  # builds the integrator
    start = time.perf_counter()
    plant.simulate(probe, np.zeros(3), **settings)  # this machine's speed, the integrator built
    seconds_per_unit = (time.perf_counter() - start) / probe[-1]
    # a horizon of at least 4 s of CVODES work on this machine (CVODES work grows with the horizon),
    # so that the signal 0.5 s in arrives inside the integration whatever the machine's speed
    horizon = max(100.0, 4.0 / seconds_per_unit)
    t = np.linspace(0.0, horizon, 101)
    timer = _interrupt_after(0.5)
    start = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            plant.simulate(t, np.zeros(3), **settings)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 2.5  # stopped, not finished step by step after a "failure"


def test_calls_without_a_signal_pass_results_and_errors_through():
    x = casadi.SX.sym("x")
    G = casadi.integrator("G", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0, {"abstol": 1e-12, "reltol": 1e-10})
    with solver_call():
        assert float(G(x0=1.0)["xf"]) == pytest.approx(np.exp(-1.0), rel=1e-8)  # tolerances 1e-10
    with pytest.raises(RuntimeError, match="CV_TOO_MUCH_WORK"):
        with solver_call() as captured:
            casadi.integrator("H", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0, {"max_num_steps": 1})(x0=1.0)
    assert "mxstep" in captured.text  # what CVODES printed was captured, not shown


def test_an_interrupt_inside_the_mpc_qp_is_a_keyboard_interrupt_not_a_failed_qp():
    """The MPC's QP call goes through the helper: a QP solver that, like casadi, turns the
    interrupt into a RuntimeError no longer makes the MPC report a failed QP."""
    from flexred.reduction.control.design import LQGWeights
    from flexred.reduction.control.mpc import MPC

    def qp_like_casadi(**kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            raise RuntimeError("Error in Function::call for 'mpc_qp': KeyboardInterrupt") from None
        return {"x": np.zeros(1)}

    eye = np.eye(1)
    mpc = MPC(eye, eye, eye, 0 * eye, eye, 0 * eye, 0.1, 1, 1.0, "osqp", LQGWeights(), ("y",), ("u",), qp_like_casadi)
    with pytest.raises(KeyboardInterrupt):
        mpc.control(np.ones(1))


def test_a_signal_is_delivered_to_the_previous_handler_after_the_call():
    received = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        F = _slow_integrator()
        timer = _interrupt_after(0.3)
        try:
            with pytest.raises(KeyboardInterrupt):  # the call was stopped: it has no result
                with interruptible():
                    F(x0=[1.0, 0.0])
        finally:
            timer.cancel()
        assert received == [signal.SIGINT]
    finally:
        signal.signal(signal.SIGINT, previous)


def test_nothing_printed_to_stderr_by_a_failing_integration(capfd):
    from flexred.errors import IntegrationError
    from flexred.models.nonlinear import nonlinear_plant

    plant = nonlinear_plant()
    with pytest.raises(IntegrationError, match="step budget of 20 steps"):
        plant.simulate(
            np.linspace(0.0, 10.0, 3), np.array([0.0, 0.1, 0.1]), np.radians([0.0, 60.0, 60.0]), max_steps=20
        )
    assert capfd.readouterr().err == ""


_DRIVER = textwrap.dedent(
    """
    import runpy, sys
    import flexred.reduction.control.slew as slew
    original = slew.solver_call
    calls = [0]
    def counted():
        calls[0] += 1
        if calls[0] == 40:  # the slew's 40th sample: its integrator is built and stepping
            print("slew running", flush=True)
        return original()
    slew.solver_call = counted
    sys.argv = ["flexred", *sys.argv[1:]]
    runpy.run_module("flexred", run_name="__main__", alter_sys=True)
    """
)


@pytest.mark.slow
def test_sigint_during_the_closedloop_slew_exits_130_and_writes_nothing_half(tmp_path):
    """``flexred closedloop`` in a real process (the CLI's own ``python -m flexred``, with one
    line printed at the slew's 40th of 1,600 samples), SIGINT half a second later: inside the slew
    on any machine (the 1,560 samples left take 14 s here; before, the signal was sent two seconds
    after the slew's start, which on a fast enough machine may already be past it)."""
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    command = [
        sys.executable,
        "-c",
        _DRIVER,
        "closedloop",
        "--angle",
        "theta3=30:120:2",
        "--servo",
        "1,3",
        "--slew-duration",
        "400",
        "--dt",
        "0.25",
        "--json",
        str(out / "cl.json"),
    ]
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
        preexec_fn=terminal_sigint,
    )
    try:
        line = proc.stdout.readline()
        assert line.strip() == "slew running", (line, proc.stderr.read() if proc.poll() is not None else "")
        time.sleep(0.5)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        sent = time.perf_counter()
        stdout, stderr = proc.communicate(timeout=60)
        elapsed = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (proc.returncode, stderr, stdout, elapsed)
    assert "flexred closedloop: interrupted" in stderr, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr and "CV_" not in stderr, stderr
    assert elapsed < 10.0
    left = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert "cl.json" not in left and "cl.png" not in left, left  # the summary and figure come after the slew
    assert not [n for n in left if "tmp" in n], left  # no temporary file left
    if "cl.nc" in left:  # written before the slew (issue 14 item 2.8 decides whether it stays): complete
        import xarray as xr

        with xr.open_dataset(out / "cl.nc") as ds:
            assert ds.attrs.get("written_by") == "flexred closedloop"
