"""Execution of a sweep's chunk tasks: on the chosen executor, with a progress bar, each result
stored the moment it arrives (:mod:`flexred.reduction.sweep.store`) or kept in memory."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from flexred.reduction.sweep.executors import get_executor
from flexred.reduction.sweep.chunk import ChunkTask, clear_shared_results, reduce_chunk
from flexred.reduction.sweep.spec import SweepSpec
from flexred.reduction.sweep.plan import choose_executor
from flexred.reduction.sweep.store import ChunkStore

__all__ = ["CHUNK_DELAY_ENV", "run_tasks"]

#: environment variable: seconds to sleep after each stored chunk (for tests that kill a sweep)
CHUNK_DELAY_ENV = "FLEXRED_SWEEP_CHUNK_DELAY"


def run_tasks(
    tasks: list[ChunkTask],
    spec: SweepSpec,
    store: ChunkStore | None,
    *,
    executor: str,
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = True,
    count_distinct: Callable[[], int] | None = None,
) -> dict[int, dict[str, np.ndarray]]:
    """Run ``tasks``; write each result to ``store`` (or return them, by chunk id, without one).

    ``executor`` may be "auto" (:func:`flexred.reduction.sweep.plan.choose_executor` decides,
    asking ``count_distinct()`` for the number of distinct configurations when that matters).
    """
    clear_shared_results()  # results of earlier sweeps in this process are not reused
    delay = float(os.environ.get(CHUNK_DELAY_ENV, "0") or 0)
    results: dict[int, dict[str, np.ndarray]] = {}
    if tasks:
        from tqdm.auto import tqdm

        chosen = choose_executor(executor, spec, len(tasks), scheduler, count_distinct=count_distinct)
        bar = tqdm(
            total=sum(t.indices.size for t in tasks),
            unit="config",
            delay=1.0,
            disable=not progress,
            desc=f"flexred sweep {spec.model}",
        )
        try:
            with get_executor(chosen, max_workers=max_workers, scheduler=scheduler) as ex:
                for position, arrays in ex.run(reduce_chunk, tasks):
                    chunk_id = tasks[position].chunk_id
                    if store is not None:
                        store.write_chunk(chunk_id, arrays)
                    else:
                        results[chunk_id] = arrays
                    bar.update(tasks[position].indices.size)
                    if delay > 0:
                        time.sleep(delay)
        finally:
            bar.close()
    clear_shared_results()
    return results
