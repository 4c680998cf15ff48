r"""Build a parametric reduced model over a box of joint angles, and validate it between grid points.

``method="global"`` (default, chosen by measurement in benchmarks/lpv.py and docs/lpv.md): one
global basis ``V`` for the whole box, from the SVD of the local second-order balanced bases at
greedily chosen sample configurations (Panzer, Mohring, Eid & Lohmann 2010; the greedy choice of
Benner, Gugercin & Willcox 2015, sec. 5), projected onto the exact affine decomposition
``M(θ) = Σ f_k(θ) M_k`` (:mod:`flexred.codegen.affine`). ``method="aligned"``: local bases aligned
to a reference and interpolated on the matrix manifolds
(:mod:`flexred.reduction.parametric.interpolated`).

The greedy loop: start from the grid point nearest the centre; build ``V``; evaluate the error at
every grid candidate and at held-out *check* configurations (random, never used in building);
add the candidate with the largest error; stop when the check error meets ``tol`` (or, at a
fixed order without ``tol``, when it has not improved for ``patience`` steps, keeping the best
basis seen). The reported validation uses a third, denser random set.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np

from flexred.codegen.affine import AffineModel
from flexred.codegen.affine_arm import DAMPING_FIT_RTOL
from flexred.errors import DampingFitError, FlexredTypeError, FlexredValueError, ToleranceNotMetError
from flexred.reduction.algorithms.projection import project_second_order
from flexred.reduction.parametric.box import AngleBox
from flexred.reduction.parametric.gravity import GRAVITY_FIT_RTOL
from flexred.reduction.parametric.large_estimate import NOT_APPLICABLE, estimate_report
from flexred.reduction.parametric.interpolated import InterpolatedROM, build_interpolated, multilinear_weights
from flexred.reduction.parametric.local import (
    full_state_matrices,
    galerkin_state_matrices,
    local_basis,
    relative_hinf_error,
    rigid_subspace,
)
from flexred.reduction.parametric.rom import ParametricROM

__all__ = [
    "model_for_box",
    "fe_arm_model",
    "BUILTIN_MODELS",
    "DampingFitError",
    "ValidationReport",
    "ParametricBuild",
    "build_parametric",
    "global_basis",
    "project",
    "METHODS",
    "ToleranceNotMetError",
]

#: Ways to consistent coordinates.
METHODS = ("global", "aligned")


@dataclass(frozen=True, eq=False)
class ValidationReport:
    """Errors of a parametric model at held-out random configurations, beside the two references.

    Attributes
    ----------
    theta : ndarray (N_v, n_a)
        Validation configurations [rad] (random in the box, never used in building).
    parametric, local, elementwise : ndarray (N_v,)
        Relative shifted H∞ errors (on ``Re s = shift``) of the parametric model, of local
        reductions of the same order at the same configurations, and of element-wise
        (multilinear) interpolation of independent per-configuration models on the box grid.
    parametric_step, local_step, elementwise_step : ndarray (N_v,) or None
        Relative step errors on ``[0, horizon]``.
    order, method, shift, horizon, build_time, samples, history
        Order (first-order states), ``"global"``/``"aligned"``, shift ``a``, horizon ``T``, build
        time [s], the sample configurations used [rad], max check error after each greedy step.
    damping : dict or None
        How the model's damping was made (an arm's: exact Rayleigh, or the modal fit with its
        measured error; :class:`flexred.codegen.affine_arm.DampingAccount`).
    gravity : dict or None
        A gravity-loaded arm: what the model is of (deviations from the static equilibrium), how
        ``M``, ``K``, ``e*``, ``τ*`` were made and their measured fit errors, and the open loop's
        stability over the box (:func:`flexred.reduction.parametric.gravity.check_gravity_build`).
    error_estimate : dict
        The large route's estimate of what the local bases' modal pre-truncation dropped, over the
        validation configurations, beside the measured errors; ``{"applies": False, ...}`` on the dense
        route (:func:`flexred.reduction.parametric.large_estimate.estimate_report`).
    """

    theta: np.ndarray
    parametric: np.ndarray
    local: np.ndarray
    elementwise: np.ndarray
    parametric_step: np.ndarray | None
    local_step: np.ndarray | None
    elementwise_step: np.ndarray | None
    order: int
    method: str
    shift: float
    horizon: float
    build_time: float
    samples: np.ndarray
    history: tuple[float, ...]
    angle_names: tuple[str, ...] = ()
    damping: dict | None = None
    gravity: dict | None = None
    error_estimate: dict | None = None

    def summary(self) -> dict:
        """JSON-ready summary (the CLI's validation report)."""
        mx = lambda a: None if a is None else float(np.max(a))  # noqa: E731
        return {
            "order": self.order,
            "method": self.method,
            "shift": self.shift,
            "horizon": self.horizon,
            "error_measure": "relative H-infinity error on Re s = shift",
            "n_validation": int(self.theta.shape[0]),
            "max_validation_error": mx(self.parametric),
            "max_local_error": mx(self.local),
            "max_elementwise_error": mx(self.elementwise),
            "ratio_to_local": mx(self.parametric) / max(mx(self.local), 1e-300),
            "max_validation_step_error": mx(self.parametric_step),
            "max_local_step_error": mx(self.local_step),
            "max_elementwise_step_error": mx(self.elementwise_step),
            "build_time_s": self.build_time,
            "n_samples": int(self.samples.shape[0]),
            "samples_deg": np.degrees(self.samples).round(6).tolist(),
            "angle_names": list(self.angle_names),
            "greedy_history": list(self.history),
            **({} if self.damping is None else {"damping": dict(self.damping)}),
            **({} if self.gravity is None else {"gravity": dict(self.gravity)}),
            "error_estimate": dict(self.error_estimate or NOT_APPLICABLE),
        }


@dataclass(frozen=True, eq=False)
class ParametricBuild:
    """What :func:`build_parametric` returns: the model and its validation."""

    rom: ParametricROM | InterpolatedROM
    report: ValidationReport


def global_basis(rigid: np.ndarray, bases, k: int, weighting: str = "hsv") -> np.ndarray:
    """Orthonormal ``V (n, k) = [R, U_{k - n_r}]`` from the local bases.

    ``R``: the rigid subspace; ``U``: leading left singular vectors of the local flexible
    directions (weighted by their position Hankel singular values, normalized per sample, for
    ``weighting="hsv"``), with the rigid directions projected out.
    """
    nr = rigid.shape[1]
    cols = []
    for b in bases:
        F = b.W[:, b.n_rigid :]
        F = F / np.linalg.norm(F, axis=0, keepdims=True)
        if weighting == "hsv" and b.sigma.size:
            F = F * (b.sigma / b.sigma[0])[None, :]
        cols.append(F)
    F = np.hstack(cols) if cols else np.zeros((rigid.shape[0], 0))
    F = F - rigid @ (rigid.T @ F)
    U, s, _ = np.linalg.svd(F, full_matrices=False)
    need = k - nr
    if need > int(np.count_nonzero(s > 1e-12 * (s[0] if s.size else 1.0))):
        raise FlexredValueError(f"the local bases span fewer than {need} flexible directions")
    return np.hstack([rigid, U[:, :need]])


def project(model: AffineModel, V: np.ndarray, box: AngleBox, n_rigid: int, shift: float, info: dict) -> ParametricROM:
    """The Galerkin projection of the affine model with ``V`` (term by term) as a :class:`ParametricROM`."""
    red = project_second_order(V, M=model.M, K=model.K, D=model.D, B=model.B, C=model.C, C_velocity=model.C_velocity)
    K = np.array(red.K)
    if n_rigid:
        resid = np.abs(K[:, :n_rigid, :]).max()
        scale = max(np.abs(K).max(), np.finfo(float).tiny)
        if resid > 1e-9 * scale:  # internal: R was computed as the common null space
            raise RuntimeError(f"rigid columns of V are not null vectors of every K_k ({resid / scale:.3g})")
        K[:, :n_rigid, :] = 0.0
        K[:, :, :n_rigid] = 0.0
    r = V.shape[1]
    coords = tuple(f"rigid{i + 1}" for i in range(n_rigid)) + tuple(f"xi{i + 1}" for i in range(r - n_rigid))
    if model.damping is not None:
        info = dict(info, damping=model.damping)
    return ParametricROM(
        basis=model.basis,
        M=red.M,
        K=K,
        D=red.D,
        B=red.B,
        C=red.C,
        projection=V,
        box=box,
        n_rigid=n_rigid,
        coordinates=coords,
        inputs=model.inputs,
        outputs=model.outputs,
        shift=shift,
        method="global",
        model=f"{model.name}: {model.description}",
        info=json.dumps(info),
        C_velocity=red.C_velocity,
        full_coordinates=model.coordinates,
        units=None if model.units is None else dict(model.units),
        equilibrium=model.equilibrium,
    )


class _Errors:
    """Full models and their shifted norms at a set of configurations (cached)."""

    def __init__(self, model: AffineModel, theta: np.ndarray, shift: float):
        from flexred.reduction.parametric.local import zero_feedthrough
        from flexred.reduction.algorithms.metrics import shifted_hinf_error

        self.theta = theta
        self.full = full_state_matrices(model, theta)
        p, m = self.full[3].shape[1:]
        self.norms = np.array(
            [
                shifted_hinf_error(tuple(x[i] for x in self.full), zero_feedthrough(p, m), shift)
                for i in range(theta.shape[0])
            ]
        )
        self.shift = shift

    def full_at(self, i):
        return tuple(x[i] for x in self.full)

    def of(self, state_matrices) -> np.ndarray:
        return np.array(
            [
                relative_hinf_error(self.full_at(i), tuple(x[i] for x in state_matrices), self.shift, self.norms[i])
                for i in range(self.theta.shape[0])
            ]
        )


#: The built-in model names :func:`model_for_box` takes.
BUILTIN_MODELS = ("radial", "tangential", "coupled", "fe_arm")


def model_for_box(
    model, box: AngleBox, params=None, *, fixed=None, damping_fit_tol=DAMPING_FIT_RTOL, gravity_fit_tol=GRAVITY_FIT_RTOL
) -> AffineModel:
    """The affine form of a model in the angles of ``box`` (checked).

    Parameters
    ----------
    model : str or ArmModel
        A built-in name (:data:`BUILTIN_MODELS`) or your own arm (:class:`~flexred.models.arm.ArmModel`,
        in its own angle names: ``box`` over e.g. ``q2``). An arm's affine terms become the model
        (:func:`flexred.codegen.affine_arm.affine_from_arm`), with its inputs, position and velocity
        outputs, units and damping: Rayleigh exactly, modal damping fitted over the box's grid and
        random points and measured at other random points of the box.
    box : AngleBox
    params : mapping, optional
        Parameter values (built-in models: the normalized parameters; an arm: default its defaults;
        ``fe_arm``: ``{"n_elements": N}``).
    fixed : mapping str -> float, optional
        Values [rad] of the model's other angles (default 0).
    damping_fit_tol : float or None
        An arm with modal damping: the largest accepted relative error of the damping fit
        (None: accept any; the error is still measured and reported).
    gravity_fit_tol : float or None
        A gravity-loaded arm: the largest accepted relative error of the affine fits of ``M``, ``K``, ``C``
        (when its equilibrium is rational in sin/cos θ) and of ``e*(θ)``, ``τ*(θ)``
        (:mod:`flexred.reduction.parametric.gravity`; the model is one of the deviations from the equilibrium).

    Raises
    ------
    FlexredTypeError
        ``model`` is neither a built-in name nor an ArmModel, ``box`` not an AngleBox.
    FlexredValueError
        A box angle that is not an angle of the model or that the model does not depend on (the
        message lists the angles it depends on), or a box wider than one turn.
    DampingFitError
        The modal-damping fit error exceeds ``damping_fit_tol``.
    GravityFitError
        A gravity-loaded arm's fit error exceeds ``gravity_fit_tol``.
    """
    from flexred.codegen.affine import affine_decomposition
    from flexred.models.arm.model import ArmModel

    if not isinstance(box, AngleBox):
        raise FlexredTypeError(f"box is a {type(box).__name__}; an AngleBox is required")
    if isinstance(model, ArmModel) and model.equilibrium is not None:  # deviations from the static equilibrium
        from flexred.reduction.parametric.gravity import gravity_model_for_box

        _check_box_angles(box, model.used_angles, f"the arm {model.name!r}")
        return gravity_model_for_box(
            model, box, params, fixed, damping_fit_tol=damping_fit_tol, fit_tol=gravity_fit_tol
        )
    if isinstance(model, ArmModel):
        return _arm_model_for_box(model, box, params, fixed, damping_fit_tol)
    if not isinstance(model, str):
        raise FlexredTypeError(
            f"model is a {type(model).__name__}; allowed: a built-in name {BUILTIN_MODELS} or an "
            "ArmModel (flexred.ArmModel)"
        )
    if model not in BUILTIN_MODELS:
        raise FlexredValueError(f"model = {model!r}; allowed: a built-in name {BUILTIN_MODELS} or an ArmModel")
    name = model
    if name == "fe_arm":
        return fe_arm_model(box, **({} if params is None else dict(params)), fixed=fixed)
    if params is None:
        from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED as params
    full = affine_decomposition(name, ("theta1", "theta2", "theta3"), params, check=0)
    used = tuple(
        a
        for i, a in enumerate(full.angle_names)
        if full.basis.cos_powers[:, i].any()
        or full.basis.sin_powers[:, i].any()
        or full.basis.den_cos_powers[..., i].any()
        or full.basis.den_sin_powers[..., i].any()
    )
    _check_box_angles(box, used, f"the {name} model")
    return _with_normalized_units(affine_decomposition(name, box.names, params, fixed=fixed))


def _with_normalized_units(model: AffineModel) -> AffineModel:
    """A built-in model with the report's normalized units (``units`` of the ``AffineModel``)."""
    import dataclasses

    from flexred.models.manipulator.arms import normalized_units

    u = normalized_units(model.coordinates, model.outputs)
    return dataclasses.replace(
        model,
        units={
            "time": u["time"],
            "coordinates": [u["coordinates"][c] for c in model.coordinates],
            "inputs": [u["inputs"]] * len(model.inputs),
            "outputs": [u["outputs"][o] for o in model.outputs],
        },
    )


def _check_box_angles(box: AngleBox, used, what: str) -> None:
    bad = [a for a in box.names if a not in used]
    if bad:
        raise FlexredValueError(f"angle box {bad}: {what} depends on the angles {list(used)} only")
    for a, lo, hi in zip(box.names, box.lower, box.upper):
        if hi - lo > 2 * np.pi + 1e-12:
            raise FlexredValueError(
                f"angle {a}: the box [{np.degrees(lo):g}, {np.degrees(hi):g}] deg spans more than one turn (360 deg)"
            )


#: Random configurations of the box where an arm's modal damping is fitted (beside the grid) and measured.
DAMPING_FIT_RANDOM, DAMPING_CHECK_RANDOM = 32, 64


def _arm_model_for_box(arm, box: AngleBox, params, fixed, damping_fit_tol) -> AffineModel:
    from flexred.codegen.affine_arm import affine_from_arm

    _check_box_angles(box, arm.used_angles, f"the arm {arm.name!r}")
    fit = np.vstack([box.grid(), box.random(DAMPING_FIT_RANDOM, 101)])
    return affine_from_arm(
        arm,
        box.names,
        params=params,
        fixed=fixed,
        fit_theta=fit,
        check_theta=box.random(DAMPING_CHECK_RANDOM, 102),
        damping_fit_tol=damping_fit_tol,
    )


class _GridErrors:
    """As :class:`_Errors` for large models: modal responses on a frequency grid (undamped)."""

    def __init__(self, model: AffineModel, theta: np.ndarray, shift: float, n_rigid: int):
        from flexred.reduction.parametric.local import modal_response

        if model.D.any() or model.C_velocity.shape[1]:
            raise FlexredValueError(
                f"model {model.name!r}: the large-model error path is for undamped models with position outputs only"
            )
        self.theta = theta
        self.shift = shift
        self.responses = [modal_response(model, t, n_rigid) for t in theta]

    def of(self, state_matrices) -> np.ndarray:
        from flexred.reduction.parametric.local import relative_grid_error

        return np.array(
            [
                relative_grid_error(r, tuple(x[i] for x in state_matrices), self.shift)
                for i, r in enumerate(self.responses)
            ]
        )


def _errors(model, theta, shift, n_rigid):
    from flexred.reduction.parametric.local import LARGE_N

    if model.n <= LARGE_N:
        errors = _Errors(model, theta, shift)
        # a stiff spectrum (finite elements) makes AB13DD see the shifted rigid poles as lying on the
        # line (its rounding resolution grows with ||A||): use the frequency grid there as well
        if np.all(np.isfinite(errors.norms)):
            return errors
    return _GridErrors(model, theta, shift, n_rigid)


def _local(model, theta, k, shift, n_rigid, with_estimate=False):
    from flexred.reduction.parametric.local import LARGE_N, local_basis_large

    if model.n > LARGE_N:
        return local_basis_large(model, theta, k, shift, n_rigid, with_estimate=with_estimate)
    return local_basis(model, theta, k, shift, n_rigid)


def fe_arm_model(box: AngleBox, n_elements: int = 10, fixed=None) -> AffineModel:
    """The finite-element two-link arm (``flexred.models.examples.fe_arm``) in affine form.

    Position outputs only (``theta1, theta2, tip1, tip2``); it depends on ``theta2`` only.

    Raises
    ------
    FlexredValueError
        The installed flexred has no finite-element arm, or a box angle other than ``theta2``.
    """
    from flexred.codegen.affine import affine_from_terms

    try:
        from flexred.models.examples.fe_arm import fe_arm
    except ImportError as exc:
        raise FlexredValueError(f"model 'fe_arm' is not available in this installation ({exc})") from exc
    if tuple(box.names) != ("theta2",):
        raise FlexredValueError(f"angle box {list(box.names)}: the fe_arm model depends on the angles ['theta2'] only")
    arm = fe_arm(n_elements)
    p = len(arm.C_terms[0][1])
    return affine_from_terms(
        list(box.names),
        all_angles=arm.angles,
        M_terms=arm.M_terms,
        K_terms=arm.K_terms,
        D_terms=arm.D_terms,
        B=arm.B,
        C_terms=arm.C_terms,
        fixed=fixed,
        coordinates=arm.coordinates,
        inputs=arm.inputs,
        outputs=arm.outputs[:p],
        name="fe_arm",
        description=f"{n_elements} elements per link, n = {len(arm.coordinates)}",
    )


def _is_arm(model) -> bool:
    """Whether ``model`` is an ArmModel (without importing sympy: an arm exists only once its module is imported)."""
    import sys

    module = sys.modules.get("flexred.models.arm.model")  # not the package: its lazy attribute imports sympy
    return module is not None and isinstance(model, module.ArmModel)


def _check_model_box(model: AffineModel, box: AngleBox):
    if not isinstance(model, AffineModel):
        raise FlexredTypeError(
            f"model is a {type(model).__name__}; allowed: an AffineModel "
            f"(flexred.codegen.affine.affine_decomposition), an ArmModel or a name {BUILTIN_MODELS}"
        )
    if not isinstance(box, AngleBox):
        raise FlexredTypeError(f"box is a {type(box).__name__}; an AngleBox is required")
    if tuple(box.names) != tuple(model.angle_names):
        raise FlexredValueError(
            f"box angles {list(box.names)} differ from the model's angles {list(model.angle_names)}"
        )


def _greedy(model, box, k, shift, rigid, tol, check, cands, cand_err, patience, max_samples, weighting, log):
    cand_theta = cands.theta
    bases: dict[int, object] = {}
    ref = int(np.argmin(np.linalg.norm(cand_theta - box.center(), axis=1)))
    samples = [ref]
    best = (np.inf, None, None)
    history = []
    stale = 0
    nr = rigid.shape[1]
    while True:
        for i in samples:
            if i not in bases:
                bases[i] = _local(model, cand_theta[i], k, shift, nr)
        V = global_basis(rigid, [bases[i] for i in samples], k, weighting)
        rom = project(model, V, box, nr, shift, {})
        err_check = check.of(rom.state_matrices(check.theta))
        history.append(float(err_check.max()))
        if not np.isfinite(history[-1]):
            raise FlexredValueError(
                f"order {2 * k}: the error at the check configurations is not finite "
                f"({history[-1]}); a pole of the error system lies on Re s = {shift}"
            )
        log(f"  order {2 * k}: {len(samples)} samples, max check error {history[-1]:.3g}")
        if history[-1] < best[0] * (1 - 1e-3):
            best, stale = (history[-1], V, list(samples)), 0
        else:
            stale += 1
        if tol is not None and history[-1] <= tol:
            break
        if stale >= patience or len(samples) >= max_samples:
            break
        err_cand = cands.of(rom.state_matrices(cand_theta))
        err_cand[samples] = -np.inf
        nxt = int(np.argmax(err_cand))
        if not np.isfinite(err_cand[nxt]):
            break
        samples.append(nxt)
    return best, history


def build_parametric(
    model,
    box: AngleBox,
    *,
    order: int | None = None,
    tol: float | None = None,
    shift: float = 0.2,
    method: str = "global",
    weighting: str = "hsv",
    n_check: int = 32,
    n_validation: int = 200,
    patience: int = 3,
    max_samples: int | None = None,
    horizon: float = 40.0,
    step_errors: bool = True,
    seed: int = 0,
    progress=None,
    params=None,
    fixed=None,
    damping_fit_tol: float | None = DAMPING_FIT_RTOL,
    gravity_fit_tol: float | None = GRAVITY_FIT_RTOL,
) -> ParametricBuild:
    r"""Build and validate a parametric reduced model of ``model`` over ``box``.

    Parameters
    ----------
    model : AffineModel, ArmModel or str
        The full model in affine form (:func:`flexred.codegen.affine.affine_decomposition`), or
        an arm or a built-in name, turned into it by :func:`model_for_box` (with ``params``,
        ``fixed``, ``damping_fit_tol`` and ``gravity_fit_tol``, used only then). A gravity-loaded arm
        gives the model of the deviations from its static equilibrium (docs/lpv.md, *Gravity*).
    box : AngleBox
        Angles (those of ``model``), bounds [rad] and the grid of candidate samples.
    order : int, optional
        First-order state count ``2 r`` (even, ``>= 2 n_rigid``, ``< 2 n``). Exactly one of
        ``order`` and ``tol`` is required.
    tol : float, optional
        Largest allowed relative shifted H∞ error at the held-out check configurations; the
        smallest order that meets it is taken.
    shift : float
        ``a > 0``: shift of the local balanced bases and of the error measure (1/time unit).
    method : {"global", "aligned"}
    weighting : {"hsv", "none"}
        Weighting of the local directions in the SVD (``"global"`` only).
    n_check, n_validation : int
        Sizes of the held-out check set (stopping) and the reported validation set.
    patience : int
        Greedy steps without improvement before stopping (fixed order).
    max_samples : int, optional
        Largest number of greedy samples (default: all grid points).
    horizon : float
        ``T`` of the relative step error.
    step_errors : bool
        Also compute the step errors of the validation set.
    seed : int
        Seed of the random check and validation configurations.
    progress : callable, optional
        Called with one line of text per greedy step.

    Returns
    -------
    ParametricBuild

    Raises
    ------
    FlexredValueError
        Neither or both of ``order``/``tol``, an odd order, an order below twice the number
        of rigid modes or not below ``2 n``, ``shift <= 0``, unknown ``method``/``weighting``.
    ToleranceNotMetError
        No order below ``2 n`` meets ``tol`` (the message gives the best error and its order).
    """
    t0 = time.perf_counter()
    if _is_arm(model) or isinstance(model, str):  # into the affine form (sympy, once)
        model = model_for_box(
            model, box, params, fixed=fixed, damping_fit_tol=damping_fit_tol, gravity_fit_tol=gravity_fit_tol
        )
    _check_model_box(model, box)
    log = progress or (lambda line: None)
    _check_build_options(model, method, weighting, shift)
    gravity = _gravity_rules(model, box, method, shift)
    if gravity is not None and gravity["open_loop"]["open_loop_unstable"]:
        step_errors = False  # the step responses of an unstable open loop grow without bound
    if (order is None) == (tol is None):
        raise FlexredValueError(f"exactly one of order and tol is required, got order={order!r}, tol={tol!r}")
    rigid = rigid_subspace(model)
    nr, n = rigid.shape[1], model.n
    orders = _candidate_orders(order, tol, nr, n)
    check = _errors(model, box.random(n_check, seed + 1), shift, nr)
    grid = box.grid()
    max_samples = grid.shape[0] if max_samples is None else int(max_samples)
    cands = _errors(model, grid, shift, nr) if method == "global" else None
    tried = []
    for r2 in orders:
        k = r2 // 2
        if method == "global":
            (err, V, samples), history = _greedy(
                model, box, k, shift, rigid, tol, check, cands, None, patience, max_samples, weighting, log
            )
            rom = project(model, V, box, nr, shift, {})
            sample_theta = grid[samples]
        else:
            rom = build_interpolated(model, box, k, shift)
            err = float(check.of(rom.state_matrices(check.theta)).max())
            history, sample_theta = [err], grid
            log(f"  order {r2}: aligned on {grid.shape[0]} grid points, max check error {err:.3g}")
        tried.append((err, r2))
        if tol is None or err <= tol:
            break
    else:
        best_err, best_order = min(tried)
        raise ToleranceNotMetError(
            f"tol = {tol:g} is not met by any order from {orders[0]} to {orders[-1]} (method {method!r}, "
            f"{grid.shape[0]} grid candidates): the best max held-out error is {best_err:.3g}, at order {best_order}"
        )
    build_time = time.perf_counter() - t0
    report = validate(
        model,
        rom,
        box,
        k,
        shift,
        n_validation,
        seed + 2,
        horizon,
        step_errors and model.n <= 100,
        build_time,
        sample_theta,
        history,
        method,
        nr,
        gravity=gravity,
    )
    if isinstance(rom, ParametricROM):
        info = {
            "samples_deg": np.degrees(sample_theta).tolist(),
            "history": list(history),
            "weighting": weighting,
            "build_time_s": build_time,
            "max_validation_error": float(report.parametric.max()),
        }
        rom = project(model, rom.projection, box, nr, shift, info)
    return ParametricBuild(rom=rom, report=report)


def _check_build_options(model: AffineModel, method: str, weighting: str, shift) -> None:
    """Refuse an unknown ``method`` or ``weighting``, the aligned method on velocity outputs, a shift that is not positive."""
    if method not in METHODS:
        raise FlexredValueError(f"method = {method!r}; allowed: {METHODS}")
    if method == "aligned" and model.C_velocity.shape[1]:
        raise FlexredValueError(
            f"method = 'aligned': model {model.name!r} has velocity outputs, which the aligned "
            "interpolation does not carry; allowed: method='global'"
        )
    if weighting not in ("hsv", "none"):
        raise FlexredValueError(f"weighting = {weighting!r}; allowed: 'hsv', 'none'")
    if not (isinstance(shift, (int, float)) and np.isfinite(shift) and shift > 0):
        raise FlexredValueError(f"shift = {shift!r}; a positive finite number is required")


def _candidate_orders(order, tol, nr: int, n: int) -> list[int]:
    """The orders :func:`build_parametric` tries: ``[order]`` (checked: even, from ``2 nr`` to ``2 n - 2``), or for
    ``tol`` every even order from the first above the rigid modes'."""
    if order is not None:
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
            raise FlexredTypeError(f"order = {order!r} must be an integer")
        if order % 2 or order < 2 * nr or order >= 2 * n:
            raise FlexredValueError(
                f"order = {order}: allowed are even orders from {2 * nr} (2 x {nr} rigid modes, kept exactly) "
                f"to {2 * n - 2} (the full model has {2 * n} states)"
            )
        orders = [int(order)]
    else:
        if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol > 0):
            raise FlexredValueError(f"tol = {tol!r}; a positive finite relative error is required")
        orders = list(range(2 * nr + 2 if nr < n - 1 else 2 * nr, 2 * n, 2))
    return orders


