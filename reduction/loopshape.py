r"""H∞ loop shaping (McFarlane and Glover 1990): weights named by signal, the central controller.

The design (issue 17, item 4):

1. shape the plant with diagonal weights named by signal, :math:`G_s = W_2 G W_1` (``W1`` on the
   inputs, e.g. a roll-off per torque; ``W2`` on the outputs);
2. the optimal stability margin of the shaped plant
   :math:`b_{\mathrm{opt}} = 1/\gamma_{\min} = 1/\sqrt{1 + \lambda_{\max}(XZ)}` from its normalized
   coprime factors (:mod:`flexred.reduction.reductors.ncf`);
3. the *central* suboptimal controller :math:`K_\infty` at :math:`\gamma = \text{gamma\_factor}\cdot\gamma_{\min}`,
   which achieves :math:`\|[I; K_\infty](I - G_s K_\infty)^{-1}[I\ G_s]\|_\infty \le \gamma`, i.e.
   :math:`b(G_s, K_\infty) \ge 1/\gamma` (checked on the result by the independent H∞ norm of
   :func:`flexred.reduction.algorithms.gap.stability_margin`);
4. the controller of the plant :math:`K = W_1 K_\infty W_2`.

Feedback convention: *positive* feedback ``u = K y``, as in :mod:`flexred.reduction.algorithms.gap`.

Formula (Zhou, Doyle and Glover, *Robust and Optimal Control*, 1996, sec. 18.3; McFarlane and
Glover 1990, for :math:`D = 0`): with the stabilizing solutions X (control) and Z (filter) of the
normalized-coprime-factor Riccati equations, :math:`S = I + D^T D`,
:math:`F = -S^{-1}(D^T C + B^T X)` and :math:`L = (1 - \gamma^2) I + XZ`,

.. math::

    K_\infty = \left[\begin{array}{c|c}
        A + BF + \gamma^2 L^{-T} Z C^T (C + DF) & \gamma^2 L^{-T} Z C^T \\ \hline
        B^T X & -D^T \end{array}\right] .

Certificates: a controller designed on a reduced shaped plant :math:`G_{s,r}` stabilizes the full
shaped plant :math:`G_s` (and so the plant, the weights being stable and minimum phase) when
:math:`b(G_{s,r}, K_\infty) > \delta_\nu(G_s, G_{s,r})` (Vinnicombe;
:func:`flexred.reduction.robust_certificate.certify_configuration` on the shaped pair).

References: D. McFarlane, K. Glover, *Robust Controller Design Using Normalized Coprime Factor
Plant Descriptions*, LNCIS 138, Springer 1990; K. Zhou, J. C. Doyle, K. Glover, *Robust and Optimal
Control*, Prentice Hall 1996, ch. 18; G. Vinnicombe, *Uncertainty and Feedback*, 2001.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.reduction._validation import system_arrays

__all__ = ["LoopShapingDesign", "diagonal_weight", "roll_off", "loop_shaping_design", "shaped_plant"]


def roll_off(bandwidth: float, order: int = 2, damping: float = 0.7071067811865476):
    r"""A unit-DC-gain low-pass weight :math:`\omega_b^2 / (s^2 + 2\zeta\omega_b s + \omega_b^2)` (``order=2``)
    or :math:`\omega_b / (s + \omega_b)` (``order=1``), as a ``control.TransferFunction``.

    Parameters
    ----------
    bandwidth : float
        :math:`\omega_b > 0` [rad / time unit of the plant].
    order : {1, 2}
    damping : float
        :math:`\zeta > 0` of the second-order roll-off (default :math:`1/\sqrt 2`).
    """
    import control

    if not (isinstance(bandwidth, (int, float)) and np.isfinite(bandwidth) and bandwidth > 0):
        raise FlexredValueError(f"bandwidth must be a finite number > 0 [rad/time unit], got bandwidth={bandwidth!r}")
    if order not in (1, 2):
        raise FlexredValueError(f"order must be 1 or 2, got order={order!r}")
    if not (np.isfinite(damping) and damping > 0):
        raise FlexredValueError(f"damping must be a finite number > 0, got damping={damping!r}")
    w = float(bandwidth)
    if order == 1:
        return control.tf([w], [1.0, w])
    return control.tf([w * w], [1.0, 2.0 * damping * w, w * w])


def _siso_arrays(value: Any, label: str):
    """(A, B, C, D) of one SISO weight: a number (static gain), a transfer function or state space."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        if not np.isfinite(value) or value == 0:
            raise FlexredValueError(f"{label} must be a finite nonzero gain or a SISO system, got {value!r}")
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[float(value)]])
    A, B, C, D = (np.asarray(x, dtype=float) for x in system_arrays(value, label))
    if D.shape != (1, 1):
        raise DimensionError(
            f"{label} must be a SISO weight (1 input, 1 output), got {D.shape[1]} inputs and {D.shape[0]} outputs"
        )
    if A.size and np.linalg.eigvals(A).real.max() >= 0:
        raise FlexredValueError(
            f"{label} must be stable (poles in the open left half plane), got poles {np.linalg.eigvals(A)}"
        )
    return A, B, C, D


