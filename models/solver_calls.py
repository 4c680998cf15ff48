"""Running casadi's solvers: an interrupt is never swallowed, and nothing is printed behind the caller's back.

casadi runs user-interruptible work (CVODES and IDAS integrations, the QP solvers osqp and
qpOASES) in C++. It checks for Python signals while it works, and when the Python handler raises
``KeyboardInterrupt`` there, casadi turns it into its own failure: CVODES reports
``rhs failed: KeyboardInterrupt ... CV_RHSFUNC_FAIL`` and the call raises a ``RuntimeError``
(or returns a failure status) that the caller reports as a failed integration. An interrupted
command would then exit 1 as if its work had failed, or carry on. And when a call fails, casadi
prints the inputs of every Function on the failing call chain to the standard error (tens of
lines of matrices), whatever the caller does with the error.

:func:`solver_call` wraps every such call in flexred:

* :func:`interruptible`: while the call runs, SIGINT and SIGTERM are recorded (and casadi is
  asked to stop at its next check); when the call returns or fails, a recorded signal is
  delivered to the handler that was installed before (``KeyboardInterrupt`` for SIGINT by
  default; the default action of SIGTERM), so the interrupt reaches the caller as if it had
  arrived just after the call, and the call's own failure (caused by the interrupt) is dropped;
* :func:`captured_stderr`: file descriptor 2 is redirected to a temporary file during the call;
  what casadi (or a solver) printed there is available as ``.text`` (the caller's exception says
  what failed instead).

Examples
--------
>>> import casadi
>>> x = casadi.SX.sym("x")
>>> F = casadi.integrator("F", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0)
>>> with solver_call():
...     xf = float(F(x0=1.0)["xf"])
>>> round(xf, 6)
0.367879
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
import tempfile
import threading
from dataclasses import dataclass
from typing import Iterator

__all__ = ["solver_call", "SolverSession", "interruptible", "captured_stderr", "CapturedOutput", "INTERRUPT_SIGNALS"]

#: The signals deferred while casadi runs (SIGTERM where the platform has it).
INTERRUPT_SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None)

_state = threading.local()

try:  # the C functions behind signal.getsignal / signal.signal, without their enum conversions
    # (which cost 20 of the 25 microseconds of the four calls per solver call)
    from _signal import getsignal as _getsignal, signal as _setsignal
except ImportError:  # pragma: no cover - not CPython
    _getsignal, _setsignal = signal.getsignal, signal.signal


def _deliver(signum: int, previous) -> None:
    """Deliver ``signum`` to the handler ``previous`` that was installed before the call."""
    if callable(previous):
        previous(signum, None)  # default_int_handler raises KeyboardInterrupt; others do what they do
    elif previous == signal.SIG_DFL:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)  # the default action (SIGTERM: the process ends)
    # SIG_IGN (or an unknown handler object): the signal is ignored, as it would have been


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Run a casadi call so that a SIGINT or SIGTERM during it is delivered after it.

    While the body runs, SIGINT and SIGTERM (unless ignored) are recorded and ``KeyboardInterrupt``
    is raised in the signal check casadi performs, so the solver stops early. When the body
    ends, a recorded signal goes to the handler installed before: ``KeyboardInterrupt`` for
    SIGINT under Python's default handler (whatever error casadi made of the interrupt is
    dropped), the default action for SIGTERM, or the caller's own handler. Without a recorded
    signal the body's result or error passes through unchanged.

    Outside the main thread (where Python cannot install signal handlers) and when nested, the
    body runs as it is.

    Raises
    ------
    KeyboardInterrupt
        A SIGINT arrived during the call (with Python's default SIGINT handler), or the handler
        installed before raised it.
    """
    if threading.current_thread() is not threading.main_thread() or getattr(_state, "active", False):
        yield
        return
    pending: list[int] = []

    def record(signum, frame):  # noqa: ARG001 - signal handler signature
        pending.append(signum)
        raise KeyboardInterrupt  # casadi's signal check sees it and stops the solver

    previous = {}
    for signum in INTERRUPT_SIGNALS:
        handler = _getsignal(signum)
        if handler == signal.SIG_IGN:
            continue
        previous[signum] = _setsignal(signum, record)
    _state.active = True
    failure: BaseException | None = None
    try:
        yield
    except BaseException as exc:  # noqa: BLE001 - re-raised below unless an interrupt caused it
        failure = exc
    finally:
        _state.active = False
        for signum, handler in previous.items():
            _setsignal(signum, handler)
    if pending:
        signum = pending[0]
        _deliver(signum, previous[signum])
        raise KeyboardInterrupt  # the handler returned, but the call was stopped: it has no result
    if failure is not None:
        raise failure