def elementwise_baseline(model: AffineModel, box: AngleBox, k: int, shift: float, n_rigid: int = 0):
    """Independent local models (each in its own coordinates) on the grid, for interpolation."""
    grid = box.grid()
    mats = [galerkin_state_matrices(model, t, _local(model, t, k, shift, n_rigid).W) for t in grid]
    return tuple(np.array([m[j] for m in mats]) for j in range(4))


def elementwise_interpolate(baseline, box: AngleBox, theta: np.ndarray):
    """Multilinear element-wise interpolation of ``(A, B, C, D)`` on the grid (the failing baseline)."""
    idx, w = multilinear_weights(box.axes(), theta)
    return tuple(np.einsum("nc,ncij->nij", w, X[idx]) for X in baseline)


def _gravity_rules(model, box, method, shift) -> dict | None:
    """The gravity part of the report (None without gravity), after the method rules of a gravity-loaded model."""
    if getattr(model, "equilibrium", None) is None:
        return None
    from flexred.reduction.parametric.gravity import check_gravity_build

    eq = model.equilibrium
    stability = check_gravity_build(model, box, method, shift, (model.units or {}).get("time") or "")
    return {**eq.as_json(), "open_loop": stability,
            "step_errors": "not computed: the open loop is unstable" if stability["open_loop_unstable"] else "computed"}  # fmt: skip


