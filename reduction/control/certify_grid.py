r"""Certificates of a closed-loop grid (``flexred closedloop``): per configuration (ν-gap) and over the box.

Two statements, both for every *frozen* angle (not for a time-varying θ(t): the nonlinear slew checks motion):

* **per configuration** (Vinnicombe's ν-gap theorem, :mod:`flexred.reduction.robust_certificate`):
  :math:`b(G_r, K) > \delta_\nu(G, G_r)` proves that ``K`` stabilizes the full model at that grid point.
  ``loopshape``: on the shaped plant, :math:`b(G_{s,r}, K_\infty) > \delta_\nu(G_s, G_{s,r})` (``W_1``
  stable and minimum phase, so it is the plant's loop). ``lqg``: on the plant from the torques to
  the sensors. ``dlqg`` and ``mpc`` (its unconstrained linear law, the one certified): the plant
  and the reduced model sampled with a zero-order hold at ``dt``, then all three (plants and the
  discrete controller) mapped to continuous time by the bilinear transform
  :math:`z = (1 + sT/2)/(1 - sT/2)` (``T = dt``), which maps the unit circle onto the imaginary axis and keeps
  H∞ norms, chordal distances and winding numbers, so :math:`b` and :math:`\delta_\nu` are the
  discrete ones (Vinnicombe 2001 defines the ν-gap of discrete systems on the unit circle); the statement is about
  the sampled-data loop at the sampling instants.
* **over the box** (:func:`flexred.reduction.box_certificate.certify_box`, continuous designs):
  the controller of each grid point's cell closed around the *full* linear model, interval
  enclosures of its affine form plus the small-gain theorem, bisected; modal damping through its
  rigorous per-cell bound. ``certified_fraction`` is the proven share of the box by measure. The
  sampled-data loops of ``dlqg`` / ``mpc`` (the MPC's unconstrained law: the constrained MPC while no
  bound is active) through :func:`flexred.reduction.sampled_certificate.certify_sampled_box` (the exact
  ZOH discretization, its change over a cell bounded, the discrete small-gain theorem).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredValueError

__all__ = ["GridCertificates", "bilinear_to_continuous", "grid_certificates"]


@dataclass(frozen=True, eq=False)
class GridCertificates:
    """What was proven for a closed-loop grid.

    Attributes
    ----------
    stability_margin, nu_gap, nu_gap_frequency : ndarray (N,)
        Per configuration ``b(G_r, K)``, ``δν(G, G_r)`` and the frequency of the worst chordal distance.
    certified : ndarray of bool (N,)
        ``b > δν`` per configuration.
    box : BoxCertificate or None
        The box certificate (None where it does not apply, see ``box_note``).
    box_note : str
    on : str
        Which pair the ν-gap certificate is on.
    reasons : tuple of str
        Per configuration, why it is (not) certified.
    sampled : bool
        The box certificate is the sampled-data one (``dlqg``, ``mpc``: :mod:`flexred.reduction.sampled_certificate`).
    """

    stability_margin: np.ndarray
    nu_gap: np.ndarray
    nu_gap_frequency: np.ndarray
    certified: np.ndarray
    box: object
    box_note: str
    on: str
    reasons: tuple = ()
    sampled: bool = False  # the box certificate is the sampled-data one (dlqg, mpc)

    def summary(self) -> dict:
        computed = np.isfinite(self.nu_gap) & np.isfinite(self.stability_margin)
        worst = int(np.nanargmax(np.where(computed, self.nu_gap, -1.0))) if computed.any() else None
        fraction = None if self.box is None else float(self.box.certified_fraction)
        value = lambda x, f: float(f(x[computed])) if computed.any() else None  # noqa: E731
        theorem = (
            "per configuration: Vinnicombe's nu-gap theorem, b(G_r, K) > delta_nu(G, G_r) => K stabilizes G ("
            + self.on
            + "); over the box: "
            + (
                "certify_box (interval enclosures of the full model's affine form + small-gain theorem "
                "around the loop at each cell's centre"
                if not self.sampled
                else "certify_sampled_box (the sampled-data loop at each frozen angle is exactly the discrete loop of "
                "the ZOH discretization exp(A dt); its change over a cell bounded from interval enclosures of the full "
                "model's affine form through the logarithmic norm + the discrete small-gain theorem on the unit circle "
                "around the loop at each cell's centre"
            )
            + ", the controller of the cell's grid point). Both for every FROZEN "
            "angle, not for a time-varying theta(t) (the nonlinear slew checks motion)"
        )
        return {
            "certified_fraction": fraction,
            "box_statement": None if self.box is None else self.box.statement,
            "box_note": self.box_note,
            "min_stability_margin": value(self.stability_margin, np.min),
            "max_nu_gap": value(self.nu_gap, np.max),
            "worst_nu_gap_frequency": None if worst is None else float(self.nu_gap_frequency[worst]),
            "grid_certified_fraction": float(self.certified.mean()),
            "nu_gap_reaches_1": bool(computed.any() and self.nu_gap[computed].max() >= 1.0 - 1e-9),
            "not_computed": [r for r, ok in zip(self.reasons, computed) if not ok][:3],
            "uncertified_reasons": list(dict.fromkeys(r for r, ok in zip(self.reasons, self.certified) if not ok))[:3],
            "theorem": theorem,
            "controller_per_cell": "the controller designed at the cell's grid point (cells reach to the midpoints)",
        }


def bilinear_to_continuous(A, B, C, D, sample_time: float | None = None):
    r"""The continuous system :math:`G_c(s) = G_d((1 + s)/(1 - s))` of a discrete one.

    :math:`A_c = (A + I)^{-1}(A - I)`, :math:`B_c = \sqrt2 (A + I)^{-1} B`, :math:`C_c = \sqrt2\, C (A + I)^{-1}`,
    :math:`D_c = D - C (A + I)^{-1} B`. With ``sample_time`` T: Tustin's
    :math:`z = (1 + sT/2)/(1 - sT/2)`, the same system with its frequency scaled by 2/T (``A_c``, ``B_c``
    divided by T/2); ν-gaps and stability margins do not change with that scaling, the conditioning
    of the Riccati equations does (the poles keep their continuous-time size).

    Raises
    ------
    FlexredValueError
        A pole at ``z = -1`` (no bilinear image).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return A, B, C, D
    Ai = A + np.eye(n)
    if np.linalg.cond(Ai) > 1e12:
        raise FlexredValueError("the discrete system has a pole at z = -1: the bilinear transform has no image of it")
    inv_B = np.linalg.solve(Ai, B)
    scale = 1.0 if sample_time is None else 2.0 / float(sample_time)
    return (
        scale * np.linalg.solve(Ai, A - np.eye(n)),
        scale * math.sqrt(2) * inv_B,
        math.sqrt(2) * np.linalg.solve(Ai.T, C.T).T,
        D - C @ inv_B,
    )


