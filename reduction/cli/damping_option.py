"""``--modal-damping ZETA`` and ``--rayleigh A,B``: structural damping of the built-in models on the command line.

The same meaning as an arm's damping (:class:`flexred.models.arm.spec.Damping`, docs/damping.md):

* ``--modal-damping ZETA``: every flexible mode of ``K(θ) φ = ω² M(θ) φ`` gets the ratio ``ζ`` at
  every configuration, ``D(θ) = M Φ_f diag(2 ζ ω_i) Φ_fᵀ M`` (the rigid modes stay undamped);
* ``--rayleigh A,B``: ``D(θ) = A M(θ) + B K(θ)`` (``A`` [1/time], ``B`` [time] of the model's
  time unit: normalized time ``ω t`` for the report's normalized models).

Both together, a negative value, NaN or infinity are refused (exit 2, one line naming the option).
An arm (``FILE.py:NAME``, ``FILE.nc``) carries its own damping (``ArmModel(damping=...)``), so the
options are refused for it, and for the finite-element arm (its Rayleigh damping is built in).
"""

from __future__ import annotations

import argparse
import math

from flexred.models.errors import FlexredValueError

__all__ = ["add_damping_options", "damping_option", "damping_record", "damped_report_arm", "DAMPED_BUILTINS"]

#: The built-in models the options apply to (the report's models, as ArmModels with damping).
DAMPED_BUILTINS = ("radial", "tangential", "coupled", "full13")


def add_damping_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--modal-damping`` and ``--rayleigh`` to a subcommand's parser."""
    parser.add_argument(
        "--modal-damping",
        default=None,
        metavar="ZETA",
        help="built-in models: modal damping ratio of every flexible mode at every configuration "
        "(e.g. 0.01; default undamped; see docs/damping.md)",
    )
    parser.add_argument(
        "--rayleigh",
        default=None,
        metavar="A,B",
        help="built-in models: Rayleigh damping D = A M + B K (A [1/time], B [time]; default undamped)",
    )


def _number(text: str, option: str, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise FlexredValueError(f"{option} {text!r} is not a number; {what}") from None
    if not math.isfinite(value) or value < 0:
        raise FlexredValueError(f"{option} {text!r} is {'negative' if value < 0 else 'not finite'}; {what}")
    return value


def damping_option(args: argparse.Namespace, model_name: str | None = None):
    """The :class:`~flexred.models.arm.spec.Damping` of ``--modal-damping`` / ``--rayleigh`` (None: neither).

    Parameters
    ----------
    args : argparse.Namespace
        With ``modal_damping`` and ``rayleigh`` (strings or None).
    model_name : str, optional
        ``--model``: the options are refused unless it is one of :data:`DAMPED_BUILTINS`.

    Raises
    ------
    FlexredValueError
        Both options; a value that is not a finite number >= 0; ``--rayleigh`` not two numbers;
        a model the options do not apply to.
    """
    from flexred.models.arm.spec import Damping

    modal, rayleigh = getattr(args, "modal_damping", None), getattr(args, "rayleigh", None)
    if modal is None and rayleigh is None:
        return None
    if modal is not None and rayleigh is not None:
        raise FlexredValueError(
            f"--modal-damping {modal!r} and --rayleigh {rayleigh!r} are both given; choose one damping"
        )
    option = "--modal-damping" if modal is not None else "--rayleigh"
    if model_name is not None and model_name not in DAMPED_BUILTINS:
        raise FlexredValueError(
            f"{option} applies to the built-in models {', '.join(DAMPED_BUILTINS)}, not to --model {model_name}: "
            "an arm carries its own damping (ArmModel damping=...), the finite-element arm its Rayleigh damping"
        )
    if modal is not None:
        return Damping.modal(_number(modal, "--modal-damping", "a damping ratio >= 0 is required (e.g. 0.01)"))
    parts = str(rayleigh).split(",")
    if len(parts) != 2:
        raise FlexredValueError(f"--rayleigh must be A,B (two numbers >= 0: D = A M + B K), got {rayleigh!r}")
    what = "--rayleigh A,B needs two finite numbers >= 0 (D = A M + B K)"
    return Damping.rayleigh(
        _number(parts[0].strip(), "--rayleigh A", what), _number(parts[1].strip(), "--rayleigh B", what)
    )


def damping_record(damping) -> dict | None:
    """The damping as plain JSON (``None`` for undamped): kind, ratio or coefficients, and the formula."""
    if damping is None:
        return None
    if damping.kind == "modal":
        return {
            "kind": "modal",
            "ratio": float(damping.ratios[0]) if len(damping.ratios) == 1 else None,
            "ratios": [float(z) for z in damping.ratios],
            "formula": "D(theta) = M Phi_f diag(2 zeta w_i) Phi_f^T M (flexible modes at each configuration)",
        }
    return {
        "kind": "rayleigh",
        "alpha": float(damping.alpha),
        "beta": float(damping.beta),
        "formula": "D(theta) = alpha M(theta) + beta K(theta)",
    }


def damping_text(damping) -> str:
    """One line: ``"undamped"``, ``"modal zeta = 0.01"`` or ``"rayleigh alpha = 0, beta = 0.001"``."""
    if damping is None:
        return "undamped"
    if damping.kind == "modal":
        return "modal zeta = " + ",".join(f"{z:g}" for z in damping.ratios)
    return f"rayleigh alpha = {damping.alpha:g}, beta = {damping.beta:g}"


def damped_report_arm(name: str, damping):
    """The report's model ``name`` (normalized) as an :class:`~flexred.models.arm.ArmModel` with ``damping``."""
    from flexred.models.manipulator.arms import report_arm

    if name not in DAMPED_BUILTINS:
        raise FlexredValueError(f"model {name!r}: damping options apply to {', '.join(DAMPED_BUILTINS)}")
    return report_arm(name).with_damping(damping)
