"""``--design loopshape`` of ``flexred closedloop``: H∞ loop shaping on the reduced *shaped* plant.

At each configuration (the controller of a cell is the one designed at its grid point):

1. the plant from the torques to the measured outputs (``weights.sensors``), ``G``, is shaped with
   a roll-off weight on every torque, :math:`W_1 = \\mathrm{diag}(g_j\\, \\omega_b^2/(s^2 + \\sqrt2 \\omega_b s + \\omega_b^2))`
   (:func:`flexred.reduction.loopshape.roll_off`; ``W2 = I``): :math:`G_s = G W_1`;
2. :math:`G_s` is reduced by balanced truncation of its normalized coprime factors (``ncf_bt``) to
   ``order`` plant states plus the weights' states (``order + 2 m`` for second-order roll-offs);
3. the McFarlane-Glover central controller :math:`K_\\infty` of the reduced shaped plant at
   :math:`\\gamma = \\text{gamma\\_factor}\\,\\gamma_{\\min}` (:func:`~flexred.reduction.loopshape.loop_shaping_design`);
4. the plant's controller :math:`K = W_1 K_\\infty` (positive feedback ``u = K y``, strictly proper);
5. its per-configuration certificate on the shaped plant, :math:`b(G_{s,r}, K_\\infty) > \\delta_\\nu(G_s, G_{s,r})`
   (:func:`flexred.reduction.robust_certificate.certify_configuration`).

Defaults (:class:`ShapingWeights`): roll-off at ``ω_b = 8`` rad per time unit (at the first flexible
mode of the radial arm, ω ≈ 8.3 in normalized time, so the controller still acts on it and damps the
slew's vibration), gain ``g = 1.5`` on every torque, ``gamma_factor = 1.1``: measured on the radial
arm with ζ = 0.01 (docs/robust.md) -- lower gains or roll-offs (``g = 0.3``, ``ω_b = 3``) certify as
well but leave the slew's tip vibration above the settling criterion within the default 25 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from flexred.models.errors import FlexredValueError

__all__ = ["ShapingWeights", "LoopShapeConfiguration", "design_loopshape"]


@dataclass(frozen=True)
class ShapingWeights:
    """The loop-shaping weights: a roll-off on every torque, its gain per torque name.

    Attributes
    ----------
    bandwidth : float
        Roll-off frequency ``ω_b > 0`` [rad / time unit of the model].
    gain : float
        Gain ``g > 0`` of every torque's weight (``gains`` overrides it by name).
    gains : mapping str -> float
        Per torque (input name) gain, > 0.
    roll_off_order : {1, 2}
    gamma_factor : float
        ``γ / γ_min > 1``.
    """

    bandwidth: float = 8.0
    gain: float = 1.5
    gains: Mapping[str, float] = field(default_factory=dict)
    roll_off_order: int = 2
    gamma_factor: float = 1.1

    def __post_init__(self) -> None:
        for name in ("bandwidth", "gain", "gamma_factor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise FlexredValueError(f"{name} must be a finite number > 0, got {name}={value!r}")
        if self.gamma_factor <= 1:
            raise FlexredValueError(
                f"gamma_factor must be > 1 (gamma above gamma_min), got gamma_factor={self.gamma_factor!r}"
            )
        if self.roll_off_order not in (1, 2):
            raise FlexredValueError(f"roll_off_order must be 1 or 2, got {self.roll_off_order!r}")
        for key, value in dict(self.gains).items():
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise FlexredValueError(
                    f"gains[{key!r}] = {value!r}: a weight must be a finite gain > 0 (a zero weight removes the torque "
                    "from the shaped plant, which makes the loop-shaping problem ill-posed)"
                )
        object.__setattr__(self, "gains", dict(self.gains))

    def W1(self, inputs) -> dict:
        """``{torque: gain * roll_off(bandwidth, order)}`` for every input name."""
        from flexred.reduction.loopshape import roll_off

        unknown = sorted(set(self.gains) - set(inputs))
        if unknown:
            raise FlexredValueError(
                f"loop-shaping gains name {unknown}, which are not torques of the model; torques: {list(inputs)}"
            )
        return {u: float(self.gains.get(u, self.gain)) * roll_off(self.bandwidth, self.roll_off_order) for u in inputs}

    def as_dict(self) -> dict:
        return {
            "W1": f"gain * w_b^{self.roll_off_order} / (s + ...) roll-off on every torque",
            "bandwidth": self.bandwidth,
            "gain": self.gain,
            "gains": dict(self.gains),
            "roll_off_order": self.roll_off_order,
            "W2": "identity",
            "gamma_factor": self.gamma_factor,
        }


@dataclass(frozen=True, eq=False)
class LoopShapeConfiguration:
    """One configuration's loop-shaping design and its ν-gap certificate on the shaped plant."""

    controller: object  # Controller K = W1 K_inf
    reduced: object  # the reduced shaped plant G_s,r (control.StateSpace)
    shaped: object  # the full shaped plant G_s
    design: object  # LoopShapingDesign
    certificate: object  # ConfigurationCertificate (shaped pair, K_inf)
    gap_bound: float  # the a-priori NCF bound of the truncation