def validate(
    model,
    rom,
    box,
    k,
    shift,
    n_validation,
    seed,
    horizon,
    step_errors,
    build_time,
    samples,
    history,
    method,
    n_rigid=0,
    *,
    gravity=None,
) -> ValidationReport:
    """Errors at ``n_validation`` random configurations: parametric, local, element-wise."""
    val = _errors(model, box.random(n_validation, seed), shift, n_rigid)
    par = rom.state_matrices(val.theta)
    local_bases = [_local(model, t, k, shift, n_rigid, with_estimate=True) for t in val.theta]
    loc_list = [galerkin_state_matrices(model, t, b.W) for t, b in zip(val.theta, local_bases)]
    loc = tuple(np.array([m[j] for m in loc_list]) for j in range(4))
    elem = elementwise_interpolate(elementwise_baseline(model, box, k, shift, n_rigid), box, val.theta)
    errs = [val.of(x) for x in (par, loc, elem)]
    steps = [None, None, None]
    if step_errors and isinstance(val, _Errors):  # (the grid path of large/stiff models has no step errors)
        from flexred.reduction.algorithms.metrics import sampled_step_response

        times = np.linspace(0.0, horizon, 401)
        steps = [np.empty(val.theta.shape[0]) for _ in range(3)]
        for i in range(val.theta.shape[0]):
            yf = sampled_step_response(val.full_at(i), times)  # once per configuration
            peak = np.abs(yf).max()
            for j, X in enumerate((par, loc, elem)):
                steps[j][i] = np.abs(sampled_step_response(tuple(x[i] for x in X), times) - yf).max() / peak
    return ValidationReport(
        theta=val.theta,
        parametric=errs[0],
        local=errs[1],
        elementwise=errs[2],
        parametric_step=steps[0],
        local_step=steps[1],
        elementwise_step=steps[2],
        order=2 * k,
        method=method,
        shift=float(shift),
        horizon=float(horizon),
        build_time=float(build_time),
        samples=np.array(samples),
        history=tuple(history),
        angle_names=tuple(box.names),
        damping=None if model.damping is None else dict(model.damping),
        gravity=gravity,
        error_estimate=estimate_report([b.error_estimate for b in local_bases], errs[1], errs[0]),
    )
