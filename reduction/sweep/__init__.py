"""The configuration sweep as a package: one module per job (docs/architecture.md).

``flexred.reduction.sweep`` gives the public names of :mod:`flexred.reduction.sweep.api`
(``sweep``, ``open_sweep``, ``parse_axis``, ``summary_lines``, ...), resolved on first use, so that
importing one submodule (the grid specification, the store) does not import the whole sweep.

Modules: ``spec`` (grid specification), ``plan`` (checked arguments, M(θ), K(θ) over the grid, chunk
tasks), ``chunk`` (the work on one chunk), ``arrays`` (its per-configuration arrays), ``general``
(damped models, velocity / acceleration outputs), ``kernel`` (batched shifted_bt / structure_bt and
closed-form step responses), ``run`` and ``executors`` (running the chunk tasks), ``store`` (chunk
files while running), ``output`` (the output on disk: checks, lock, finished file), ``write`` and
``netcdf`` (the final file), ``dataset`` (its layout), ``summary`` (summary lines, figure), ``arm``
(the sweep of a user-defined arm) and ``api`` (the entry point, :func:`sweep`).
"""

from __future__ import annotations

import importlib
import pkgutil


def _submodules() -> frozenset:
    return frozenset(info.name for info in pkgutil.iter_modules(__path__))


def __getattr__(name: str):
    if name.startswith("_") or name in _submodules():
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    api = importlib.import_module(f"{__name__}.api")
    try:
        return getattr(api, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__():
    return sorted(set(globals()) | set(importlib.import_module(f"{__name__}.api").__all__))