def diagonal_weight(weights: Mapping[str, Any] | None, names: Sequence[str], label: str):
    """The block-diagonal weight over the signals ``names`` (identity for a signal not in ``weights``).

    Parameters
    ----------
    weights : mapping signal name -> number or SISO system, or None
        Each weight stable (and, for the certificate to carry over to the plant, minimum phase).
    names : sequence of str
        The signals, in the plant's order.
    label : str
        Argument name for messages (``"W1"``, ``"W2"``).

    Returns
    -------
    control.StateSpace
        ``len(names)`` inputs and outputs named ``names``.
    """
    import control
    from scipy.linalg import block_diag

    weights = {} if weights is None else weights
    if not isinstance(weights, Mapping):
        raise FlexredTypeError(f"{label} must be a mapping signal name -> weight, got {type(weights).__name__}")
    unknown = [k for k in weights if k not in names]
    if unknown:
        raise FlexredValueError(f"{label} names signals {unknown} that the plant does not have; allowed: {list(names)}")
    blocks = [_siso_arrays(weights.get(name, 1.0), f"{label}[{name!r}]") for name in names]
    A = block_diag(*[b[0] for b in blocks]) if any(b[0].size for b in blocks) else np.zeros((0, 0))
    n = A.shape[0]
    B = np.zeros((n, len(names)))
    C = np.zeros((len(names), n))
    offset = 0
    for i, (a, b, c, _) in enumerate(blocks):
        k = a.shape[0]
        B[offset : offset + k, i : i + 1] = b
        C[i : i + 1, offset : offset + k] = c
        offset += k
    D = np.diag([float(b[3][0, 0]) for b in blocks])
    return control.ss(A, B, C, D, inputs=list(names), outputs=list(names))


def _named(plant: Any):
    """The plant as a control.StateSpace with its signal names (``u[i]``/``y[i]`` where it has none)."""
    import control

    A, B, C, D = (np.asarray(x, dtype=float) for x in system_arrays(plant, "plant"))
    inputs = getattr(plant, "input_labels", None) or getattr(plant, "inputs", None)
    outputs = getattr(plant, "output_labels", None) or getattr(plant, "outputs", None)
    inputs = (
        list(inputs)
        if isinstance(inputs, (list, tuple)) and len(inputs) == B.shape[1]
        else [f"u[{i}]" for i in range(B.shape[1])]
    )
    outputs = (
        list(outputs)
        if isinstance(outputs, (list, tuple)) and len(outputs) == C.shape[0]
        else [f"y[{i}]" for i in range(C.shape[0])]
    )
    return control.ss(A, B, C, D, inputs=inputs, outputs=outputs)


def shaped_plant(plant: Any, W1: Mapping[str, Any] | None = None, W2: Mapping[str, Any] | None = None):
    """:math:`G_s = W_2 G W_1` with the plant's signal names (``control.StateSpace``; states: the
    input weights', the plant's, the output weights', in this order)."""
    import control

    G = _named(plant)
    w1 = diagonal_weight(W1, G.input_labels, "W1")
    w2 = diagonal_weight(W2, G.output_labels, "W2")
    shaped = control.series(w1, G, w2)
    return control.ss(shaped.A, shaped.B, shaped.C, shaped.D, inputs=G.input_labels, outputs=G.output_labels)


@dataclass(frozen=True, eq=False)
class LoopShapingDesign:
    r"""An H∞ loop-shaping design (positive feedback ``u = K y``).

    Attributes
    ----------
    controller : control.StateSpace
        :math:`K = W_1 K_\infty W_2`: inputs the plant's outputs, outputs the plant's inputs.
    shaped_controller : control.StateSpace
        :math:`K_\infty` for the shaped plant.
    shaped_plant : control.StateSpace
        :math:`G_s = W_2 G W_1`.
    W1, W2 : control.StateSpace
        The diagonal input and output weights.
    gamma_min, gamma : float
        :math:`\gamma_{\min} = 1/b_{\mathrm{opt}}(G_s)` and the design's :math:`\gamma`.
    optimal_margin : float
        :math:`b_{\mathrm{opt}}(G_s)`.
    margin : float
        :math:`b(G_s, K_\infty)`, computed independently (H∞ norm of the four-block transfer
        function); :math:`\ge 1/\gamma`.
    """

    controller: Any
    shaped_controller: Any
    shaped_plant: Any
    W1: Any
    W2: Any
    gamma_min: float
    gamma: float
    optimal_margin: float
    margin: float