@dataclass
class CapturedOutput:
    """What was written to file descriptor 2 during a :func:`captured_stderr` block (``text``,
    filled when the block ends)."""

    text: str = ""


@contextlib.contextmanager
def _sink() -> Iterator:
    """A temporary file to capture into: one per thread, kept open and emptied after each use (a
    plant's controller loop captures once per sample, and creating a file each time cost a third
    of the per-sample overhead); a nested capture gets a file of its own."""
    sink = getattr(_state, "sink", None)
    if getattr(_state, "sink_busy", False):
        with tempfile.TemporaryFile() as fresh:
            yield fresh
        return
    if sink is None:
        sink = _state.sink = tempfile.TemporaryFile()
    _state.sink_busy = True
    try:
        yield sink
    finally:
        try:
            if os.fstat(sink.fileno()).st_size:  # emptied only when written to (truncate is a costly call)
                sink.seek(0)
                sink.truncate()
        except (OSError, ValueError):  # unusable: the next capture makes a new one
            _state.sink = None
        _state.sink_busy = False


@contextlib.contextmanager
def captured_stderr() -> Iterator[CapturedOutput]:
    """Redirect file descriptor 2 and ``sys.stderr`` (C and Python writes alike) to a temporary file
    during the block.

    Yields
    ------
    CapturedOutput
        Its ``text`` holds what was written (decoded as UTF-8, undecodable bytes replaced) once
        the block has ended. Where file descriptor 2 cannot be duplicated the block runs
        unchanged and ``text`` stays empty.
    """
    captured = CapturedOutput()
    try:
        saved = os.dup(2)
    except OSError:
        yield captured
        return
    try:
        with _sink() as sink:
            try:
                sys.stderr.flush()
            except (AttributeError, OSError, ValueError):
                pass
            os.dup2(sink.fileno(), 2)
            python_stderr = sys.stderr  # casadi also writes through Python's sys.stderr
            wrapper = io.TextIOWrapper(sink, encoding="utf-8", errors="replace", write_through=True)
            sys.stderr = wrapper
            try:
                yield captured
            finally:
                try:
                    wrapper.flush()
                    wrapper.detach()  # the sink stays open for reading below
                except (AttributeError, OSError, ValueError):
                    pass
                sys.stderr = python_stderr
                os.dup2(saved, 2)
                sink.flush()
                if os.fstat(sink.fileno()).st_size:  # read only what was written
                    sink.seek(0)
                    captured.text = sink.read().decode("utf-8", "replace")
    finally:
        os.close(saved)


@contextlib.contextmanager
def solver_call() -> Iterator[CapturedOutput]:
    """A casadi solver call: :func:`interruptible` around :func:`captured_stderr`.

    Every call of a casadi integrator or QP solver in flexred runs inside it. A signal that
    arrives during the call is delivered after the standard error is restored (so a handler's
    message is seen).

    Yields
    ------
    CapturedOutput
        What the call printed to the standard error (see :func:`captured_stderr`).

    Raises
    ------
    KeyboardInterrupt
        SIGINT during the call (see :func:`interruptible`).
    """
    with interruptible():
        with captured_stderr() as captured:
            yield captured