def sensor_plant(full, sensors):
    """``full`` (control.StateSpace) from its inputs to the outputs ``sensors`` only."""
    import control

    outputs = [str(s) for s in full.output_labels]
    rows = [outputs.index(s) for s in sensors]
    return control.ss(
        full.A,
        full.B,
        np.asarray(full.C)[rows],
        np.asarray(full.D)[rows],
        inputs=[str(u) for u in full.input_labels],
        outputs=list(sensors),
    )


def design_loopshape(full_model, method: str, order: int, weights, shaping: ShapingWeights) -> LoopShapeConfiguration:
    """The loop-shaping design of one configuration (module docstring).

    Parameters
    ----------
    full_model : SecondOrderModel
        The full linear model at the configuration (servoed if a servo is closed).
    method : str
        ``"ncf_bt"`` (the only reduction of the shaped plant with a gap bound and no shift).
    order : int
        Plant states of the reduced model; the weights' states come on top.
    weights : LQGWeights
        Its ``sensors`` are the measured outputs (the cost's weights are not used by the design).
    shaping : ShapingWeights

    Raises
    ------
    FlexredValueError
        Another method; a reduced order the shaped plant does not allow; an ill-posed shaped
        plant (not stabilizable or detectable, from :func:`loop_shaping_design`).
    """
    import control

    from flexred.reduction.control.design import Controller
    from flexred.reduction.loopshape import diagonal_weight, loop_shaping_design, shaped_plant
    from flexred.reduction.reductors.ncf import ncf_balanced_truncation
    from flexred.reduction.robust_certificate import certify_configuration

    from flexred.reduction.reductors.methods import method_info

    if not method_info(method).gap_bound:
        raise FlexredValueError(
            f"--design loopshape reduces the shaped plant by a method with an a-priori gap bound "
            f"(ncf_bt: no shift needed); got --method {method}"
        )
    G = sensor_plant(full_model.to_statespace(), weights.sensors)
    W1 = shaping.W1(G.input_labels)
    Gs = shaped_plant(G, W1)
    n_weights = Gs.nstates - G.nstates
    if not 1 <= order + n_weights < Gs.nstates:
        raise FlexredValueError(
            f"--order {order}: the shaped plant has {G.nstates} plant and {n_weights} weight states; "
            f"the reduced order must be 1..{G.nstates - 1} plant states"
        )
    result = ncf_balanced_truncation(Gs, order + n_weights)
    red = result.reduced
    Gsr = control.ss(red.A, red.B, red.C, red.D, inputs=list(Gs.input_labels), outputs=list(Gs.output_labels))
    design = loop_shaping_design(Gsr, gamma_factor=shaping.gamma_factor)
    w1 = diagonal_weight(W1, Gs.input_labels, "W1")
    K = control.series(design.shaped_controller, w1)
    controller = Controller(
        np.asarray(K.A),
        np.asarray(K.B),
        np.asarray(K.C),
        np.asarray(K.D),
        None,
        tuple(weights.sensors),
        tuple(str(u) for u in Gs.input_labels),
        "loopshape",
        weights,
    )
    certificate = certify_configuration(Gs, Gsr, design.shaped_controller)
    return LoopShapeConfiguration(controller, Gsr, Gs, design, certificate, float(result.gap_bound))