def _ss(A, B, C, D, inputs, outputs):
    import control

    return control.ss(A, B, C, D, inputs=list(inputs), outputs=list(outputs))


def _discrete_pair(plant, dt: float):
    from flexred.reduction.control.design import discretize

    Ad, Bd = discretize(np.asarray(plant.A), np.asarray(plant.B), dt)
    return bilinear_to_continuous(Ad, Bd, np.asarray(plant.C), np.asarray(plant.D), dt)


def _configuration_certificate(grid, cfg, full_model):
    from flexred.reduction.control.loopshape_grid import sensor_plant
    from flexred.reduction.robust_certificate import certify_configuration

    if cfg.certificate is not None:
        return cfg.certificate
    sensors, ctrl = cfg.controller.inputs, cfg.controller
    G = sensor_plant(full_model.to_statespace(), sensors)
    Gr = sensor_plant(cfg.reduced, sensors)
    if grid.dt is None:
        K = _ss(ctrl.A, ctrl.B, ctrl.C, ctrl.D, sensors, ctrl.outputs)
        return certify_configuration(G, Gr, K)
    inputs = [str(u) for u in G.input_labels]
    order = [list(ctrl.outputs).index(u) for u in inputs]
    Gc = _ss(*_discrete_pair(G, grid.dt), inputs, sensors)
    Grc = _ss(*_discrete_pair(Gr, grid.dt), inputs, sensors)
    Kc = _ss(*bilinear_to_continuous(ctrl.A, ctrl.B, ctrl.C[order], ctrl.D[order], grid.dt), sensors, inputs)
    return certify_configuration(Gc, Grc, Kc)


def _checked_certificate(grid, cfg, full_model):
    """:func:`_configuration_certificate`, or -- where the ν-gap or the margin cannot be computed (a
    Riccati equation of a normalized coprime factorization fails, the winding number is undecidable at
    the tolerance) -- an uncertified one with NaN values and the reason (never a guess)."""
    from flexred.errors import FlexredError
    from flexred.reduction.robust_certificate import ConfigurationCertificate

    try:
        return _configuration_certificate(grid, cfg, full_model)
    except FlexredError as exc:
        return ConfigurationCertificate(math.nan, math.nan, math.nan, False, 0.0, f"not certified: {exc}")