class SolverSession:
    """Many solver calls in a row, each as inside :func:`solver_call`, with the set-up done once.

    A controller in the loop integrates one sample at a time, hundreds of calls per simulation;
    :func:`solver_call`'s set-up per call (a duplicated file descriptor, a text wrapper, generator
    context managers) cost as much as a third of the integration. A session duplicates file
    descriptor 2, opens the capture file and its text wrapper once; :meth:`call` then only swaps
    the signal handlers and file descriptor 2 around the call. Between calls nothing is changed:
    the caller's code (the controller) runs with its own signal handlers and standard error, as
    between two :func:`solver_call` blocks.

    Each :meth:`call` behaves as ``with solver_call(): function(*args)``: a SIGINT or SIGTERM during
    it stops casadi and is delivered after it to the handler installed before (``KeyboardInterrupt``
    under Python's default SIGINT handler), the call's own failure dropped; what it printed to the
    standard error is in :attr:`text` afterwards. Outside the main thread or inside another
    :func:`solver_call` the signals are left alone (as :func:`interruptible` does).

    Examples
    --------
    >>> import casadi
    >>> x = casadi.SX.sym("x")
    >>> F = casadi.integrator("F", "cvodes", {"x": x, "ode": -x}, 0.0, 1.0)
    >>> with SolverSession() as session:
    ...     values = [float(session.call(F, x0=x0)["xf"]) for x0 in (1.0, 2.0)]
    >>> [round(v, 4) for v in values]  # exp(-1), 2 exp(-1) to CVODES' default tolerances
    [0.3679, 0.7358]
    """

    def __init__(self) -> None:
        self.text = ""
        self._saved: int | None = None
        self._sink = self._wrapper = None
        self._pending: list[int] = []
        self._signals = False

    def __enter__(self) -> "SolverSession":
        self._signals = threading.current_thread() is threading.main_thread() and not getattr(_state, "active", False)
        try:
            self._saved = os.dup(2)
        except OSError:  # no file descriptor 2 to redirect: the calls run with the standard error as it is
            return self
        self._sink = tempfile.TemporaryFile()
        self._wrapper = io.TextIOWrapper(self._sink, encoding="utf-8", errors="replace", write_through=True)
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        if self._wrapper is not None:
            try:
                self._wrapper.detach()
            except (OSError, ValueError):
                pass
            self._sink.close()
            self._wrapper = self._sink = None
        if self._saved is not None:
            os.close(self._saved)
            self._saved = None

    def _record(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        self._pending.append(signum)
        raise KeyboardInterrupt  # casadi's signal check sees it and stops the solver

    def call(self, function, *args, **kwargs):
        """``function(*args, **kwargs)`` with the signals deferred and the standard error captured.

        Returns
        -------
        object
            What ``function`` returned.

        Raises
        ------
        KeyboardInterrupt
            A SIGINT arrived during the call (see :func:`interruptible`).
        """
        pending, previous = self._pending, {}
        pending.clear()
        if self._signals:
            for signum in INTERRUPT_SIGNALS:
                if _getsignal(signum) != signal.SIG_IGN:
                    previous[signum] = _setsignal(signum, self._record)
            _state.active = True
        failure: BaseException | None = None
        result = None
        try:
            result = self._captured(function, args, kwargs)
        except BaseException as exc:  # noqa: BLE001 - re-raised below unless an interrupt caused it
            failure = exc
        finally:
            if self._signals:
                _state.active = False
                for signum, handler in previous.items():
                    _setsignal(signum, handler)
        if pending:
            signum = pending[0]
            _deliver(signum, previous[signum])
            raise KeyboardInterrupt  # the handler returned, but the call was stopped: it has no result
        if failure is not None:
            raise failure
        return result

    def _captured(self, function, args, kwargs):
        """``function(*args, **kwargs)`` with file descriptor 2 and ``sys.stderr`` on the session's file; :attr:`text` set."""
        self.text = ""
        if self._wrapper is None:
            return function(*args, **kwargs)
        try:
            sys.stderr.flush()
        except (AttributeError, OSError, ValueError):
            pass
        fd = self._sink.fileno()
        os.dup2(fd, 2)
        python_stderr, sys.stderr = sys.stderr, self._wrapper  # casadi also writes through Python's sys.stderr
        try:
            return function(*args, **kwargs)
        finally:
            try:
                self._wrapper.flush()
            except (OSError, ValueError):
                pass
            sys.stderr = python_stderr
            os.dup2(self._saved, 2)
            if os.fstat(fd).st_size:  # read (and empty) only when something was written
                self._sink.seek(0)
                self.text = self._sink.read().decode("utf-8", "replace")
                self._sink.seek(0)
                self._sink.truncate()
