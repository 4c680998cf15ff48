r"""LQG balanced truncation (Jonckheere and Silverman, 1983), registered as method ``"lqg_bt"``.

The control Riccati solution ``X`` (LQR of the weights) and the filter Riccati solution ``Y``
(Kalman filter of the noises) exist for a stabilizable, detectable plant, stable or not: the
rigid-body and undamped flexible poles on the ``jω`` axis need no shift. In the coordinates where
``X = Y = diag(μ)`` (the LQG characteristic values, descending) the states with small ``μ`` are
both cheap to control and hard to estimate, and are truncated. The report's *shift* enters as the
prescribed degree of stability: both Riccati equations are solved for ``A + a I``, the same
``a = alpha`` as in the design, so that the LQG controller with margin ``alpha`` designed on the
truncated model is exactly the truncation of the full model's controller (tested).

Weights: those of :class:`flexred.reduction.control.design.LQGWeights` (option ``weights``).
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.linalg as sla

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction._validation import check_order
from flexred.reduction.reductors.methods import METHODS, register_method
from flexred.reduction.result import Projection, ReductionResult

__all__ = ["lqg_balanced_truncation", "register"]


def lqg_balanced_truncation(sys, order: int, shift: float = 0.0, *, weights=None) -> ReductionResult:
    """Truncate ``sys`` in LQG-balanced coordinates to ``order`` states.

    Parameters
    ----------
    sys : control.StateSpace or SecondOrderModel
        Continuous-time model with labelled outputs and inputs.
    order : int
        States kept, ``1 <= order <= n`` (``n``: the balanced realization, nothing truncated).
    shift : float
        ``a >= 0`` [1/s]: Riccati equations for ``A + a I`` (the design's prescribed degree of stability).
    weights : LQGWeights, optional
        Default ``LQGWeights()`` restricted to the model's signals (all outputs measured and weighted 1
        if it has none of them); its ``alpha`` is ignored (``shift`` is used).

    Returns
    -------
    ReductionResult
        ``method="lqg_bt"``, ``hankel_singular_values`` = the LQG characteristic values μ
        (descending), ``shift`` = ``a``, ``error_bound`` None.

    Raises
    ------
    FlexredValueError
        Bad order or shift; no stabilizing Riccati solution; singular ``X`` or ``Y``.
    """
    import control

    from flexred.reduction.control.design import LQGWeights, stabilizing_riccati, signal_names

    if all(hasattr(sys, name) for name in ("M", "K", "B", "C")) and hasattr(sys, "to_statespace"):
        sys = sys.to_statespace()
    if not isinstance(sys, control.StateSpace):
        raise FlexredTypeError(f"sys must be a control.StateSpace or SecondOrderModel, got {type(sys).__name__}")
    if isinstance(shift, bool) or not isinstance(shift, numbers.Real) or not np.isfinite(shift) or shift < 0:
        raise FlexredValueError(f"shift must be a finite number >= 0 [1/s] for lqg_bt, got shift={shift!r}")
    A, B, C, D = (np.asarray(getattr(sys, n), float) for n in "ABCD")
    n, m = B.shape
    order = n if (order == n and not isinstance(order, bool)) else check_order(order, n)  # n: balanced only
    outputs = signal_names(sys, "outputs")
    if weights is None:  # the default weights where the model has their signals, else every output
        default = LQGWeights()
        sensors = tuple(s for s in default.sensors if s in outputs) or outputs
        output_weights = {k: v for k, v in default.output_weights.items() if k in outputs} or dict.fromkeys(
            outputs, 1.0
        )
        weights = LQGWeights(sensors=sensors, output_weights=output_weights)
    rows = weights.sensor_rows(outputs)
    wy = weights.output_weight_vector(outputs)
    Cz = np.sqrt(wy)[:, None] * C
    shifted = A + float(shift) * np.eye(n)
    X = stabilizing_riccati(sla.solve_continuous_are, shifted, B, Cz.T @ Cz, weights.input_weight * np.eye(m), "LQR")
    Y = stabilizing_riccati(
        sla.solve_continuous_are,
        shifted.T,
        C[rows].T,
        weights.process_noise * B @ B.T,
        weights.measurement_noise * np.eye(rows.size),
        "Kalman filter",
    )
    try:
        Lx = np.linalg.cholesky(X)
        Ly = np.linalg.cholesky(Y)
    except np.linalg.LinAlgError as exc:
        raise FlexredValueError(
            "lqg_bt: a Riccati solution is singular (a state neither weighted nor excited)"
        ) from exc
    U, mu, Vt = np.linalg.svd(Lx.T @ Ly)
    scale = 1.0 / np.sqrt(mu[:order])
    T = Ly @ Vt[:order].T * scale  # x = T x_r  (first `order` balanced directions)
    Ti = (U[:, :order] * scale).T @ Lx.T  # x_r = Ti x
    states = [f"xb[{i}]" for i in range(order)]
    reduced = control.ss(
        Ti @ A @ T, Ti @ B, C @ T, D, inputs=list(signal_names(sys, "inputs")), outputs=list(outputs), states=states
    )
    projection = Projection(
        V=T, W=Ti.T, full_states=tuple(str(s) for s in sys.state_labels), reduced_states=tuple(states)
    )
    return ReductionResult(
        reduced=reduced,
        hankel_singular_values=mu,
        shift=float(shift),
        order=order,
        error_bound=None,
        method="lqg_bt",
        transform=None,
        projection=projection,
    )


def register() -> None:
    """Register ``"lqg_bt"`` in :data:`flexred.reduction.reductors.methods.METHODS` (idempotent).

    Not called at import, and the closed-loop grid resolves ``"lqg_bt"`` without it: the method needs
    LQG weights and a stabilizable, detectable model with named signals, and it does not (yet) meet
    the registry-wide contract of ``tests/test_method_contract.py`` (rigid-mode state names,
    ``improper`` messages for transfer functions, models whose Riccati solutions are singular).
    Call it to use ``lqg_bt`` in ``sweep`` or ``compare``.
    """
    if "lqg_bt" not in METHODS:
        register_method("lqg_bt", lqg_balanced_truncation)