def _affine_full(grid, model, fixed_deg: dict):
    """The full model's affine form in the swept angle and the modal damping ratio (None: none)."""
    from flexred.models.arm.model import ArmModel

    others = {k: float(np.radians(v)) for k, v in fixed_deg.items()}
    damping = grid.damping
    if isinstance(model, ArmModel):
        damping = model.damping
        base = model if damping is None or damping.kind == "rayleigh" else model.with_damping(None)
        affine = base.affine_form((grid.axis,), fixed=others)
    else:
        import dataclasses

        from flexred.codegen.affine import affine_decomposition
        from flexred.reduction.sweep.api import default_parameters
        from flexred import codegen

        params = default_parameters(codegen.load(model))
        affine = affine_decomposition(model, (grid.axis,), params, fixed=others)
        if damping is not None and damping.kind == "rayleigh":  # D = alpha M + beta K, affine term by term
            affine = dataclasses.replace(
                affine, D=damping.alpha * np.asarray(affine.M) + damping.beta * np.asarray(affine.K)
            )
    if damping is not None and damping.kind == "modal":
        if len(set(damping.ratios)) != 1:
            raise FlexredValueError(
                "the box certificate covers modal damping with one ratio for every flexible mode; "
                f"got ratios {list(damping.ratios)}"
            )
        return affine, float(damping.ratios[0])
    return affine, None


def _embedded(controller, outputs):
    """The controller as (A, B, C, D) reading every output of the affine model (zeros for the unmeasured)."""
    cols = [list(outputs).index(s) for s in controller.inputs]
    B = np.zeros((controller.A.shape[0], len(outputs)))
    D = np.zeros((controller.C.shape[0], len(outputs)))
    B[:, cols], D[:, cols] = controller.B, controller.D
    return controller.A, B, controller.C, D


def grid_certificates(grid, model, fixed_deg, full_models, *, max_depth: int = 5) -> GridCertificates:
    """The certificates of ``grid`` (a :class:`~flexred.reduction.control.grid.GridResult`).

    Parameters
    ----------
    grid : GridResult
    model : str or ArmModel
        The model the grid was made on (a built-in name: its damping is ``grid.damping``).
    fixed_deg : mapping
        The angles not swept [deg].
    full_models : sequence of SecondOrderModel
        The full (servoed) model at each configuration (as closed in the grid).
    max_depth : int
        Bisections of a cell of the box certificate.
    """
    certs = [_checked_certificate(grid, c, m) for c, m in zip(grid.configurations, full_models)]
    on = {
        "loopshape": "on the shaped plant G_s = G W1: b(G_s,r, K_inf) > delta_nu(G_s, G_s,r)",
        "lqg": "on the plant from the torques to the sensors: b(G_r, K) > delta_nu(G, G_r)",
    }.get(
        grid.design,
        "on the plants sampled (zero-order hold at dt) and mapped with the controller to continuous time by "
        "Tustin's bilinear transform z = (1 + s dt/2)/(1 - s dt/2) (the sampled-data loop at the sampling instants)"
        + ("; the MPC's unconstrained linear law is certified" if grid.design == "mpc" else ""),
    )
    box, note = None, ""
    try:
        box = _box(grid, model, fixed_deg, max_depth)
        note = ("certify_box" if grid.dt is None else "certify_sampled_box (zero-order hold, sampled measurements)") + (
            " on the full linear model" + ("" if grid.servo is None else " with the servo")
        )
    except FlexredValueError as exc:
        note = f"not computed: {exc}"
    return GridCertificates(
        stability_margin=np.array([c.stability_margin for c in certs]),
        nu_gap=np.array([c.nu_gap for c in certs]),
        nu_gap_frequency=np.array([c.nu_gap_frequency for c in certs]),
        certified=np.array([c.certified for c in certs]),
        box=box,
        box_note=note,
        on=on,
        reasons=tuple(c.reason for c in certs),
        sampled=grid.dt is not None,
    )


def _box(grid, model, fixed_deg, max_depth):
    from functools import partial

    from flexred.reduction.box_certificate import certify_box
    from flexred.reduction.control.design import servo_columns
    from flexred.reduction.sampled_certificate import certify_sampled_box

    affine, zeta = _affine_full(grid, model, fixed_deg)
    stiffness = damping = None
    if grid.servo is not None:
        from types import SimpleNamespace

        B = np.asarray(affine.B, dtype=float)
        Bs = B[:, servo_columns(SimpleNamespace(B=B, coordinates=tuple(affine.coordinates)), grid.servo)]
        stiffness, damping = grid.servo.kp * Bs @ Bs.T, grid.servo.kd * Bs @ Bs.T
    outputs = tuple(affine.outputs)[: np.asarray(affine.C).shape[1]]  # the position outputs (the box's measurement)
    controllers = [_embedded(c.controller, outputs) for c in grid.configurations]
    grid_deg = grid.angles_deg[:, grid.angle_names.index(grid.axis)]
    prove = certify_box if grid.dt is None else partial(certify_sampled_box, dt=grid.dt)
    return prove(
        affine,
        controllers,
        angle=grid.axis,
        grid_deg=grid_deg,
        stiffness=stiffness,
        damping=damping,
        max_depth=max_depth,
        modal_damping=zeta,
    )
