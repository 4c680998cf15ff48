"""One solver-call session across the samples of a controller in the loop (issue 16, item 4).

:class:`flexred.models.solver_calls.SolverSession` sets up the standard-error capture once and
makes each of its calls behave as a :func:`~flexred.models.solver_calls.solver_call` block: an
interrupt during a call is a ``KeyboardInterrupt`` delivered after it, what the call printed is
captured, and between the calls the caller's handlers and standard error are in place.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import casadi
import numpy as np
import pytest

from flexred.models import solver_calls
from flexred.models.solver_calls import SolverSession

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


@pytest.fixture(autouse=True)
def python_sigint_handler():
    """Python's own SIGINT handler during each test (a background job may have SIGINT ignored)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="module")
def spring():
    """A rotor on a torsion spring (T = J θ̇²/2, U = k θ²/2; casadi SX, built in well under a second):
    the session does not depend on the right-hand side."""
    import sympy as sp

    from flexred.models.nonlinear import nonlinear_plant_from_energies

    th, thd, J, k, tau = sp.symbols("th th_dot J k tau", real=True)
    return nonlinear_plant_from_energies(J * thd**2 / 2, k * th**2 / 2, (th,), (thd,), (J, k), [2.0, 3.0], (tau,),
                                         (tau,), angles=("th",), compile=False)  # fmt: skip


def _slow_integrator():
    """Seconds of CVODES work: a stiff oscillator over a long horizon at tight tolerances."""
    x = casadi.SX.sym("x", 2)
    options = {"abstol": 1e-14, "reltol": 1e-12, "max_num_steps": 10**9, "linear_multistep_method": "adams",
               "nonlinear_solver_iteration": "functional"}  # fmt: skip
    return casadi.integrator("slow", "cvodes", {"x": x, "ode": casadi.vertcat(x[1], -1e4 * x[0])}, 0.0, 1e5, options)


def _interrupt_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_an_interrupt_inside_a_session_call_is_a_keyboard_interrupt():
    F = _slow_integrator()
    with SolverSession() as session:
        timer = _interrupt_after(0.5)
        start = time.perf_counter()
        try:
            with pytest.raises(KeyboardInterrupt):
                session.call(F, x0=[1.0, 0.0])
        finally:
            timer.cancel()
        assert time.perf_counter() - start < 5.0  # casadi stopped at the interrupt
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored after the call


def test_a_signal_in_a_session_call_goes_to_the_previous_handler_after_it():
    received = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        with SolverSession() as session:
            timer = _interrupt_after(0.3)
            try:
                with pytest.raises(KeyboardInterrupt):  # stopped: the call has no result
                    session.call(_slow_integrator(), x0=[1.0, 0.0])
            finally:
                timer.cancel()
        assert received == [signal.SIGINT]
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_session_captures_each_call_and_leaves_the_caller_alone_between_calls(capfd):
    x = casadi.SX.sym("x")
    G = casadi.integrator("G", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0, {"abstol": 1e-12, "reltol": 1e-10})
    H = casadi.integrator("H", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0, {"max_num_steps": 1})
    with SolverSession() as session:
        with pytest.raises(RuntimeError, match="CV_TOO_MUCH_WORK"):
            session.call(H, x0=1.0)
        assert "mxstep" in session.text  # what CVODES printed was captured
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the caller's, between calls
        os.write(2, b"between the calls\n")  # the caller's standard error, not the capture
        assert float(session.call(G, x0=1.0)["xf"]) == pytest.approx(np.exp(-1.0), rel=1e-8)
        assert session.text == ""  # emptied: the next call's text only
    assert capfd.readouterr().err == "between the calls\n"


def test_the_controller_loop_sets_the_capture_up_once_not_per_sample(monkeypatch, spring):
    """Before, every sample duplicated file descriptor 2 (one solver_call block per sample)."""
    t = np.linspace(0.0, 2.0, 21)
    start = np.array([0.1, 0.0])
    spring.simulate(t[:3], lambda tk, x: np.zeros(1), x0=start)  # the integrator built, xarray imported
    duplicated = []
    real_dup = os.dup
    monkeypatch.setattr(solver_calls.os, "dup", lambda fd: duplicated.append(fd) or real_dup(fd))
    spring.simulate(t, lambda tk, x: np.full(1, 0.01), x0=start)
    assert duplicated == [2]


def test_the_controller_loop_equals_the_plant_stepped_sample_by_sample(spring):
    """The session changes no number: the loop's states are bit for bit those of ``plant.step``
    (one solver_call per interval, the same integrator)."""
    t = np.linspace(0.0, 1.5, 16)
    x = np.array([0.2, -0.1])

    def controller(tk, state):
        return np.array([0.3 - 0.5 * state[0] - 0.2 * state[1]])

    ds = spring.simulate(t, controller, x0=x)
    looped = np.c_[ds.position.values, ds.velocity.values]
    stepped = [x]
    for k in range(t.size - 1):
        stepped.append(spring.step(stepped[-1], controller(t[k], stepped[-1]), t[k + 1] - t[k]))
    np.testing.assert_array_equal(looped, np.array(stepped))


def test_an_interrupt_in_the_controller_is_a_keyboard_interrupt_not_an_integration_error(spring):
    calls = []

    def controller(tk, state):
        calls.append(tk)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return np.zeros(1)

    with pytest.raises(KeyboardInterrupt):
        spring.simulate(np.linspace(0.0, 2.0, 21), controller, x0=np.array([0.1, 0.0]))
    assert len(calls) == 5  # stopped at once
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
