"""Interchangeable executors for independent tasks: serial, local processes, a dask cluster.

One dispatcher, :func:`get_executor`, picks a back end by name and imports it lazily; an unknown
name raises :class:`~flexred.errors.FlexredValueError` listing the known ones. Every executor
offers the same single operation, :meth:`Executor.run`, which applies a picklable top-level
function to each task and yields ``(task_index, result)`` pairs *as they complete* (not in task
order), so a caller can store each result the moment it exists.

Examples
--------
>>> from flexred.reduction.sweep.executors import get_executor
>>> with get_executor("serial") as ex:
...     sorted(ex.run(abs, [-1, -2]))
[(0, 1), (1, 2)]
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = [
    "EXECUTORS",
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "DaskExecutor",
    "get_executor",
    "local_cores",
    "worker_initializer",
]


def local_cores() -> int:
    """Number of cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """Base class: a context manager with :meth:`run`."""

    name = "base"

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:  # pragma: no cover
        raise NotImplementedError

    def close(self) -> None:
        """Release workers or connections (idempotent)."""

    def __enter__(self) -> "Executor":
        return self

    def abort(self) -> None:
        """Stop at once: cancel pending work, end workers without waiting (idempotent)."""
        self.close()

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:  # an error or an interrupt: do not wait for running tasks
            self.abort()


class SerialExecutor(Executor):
    """Run the tasks one after the other in this process (no start-up cost)."""

    name = "serial"

    def run(self, fn, tasks):
        for index, task in enumerate(tasks):
            yield index, fn(task)


#: tasks submitted at a time per worker process (bounds the results waiting in memory)
IN_FLIGHT_PER_WORKER = 2

#: seconds between two checks of a worker that its parent still lives
WATCHDOG_SECONDS = 0.5


def _set_parent_death_signal() -> None:
    """Linux: have the kernel send SIGKILL to this process when its parent ends (prctl)."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog alone
        pass


def _watch_parent(parent: int) -> None:
    import time

    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(WATCHDOG_SECONDS)


def worker_initializer(parent: int) -> None:
    """Set up a worker process: it dies with its parent, and leaves Ctrl-C to the parent.

    The kernel's parent-death signal (Linux) kills the worker the moment its parent ends, however
    it ends (SIGKILL included); a watchdog thread checks the parent pid as well, for other systems
    and for a parent that died before the signal was set. SIGINT is ignored (a Ctrl-C in the
    terminal reaches the whole process group; the parent handles it and ends the workers), and
    SIGTERM gets its default action.
    """
    import signal
    import threading

    _set_parent_death_signal()
    if os.getppid() != parent:
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(parent,), name="flexred-parent-watchdog", daemon=True).start()


class ProcessExecutor(Executor):
    """Run the tasks in a :class:`concurrent.futures.ProcessPoolExecutor` on the local cores.

    Parameters
    ----------
    max_workers : int, optional
        Number of worker processes; default: the cores this process may use.
    """

    name = "processes"

    def __init__(self, max_workers: int | None = None):
        if max_workers is not None and (
            not isinstance(max_workers, int) or isinstance(max_workers, bool) or max_workers < 1
        ):
            raise FlexredValueError(f"max_workers must be a positive integer or None, got {max_workers!r}")
        self.max_workers = max_workers or local_cores()
        self._pool = None

    def run(self, fn, tasks):
        """Keep at most :data:`IN_FLIGHT_PER_WORKER` tasks per worker submitted: results wait in
        memory only until the caller takes them, so a caller slower than the workers (writing
        files) never holds more than a few results."""
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        workers = min(self.max_workers, max(1, len(tasks)))
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=worker_initializer, initargs=(os.getpid(),),
        )  # fmt: skip
        window = IN_FLIGHT_PER_WORKER * workers
        pending: dict = {}
        next_task = 0
        while next_task < len(tasks) or pending:
            while next_task < len(tasks) and len(pending) < window:
                pending[self._pool.submit(fn, tasks[next_task])] = next_task
                next_task += 1
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                index = pending.pop(future)
                result = future.result()
                del future
                yield index, result
                del result

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        """Cancel pending tasks and terminate the workers (SIGTERM, then SIGKILL after 1 s)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())  # the pool's own record of its workers
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=1.0)
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)


class DaskExecutor(Executor):
    """Run the tasks on a dask.distributed cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client
        Address of a running scheduler (``"tcp://host:8786"``, or a ``LocalCluster``'s
        ``scheduler_address``), or a connected client.
    timeout : float
        Seconds to wait for the connection.
    """

    name = "dask"

    def __init__(self, scheduler: Any, timeout: float = 10.0):
        if scheduler is None:
            raise FlexredValueError(
                "executor 'dask' needs a scheduler address (e.g. --scheduler tcp://host:8786), got None"
            )
        from distributed import Client

        if isinstance(scheduler, Client):
            self._client, self._owned = scheduler, False
        elif isinstance(scheduler, str):
            try:
                self._client = Client(scheduler, timeout=f"{float(timeout)}s")
            except (OSError, TimeoutError) as exc:
                raise FlexredValueError(f"cannot connect to the dask scheduler at {scheduler!r}: {exc}") from exc
            self._owned = True
        else:
            raise FlexredTypeError(
                f"scheduler must be an address string or a distributed.Client, got {type(scheduler).__name__}"
            )

    def run(self, fn, tasks):
        from distributed import as_completed

        futures = [self._client.submit(fn, task, pure=False) for task in tasks]
        index_of = {future.key: index for index, future in enumerate(futures)}
        completed = as_completed(futures)
        del futures  # the results are not kept: each is released once gathered
        for future in completed:
            result = future.result()
            index = index_of.pop(future.key)
            future.release()
            del future
            yield index, result
            del result

    def close(self) -> None:
        if getattr(self, "_owned", False) and self._client is not None:
            self._client.close()
            self._client = None


#: executor name -> class
EXECUTORS: dict[str, type[Executor]] = {
    "serial": SerialExecutor,
    "processes": ProcessExecutor,
    "dask": DaskExecutor,
}


def get_executor(
    name: str, *, max_workers: int | None = None, scheduler: Any = None, timeout: float = 10.0
) -> Executor:
    """Return the executor called ``name``.

    Parameters
    ----------
    name : {"serial", "processes", "dask"}
        Back end.
    max_workers : int, optional
        Worker processes for ``"processes"``.
    scheduler : str or distributed.Client, optional
        Scheduler for ``"dask"`` (required there).
    timeout : float
        Seconds to wait for the dask scheduler.

    Raises
    ------
    FlexredValueError
        Unknown name, or missing/unreachable scheduler for ``"dask"``.
    FlexredTypeError
        ``name`` is not a string.
    """
    if not isinstance(name, str):
        raise FlexredTypeError(f"executor must be a string, one of {sorted(EXECUTORS)}, got {type(name).__name__}")
    if name not in EXECUTORS:
        raise FlexredValueError(f"unknown executor {name!r}; known executors: {', '.join(sorted(EXECUTORS))}")
    if name == "processes":
        return ProcessExecutor(max_workers=max_workers)
    if name == "dask":
        return DaskExecutor(scheduler, timeout=timeout)
    return SerialExecutor()