def _central_controller(A, B, C, D, X, Z, gamma: float):
    """(A_K, B_K, C_K, D_K) of the central controller (module docstring)."""
    n = A.shape[0]
    S = np.eye(B.shape[1]) + D.T @ D
    F = -np.linalg.solve(S, D.T @ C + B.T @ X)
    L = (1.0 - gamma**2) * np.eye(n) + X @ Z
    gain = gamma**2 * np.linalg.solve(L.T, Z @ C.T)
    return A + B @ F + gain @ (C + D @ F), gain, B.T @ X, -D.T


def loop_shaping_design(
    plant: Any, *, W1: Mapping[str, Any] | None = None, W2: Mapping[str, Any] | None = None, gamma_factor: float = 1.1
) -> LoopShapingDesign:
    r"""The McFarlane-Glover loop-shaping controller of ``plant`` with weights named by signal.

    Parameters
    ----------
    plant : control.StateSpace, SecondOrderModel, ReductionResult or tuple (A, B, C, D)
        Continuous-time plant (a reduced model, typically), p outputs, m inputs; ``(A, B)``
        stabilizable and ``(C, A)`` detectable after shaping. Any pole location: rigid-body
        and undamped poles need no shift.
    W1 : mapping input name -> weight, optional
        Input (pre-compensator) weights: numbers or stable SISO systems (e.g. :func:`roll_off`
        per torque); identity for inputs not named.
    W2 : mapping output name -> weight, optional
        Output weights.
    gamma_factor : float
        :math:`\gamma / \gamma_{\min} > 1` (default 1.1: a margin within 10 % of the optimum).

    Returns
    -------
    LoopShapingDesign

    Raises
    ------
    FlexredValueError
        ``gamma_factor`` not > 1, a weight naming an unknown signal, an unstable weight; the
        shaped plant not stabilizable/detectable (:class:`~flexred.models.errors.StabilityError`,
        naming the modes); the achieved margin below ``1/gamma`` (a numerical failure, said so).

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.loopshape import loop_shaping_design
    >>> design = loop_shaping_design(control.tf([1.0], [1.0, 0.0, 0.0]), gamma_factor=1.05)   # 1/s²
    >>> round(design.gamma_min, 6), bool(design.margin >= 1 / design.gamma)
    (2.613126, True)
    """
    import control

    from flexred.reduction.algorithms.gap import stability_margin
    from flexred.reduction.reductors.ncf import normalized_coprime_factors

    if not (isinstance(gamma_factor, (int, float)) and np.isfinite(gamma_factor) and gamma_factor > 1):
        raise FlexredValueError(f"gamma_factor must be a finite number > 1, got gamma_factor={gamma_factor!r}")
    Gs = shaped_plant(plant, W1, W2)
    ncf = normalized_coprime_factors(Gs, "shaped plant")
    lam = max(float(np.linalg.eigvals(ncf.X @ ncf.Z).real.max()), 0.0)
    gamma_min = float(np.sqrt(1.0 + lam))
    gamma = float(gamma_factor) * gamma_min
    AK, BK, CK, DK = _central_controller(ncf.A, ncf.B, ncf.C, ncf.D, ncf.X, ncf.Z, gamma)
    K_inf = control.ss(AK, BK, CK, DK, inputs=Gs.output_labels, outputs=Gs.input_labels)
    margin = stability_margin(Gs, K_inf)
    if not margin.internally_stable or margin.value < (1.0 / gamma) * (1.0 - 1e-6):
        raise FlexredValueError(
            f"the central controller at gamma = {gamma:.6g} (gamma_min = {gamma_min:.6g}) reaches "
            f"b = {margin.value:.6g} < 1/gamma = {1 / gamma:.6g}: {margin.reason}; the Riccati solutions are "
            "too ill-conditioned at this gamma_factor (try a larger one)"
        )
    w1 = diagonal_weight(W1, Gs.input_labels, "W1")
    w2 = diagonal_weight(W2, Gs.output_labels, "W2")
    K = control.series(w2, K_inf, w1)
    K = control.ss(K.A, K.B, K.C, K.D, inputs=Gs.output_labels, outputs=Gs.input_labels)
    return LoopShapingDesign(
        controller=K,
        shaped_controller=K_inf,
        shaped_plant=Gs,
        W1=w1,
        W2=w2,
        gamma_min=gamma_min,
        gamma=gamma,
        optimal_margin=1.0 / gamma_min,
        margin=float(margin.value),
    )
