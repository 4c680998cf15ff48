r"""The configuration sweep: reduce the manipulator's linear model over a grid of joint angles.

The linearized models of the manipulator, :math:`M(θ) q'' + K(θ) q = B u`, :math:`y = C q`,
depend on the joint angles. :func:`sweep` evaluates ``M`` and ``K`` for the whole grid in one
batched call of the generated functions (:func:`flexred.codegen.load`), reduces every configuration
with the structure-preserving method ``structure_bt`` (poles on the jω axis by construction; the
report's shifted balanced truncation ``shifted_bt`` or another registered method,
:mod:`flexred.reduction.reductors.methods`, is one argument away) at a
fixed order or at the smallest order whose bound meets a tolerance, and returns the results as
an :class:`xarray.Dataset` with named dimensions, units and attributes. With ``out=`` the
results are stored incrementally (atomic chunk files in ``<out>.partial/``), so a killed sweep
resumes where it stopped when started again with the same arguments, and are merged into one
NetCDF file at the end. The work runs serially, on local processes or on a dask cluster
(:mod:`flexred.reduction.sweep.executors`).

The variables of the dataset are listed in ``docs/sweep.md``. This module is the public entry
point; the work is split into modules with one job each: the grid specification
(:mod:`~flexred.reduction.sweep.spec`), planning (:mod:`~flexred.reduction.sweep.plan`), the work
on one chunk (:mod:`~flexred.reduction.sweep.chunk`, on the batched kernel
:mod:`~flexred.reduction.sweep.kernel`), running the chunks (:mod:`~flexred.reduction.sweep.run`,
:mod:`~flexred.reduction.sweep.executors`), storage (:mod:`~flexred.reduction.sweep.store`), the dataset
layout (:mod:`~flexred.reduction.sweep.dataset`) and the summary (:mod:`~flexred.reduction.sweep.summary`).

Examples
--------
>>> from flexred.reduction.sweep import sweep                                    # doctest: +SKIP
>>> ds = sweep("radial", theta2=[0.0], theta3="0:180:37", order=6, shift=0.2)  # doctest: +SKIP
>>> ds.hsv.sel(theta2=0.0, theta3=60.0).values                           # doctest: +SKIP
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

# the names below are re-exported: tests, benchmarks and notebooks import them from here
from flexred.models.errors import FlexredValueError
from flexred.reduction.sweep import plan
from flexred.reduction.sweep.executors import get_executor, local_cores  # noqa: F401
from flexred.reduction.sweep.chunk import (  # noqa: F401
    SHARED_RESULTS,
    FAST_METHOD,
    RHP_RTOL,
    SHARED_RESULT_ROWS,
    ChunkTask,
    reduce_unique,
    chunk_step_errors,
    task_settings_digest,
    reduce_chunk,
)
from flexred.reduction.sweep.dataset import TIME_UNIT, assemble, merge_chunks  # noqa: F401
from flexred.reduction.sweep.spec import AngleAxis, SweepSpec, parse_axis
from flexred.reduction.sweep.plan import (  # noqa: F401
    AUTO_SERIAL_SECONDS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_METHOD,
    EXECUTOR_CHOICES,
    MODEL_NAMES,
    choose_executor,
    count_distinct_configurations,
    default_parameters,
    plan_parameter_vector,
    resolve_sweep_model,
    check_mass_stiffness,
)
from flexred.reduction.sweep.run import CHUNK_DELAY_ENV, run_tasks  # noqa: F401
from flexred.reduction.sweep.output import OutputLock, check_output_path, finished_output, open_store
from flexred.reduction.sweep.store import open_sweep, write_dataset  # noqa: F401
from flexred.reduction.sweep.write import write_output
from flexred.reduction.sweep.summary import plot_summary, summary_lines

__all__ = [
    "MODEL_NAMES",
    "FAST_METHOD",
    "DEFAULT_METHOD",
    "AngleAxis",
    "SweepSpec",
    "parse_axis",
    "sweep",
    "check_mass_stiffness",
    "summary_lines",
    "plot_summary",
    "open_sweep",
]


def sweep(
    model: Any = "radial",
    theta2: Any = "0:90:10",
    theta3: Any = "0:180:37",
    *,
    theta1: float = 0.0,
    order: int | None = None,
    tol: float | None = None,
    shift: float = 0.2,
    params: Any = None,
    method: str = DEFAULT_METHOD,
    horizon: float | None = 5.0,
    n_time: int = 501,
    certificate: bool = False,
    dc_correction: bool = False,
    out: str | os.PathLike | None = None,
    executor: str = "auto",
    scheduler: Any = None,
    max_workers: int | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    progress: bool = True,
    grid: Any = None,
    fixed: Any = None,
):
    r"""Reduce a manipulator model at every configuration of a grid of joint angles.

    Parameters
    ----------
    model : str, GeneratedModel, ArmModel or GeneratedArm
        ``"radial"`` (4 coordinates, Example 2 of the report), ``"tangential"``, ``"coupled"``,
        ``"full13"``, a loaded :class:`flexred.codegen.GeneratedModel`, or a user-defined arm
        (:class:`flexred.models.arm.ArmModel`, or its :func:`flexred.codegen.load_arm`), which
        is swept over ``grid`` (:mod:`flexred.reduction.sweep.arm`).
    theta2, theta3 : str, float or sequence of float
        Grid axes in degrees: ``"START:STOP:COUNT"``, one angle, or increasing angles.
    theta1 : float
        Fixed base angle [deg] (no model depends on it: there is no gravity, so turning the
        whole arm about the first joint's axis changes nothing).
    order : int, optional
        Order of every reduced model, ``1 ≤ order < 2n`` (even for the second-order methods such
        as ``structure_bt``). Default when ``tol`` is not given either: the largest order the method
        accepts, ``2n - 2`` for ``structure_bt``, ``2n - 1`` for ``shifted_bt`` (as Example 2
        reduces 8 states to 7).
    tol : float, optional
        Instead of ``order``: the smallest order with bound ``2 Σ_{k>r} σ_k ≤ tol`` per
        configuration (``2n`` where no smaller order meets it); results padded with NaN.
    shift : float
        Shift ``a > 0`` [1/time] of shifted balanced truncation.
    params : parameter set, mapping or array, optional
        Model parameters; default: :mod:`flexred.models.manipulator.parameters`' default set.
    method : str
        A method of :mod:`flexred.reduction.reductors.methods`. Default ``"structure_bt"`` (structure
        preserving: the reduced model is again ``M_r q'' + K_r q = B_r u``, marginally stable by
        construction); ``"shifted_bt"`` (the report's method) runs on the batched kernel
        :mod:`flexred.reduction.sweep.kernel`, other methods once per configuration.
    dc_correction : bool
        For the methods with a DC correction (``structure_bt``, ``rigid_modal``,
        ``rigid_shifted_bt``): add the feedthrough ``D`` that restores the DC gain of the flexible
        part. Default False: the reduced model stays strictly proper, as the plant is (a controller
        designed on a model with ``D != 0`` can destabilize the full plant). Recorded in the
        attribute ``dc_correction``.
    horizon : float or None
        Step-response horizon ``T > 0`` [time] of ``step_error``; None: no step responses
        (``step_error`` is NaN; the sweep is then about 2-3 times faster).
    n_time : int
        Samples on ``[0, T]`` (≥ 2).
    certificate : bool
        Also compute, per configuration, the certified bound of the step-response error on
        ``[0, T]`` (:func:`flexred.reduction.certificate.horizon_certificate`; ~0.1-0.3 s per configuration)
        into ``certificate``.
    out : path, optional
        NetCDF output file. Results go to ``<out>.partial/`` while running; an interrupted
        sweep resumes when called again with the same arguments; a finished one is read back.
    executor : {"auto", "serial", "processes", "dask"}
        ``"auto"``: dask when ``scheduler`` is given, else serial for sweeps estimated below
        :data:`AUTO_SERIAL_SECONDS` (process start-up would dominate), else processes.
    scheduler : str or distributed.Client, optional
        Dask scheduler address for ``executor="dask"``.
    max_workers : int, optional
        Processes for ``"processes"`` (default: the local cores).
    chunk_size : int
        Configurations per task and chunk file (a resumed sweep keeps the chunking it started with).
    progress : bool
        Show a tqdm progress bar (it appears only after one second).
    grid : mapping, optional
        ``{"angle name": "START:STOP:COUNT", ...}`` [deg], any angles of the model (the
        dataset's dimensions, in this order); replaces ``theta2``, ``theta3``. For the built-in
        models the names are ``theta2`` and ``theta3`` (a missing one is fixed at 0).
    fixed : mapping, optional
        For an arm: angles not in ``grid`` -> their value [deg] (default 0).

    Returns
    -------
    xarray.Dataset
        Dimensions ``theta2``, ``theta3``, ``state``, ``input``, ``output``, ``hsv_index``, ...;
        variables and attributes as in ``docs/sweep.md``. With ``out``: read back from the file,
        in memory up to :data:`flexred.reduction.sweep.netcdf.LOAD_LIMIT_BYTES`, file-backed
        (dask arrays) above. Configurations that failed have ``status`` 1 (the method failed)
        or 2 (results not finite), the attribute ``first_failure`` says why.

    Raises
    ------
    FlexredValueError, FlexredTypeError, NonFiniteError
        Bad grid (empty, NaN, ``COUNT < 1``, ``STOP < START``), ``order`` out of range, ``shift``
        or ``horizon`` outside the accepted range, unknown model, method or executor, a grid
        whose estimated memory or disk exceeds what is available -- all before any work.
    ParameterError
        Parameters making ``M`` singular or not positive definite (or ``K`` indefinite).
    SweepMismatchError
        ``out`` (or ``<out>.partial``) exists and belongs to a different sweep, was not written by
        a sweep, or its content does not match its recorded ``content_sha256``.
    OutputError
        ``out`` cannot be written (before any work: a parent that is a file, a read-only or
        pseudo file system, no permission).
    SweepBusyError
        Another process is working on ``out`` (the message names it).
    OSError
        Writing failed while running (a full disk): the stored chunks stay, the same call resumes.
    """
    settings = plan.check_settings(
        theta1=theta1, shift=shift, horizon=horizon, certificate=certificate, n_time=n_time, chunk_size=chunk_size,
        order=order, tol=tol, method=method, executor=executor, scheduler=scheduler, max_workers=max_workers,
        dc_correction=dc_correction,
    )  # fmt: skip
    from flexred.reduction.sweep.arm import is_arm, sweep_arm

    if is_arm(model):
        if grid is None:
            raise FlexredValueError(
                f"sweeping the arm {getattr(model, 'name', model)!r} needs grid={{'angle': 'START:STOP:COUNT', ...}} [deg]; "
                f"its angles are {list(model.angle_names)}"
            )
        return sweep_arm(model, grid, fixed=fixed, params=params, settings=settings, out=out, progress=progress)
    if fixed is not None:
        raise FlexredValueError("fixed= is for arms; the built-in models take theta1= (and grid= or theta2=, theta3=)")
    if grid is not None:
        from flexred.reduction.sweep.arm import parse_grid

        axes = {a.name: a for a in parse_grid(grid, ("theta2", "theta3"))}
        theta2, theta3 = axes.get("theta2", 0.0), axes.get("theta3", 0.0)
    model = plan.resolve_model(model)
    plan.check_resources(model, theta2, theta3, settings, out)  # before the grid exists
    axis2, axis3 = parse_axis(theta2, "theta2"), parse_axis(theta3, "theta3")
    spec = plan.build_spec(model, axis2, axis3, params, settings)
    run = dict(
        executor=settings["executor"], scheduler=scheduler, max_workers=settings["max_workers"], progress=progress
    )
    if out is None:
        results, elapsed = _compute(model, spec, None, settings["chunk_size"], run)
        chunks = [results[c] for c in sorted(results)]
        failure = next((str(c["failure"][0]) for c in chunks if str(c["failure"][0])), "")
        return assemble(spec, merge_chunks(spec, chunks), elapsed, model, failure)
    out_path = check_output_path(out)
    with OutputLock(out_path):
        if finished_output(out_path, spec.fingerprint, spec.describe()):
            return open_sweep(out_path)
        store = (spec.fingerprint, spec.describe(), settings["chunk_size"], spec.n_configs)
        _, elapsed = _compute(model, spec, (out_path, store), settings["chunk_size"], run)
        store, chunk_size, _ = open_store(out_path, *store)
        write_output(store, spec, out_path, chunk_size, elapsed, model)
        store.remove()
    return open_sweep(out_path)


def _compute(model, spec: SweepSpec, to_file, chunk_size: int, run: dict):
    """Evaluate the grid and compute the chunks not done yet (into the chunk store of
    ``to_file = (out, store arguments)``, or in memory); returns ``(results, seconds)``."""
    M, K, B, C = plan.evaluate_grid(model, spec)
    store, done = None, set()
    if to_file is not None:
        store, chunk_size, done = open_store(to_file[0], *to_file[1], report=_say)
    tasks = plan.plan_tasks(spec, M, K, B, C, chunk_size, done)
    started = time.perf_counter()
    results = run_tasks(tasks, spec, store, count_distinct=lambda: plan.count_distinct_configurations(M, K), **run)
    return results, time.perf_counter() - started


def _say(text: str) -> None:
    """One line on stderr (damaged chunks found on resuming)."""
    print(text, file=sys.stderr, flush=True)
