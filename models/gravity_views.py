r"""The two views of a gravity-loaded arm at a configuration: held open loop, and with a joint servo.

* **Open loop** (:func:`open_loop`): the arm held at ``θ`` by the constant holding torques ``τ*(θ)``
  only. Its linearization ``M δq̈ + D δq̇ + K δq = B δu`` (deviations from the static equilibrium)
  has the pendulum stiffness of gravity in the joint directions: positive hanging, negative above
  horizontal, where the open loop has real poles ``+σ`` (reported: :class:`OpenLoopStability`).
* **Servoed** (:func:`servoed_arm`): a collocated joint PD servo ``δu = v - k_p Bᵀ δq - k_d Bᵀ δq̇``
  (the servo of :class:`flexred.reduction.control.design.JointServo`) closes around the deviations:
  ``K + k_p B Bᵀ`` is positive definite once ``k_p`` exceeds the gravity stiffness, and every method
  that needs a definite ``K`` applies.

The deviations are from the static equilibrium ``q*(θ) = (θ, e*(θ))`` with the input offset
``τ*(θ)`` (:func:`static_equilibrium`): a model's state ``δq = q - q*`` and input ``δu = u - τ*``.
"""

from __future__ import annotations

import dataclasses
import numbers
import math
from dataclasses import dataclass

import numpy as np

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = ["StaticEquilibrium", "OpenLoopStability", "equilibria", "static_equilibrium", "open_loop_stability",
           "open_loop", "servoed_arm", "locked_joint_stiffness", "modal_safe_damping", "UNSTABLE_RTOL"]  # fmt: skip

#: A pole counts as unstable when ``Re s > UNSTABLE_RTOL * max(1, max |s|)`` (as the sweep's RHP test).
UNSTABLE_RTOL = 1e-8


def _require_gravity(arm) -> None:
    if getattr(arm, "equilibrium", None) is None:
        raise FlexredTypeError(
            f"arm {getattr(arm, 'name', arm)!r} has no gravity (equilibrium is None); build it with "
            "ArmModel.from_energies(..., gravity=(0, -9.81, 0))"
        )


def _functions(arm):
    fn = arm._cache.get("gravity_equilibrium")
    if fn is None:
        import sympy as sp

        eq = arm.equilibrium
        args = list(arm.angles) + list(arm.parameters)
        fn = sp.lambdify(args, [*eq.deflection, *eq.holding_torque], modules="numpy", cse=True)
        arm._cache["gravity_equilibrium"] = fn
    return fn


def equilibria(arm, theta_rad, params=None) -> tuple[np.ndarray, np.ndarray]:
    """The static deflections ``e*`` (N, n_e) and holding inputs ``τ*`` (N, m) at many configurations.

    Parameters
    ----------
    arm : ArmModel
        With gravity (:attr:`~flexred.models.arm.ArmModel.equilibrium`).
    theta_rad : array_like, shape (N, n_angles)
        Configurations [rad] in the order of ``arm.angle_names``.
    params : optional
        As :meth:`flexred.models.arm.ArmModel.second_order`.

    Returns
    -------
    e_star : ndarray (N, n_e)
        In the order of ``arm.equilibrium.deflections`` [coordinate units].
    tau_star : ndarray (N, m)
        In the order of ``arm.inputs`` [input units].
    """
    from flexred.models.angles import finite_angles

    _require_gravity(arm)
    theta = np.atleast_2d(finite_angles(theta_rad, "theta_rad", "rad"))
    p = arm.parameter_vector(params)
    raw = _functions(arm)(*theta.T, *p)
    N = theta.shape[0]
    values = (
        np.stack([np.broadcast_to(np.asarray(v, dtype=float), (N,)) for v in raw], axis=1) if raw else np.zeros((N, 0))
    )
    ne = len(arm.equilibrium.deflections)
    return values[:, :ne], values[:, ne:]


@dataclass(frozen=True)
class StaticEquilibrium:
    """The static equilibrium at one configuration.

    Attributes
    ----------
    angles : dict name -> float
        The configuration [rad].
    deflections : dict name -> float
        ``e*`` [coordinate units] (massless coordinates included).
    holding_torques : dict name -> float
        ``τ*`` [input units]: the constant inputs that hold the arm there (the input offset of the
        linear model, whose input is the deviation ``δu = u - τ*``).
    """

    angles: dict
    deflections: dict
    holding_torques: dict


def static_equilibrium(arm, *, theta_rad=None, theta_deg=None, params=None) -> StaticEquilibrium:
    """:class:`StaticEquilibrium` of ``arm`` at one configuration (``theta_rad=`` or ``theta_deg=``, as ``second_order``)."""
    from flexred.models.arm.spec import angle_values

    _require_gravity(arm)
    theta = angle_values(arm.angle_names, theta_rad, theta_deg, required=())
    e, tau = equilibria(arm, theta[None, :], params)
    return StaticEquilibrium(angles=dict(zip(arm.angle_names, theta.tolist())),
                             deflections=dict(zip(arm.equilibrium.deflections, e[0].tolist())),
                             holding_torques=dict(zip(arm.inputs, tau[0].tolist())))  # fmt: skip


def locked_joint_stiffness(K: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Eigenvalues (ascending) of ``K`` on the motions the inputs do no work on (``Bᵀ δq = 0``: the joints
    locked), the flexible stiffness; a negative one is a link beyond its buckling load."""
    import scipy.linalg

    Z = scipy.linalg.null_space(np.asarray(B, dtype=float).T)
    if Z.shape[1] == 0:
        return np.zeros(0)
    return np.linalg.eigvalsh(Z.T @ K @ Z)


@dataclass(frozen=True)
class OpenLoopStability:
    """Stability of the linearization about a static equilibrium held by constant inputs.

    Attributes
    ----------
    poles : ndarray (2 n,), complex
        Eigenvalues of ``[[0, I], [-M⁻¹K, -M⁻¹D]]`` [1/time unit], sorted by real part (descending).
    largest_real_part : float
        ``max Re s`` [1/time unit] (> 0: unstable; a real pole ``+σ`` above horizontal).
    unstable : bool
        ``largest_real_part > UNSTABLE_RTOL * max(1, max |s|)``.
    stiffness_eigenvalues : ndarray (n,)
        Eigenvalues of ``K`` (ascending).
    n_negative_stiffness : int
        Negative eigenvalues of ``K`` (below ``-1e-9 max |λ(K)|``).
    n_zero_stiffness : int
        Zero eigenvalues of ``K`` (its null space: rigid-body modes).
    flexible_stiffness_min : float
        The smallest eigenvalue of the locked-joint stiffness (:func:`locked_joint_stiffness`).
    flexible_indefinite : bool
        The locked-joint stiffness has a negative eigenvalue (buckling: unstable whatever the joints do).
    """

    poles: np.ndarray
    largest_real_part: float
    unstable: bool
    stiffness_eigenvalues: np.ndarray
    n_negative_stiffness: int
    n_zero_stiffness: int
    flexible_stiffness_min: float
    flexible_indefinite: bool

    @property
    def stiffness_definite(self) -> bool:
        """``K`` positive definite (no negative and no zero eigenvalue)."""
        return self.n_negative_stiffness == 0 and self.n_zero_stiffness == 0


def open_loop_stability(M, K, B, D=None) -> OpenLoopStability:
    """:class:`OpenLoopStability` of ``M q̈ + D q̇ + K q = B u`` (numeric (n, n) matrices; ``B`` (n, m))."""
    from flexred.models.second_order import RIGID_RTOL

    M, K = np.asarray(M, dtype=float), np.asarray(K, dtype=float)
    n = M.shape[0]
    D = np.zeros((n, n)) if D is None else np.asarray(D, dtype=float)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    poles = np.linalg.eigvals(A)
    poles = poles[np.argsort(-poles.real, kind="stable")]
    lam = np.linalg.eigvalsh(0.5 * (K + K.T))
    scale = max(float(np.abs(lam).max(initial=0.0)), np.finfo(float).tiny)
    flex = locked_joint_stiffness(0.5 * (K + K.T), B)
    flex_min = float(flex[0]) if flex.size else math.inf
    largest = float(poles.real.max())
    return OpenLoopStability(
        poles=poles, largest_real_part=largest,
        unstable=bool(largest > UNSTABLE_RTOL * max(1.0, float(np.abs(poles).max()))),
        stiffness_eigenvalues=lam, n_negative_stiffness=int(np.count_nonzero(lam < -RIGID_RTOL * scale)),
        n_zero_stiffness=int(np.count_nonzero(np.abs(lam) <= RIGID_RTOL * scale)),
        flexible_stiffness_min=flex_min, flexible_indefinite=bool(flex.size and flex_min < -RIGID_RTOL * scale),
    )  # fmt: skip


def open_loop(arm, *, theta_rad=None, theta_deg=None, params=None) -> tuple[dict, OpenLoopStability]:
    """The open-loop linearization at one configuration: ``({"M", "K", "C", ["D"]}, OpenLoopStability)``.

    The matrices are those of deviations from the static equilibrium (``arm.evaluate``; ``D`` with the
    arm's damping). ``K`` may be indefinite, so no :class:`~flexred.models.second_order.SecondOrderModel`
    is made of it (that type requires ``K >= 0``); the servoed view (:func:`servoed_arm`) is one.
    """
    from flexred.models.arm.spec import angle_values

    _require_gravity(arm)
    theta = angle_values(arm.angle_names, theta_rad, theta_deg, required=())
    mats = {k: v[0] for k, v in arm.evaluate(theta[None, :], params).items()}
    D = modal_safe_damping(arm, mats["M"], mats["K"], mats.get("D"), dict(zip(arm.angle_names, theta.tolist())))
    if D is not None:
        mats["D"] = D
    return mats, open_loop_stability(mats["M"], mats["K"], arm.B, D)


def modal_safe_damping(arm, M, K, D=None, where=None):
    """``arm.damping_matrix(M, K, D)``, with a clear error where modal ratios meet an indefinite ``K``.

    Raises
    ------
    FlexredValueError
        Modal damping at a configuration whose ``K`` has a negative eigenvalue: the ratios are defined
        by the modes of a definite ``K`` (use Rayleigh damping, or the servoed arm).
    """
    if arm.damping is not None and arm.damping.kind == "modal":
        lam = np.linalg.eigvalsh(0.5 * (K + K.T))
        if lam[0] < -1e-9 * max(float(np.abs(lam).max()), np.finfo(float).tiny):
            raise FlexredValueError(
                f"arm {arm.name!r}: modal damping ratios are defined by the modes of a positive semidefinite K, but at "
                f"{where} rad K has the eigenvalue {lam[0]:.6g} (the open loop held against gravity is unstable there); "
                "use Rayleigh damping ({'rayleigh': (alpha, beta)}) or the servoed arm (servoed_arm)"
            )
    return arm.damping_matrix(M, K, D)


def _gain(value, name: str, positive: bool) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(value)
        or value < 0
        or (positive and value == 0)
    ):
        raise FlexredValueError(f"servo gain {name}={value!r} must be a finite number {'> 0' if positive else '>= 0'}")
    return float(value)


def servoed_arm(arm, kp: float, kd: float, joints=None):
    r"""The arm with a collocated joint PD servo closed around the deviations from the equilibrium.

    ``K + k_p B_s B_sᵀ``, ``D + k_d B_s B_sᵀ`` with ``B_s`` the columns of ``B`` of the servoed inputs
    (as :func:`flexred.reduction.control.design.servoed`); the equilibrium (``e*``, ``τ*``) is kept: the
    servo acts on ``δq`` about it.

    Parameters
    ----------
    arm : ArmModel
        With gravity.
    kp : float
        Joint stiffness gain >= 0 [input unit / coordinate unit].
    kd : float
        Joint rate gain > 0 [input unit · time unit / coordinate unit].
    joints : sequence of str, optional
        Servoed joints (coordinates the inputs act on); default every input.

    Returns
    -------
    ArmModel
        Named ``<name>_servoed``; ``K`` may still be indefinite if ``kp`` is below the gravity stiffness
        (:func:`open_loop` reports it).
    """
    from flexred.models.arm.terms import affine_matrix

    _require_gravity(arm)
    kp, kd = _gain(kp, "kp", False), _gain(kd, "kd", True)
    B = np.asarray(arm.B, dtype=float)
    if joints is None:
        cols = list(range(B.shape[1]))
    else:
        joints = (joints,) if isinstance(joints, str) else tuple(joints)
        driven = [c for i, c in enumerate(arm.coordinates) if np.any(B[i] != 0)]
        cols = []
        for j in joints:
            if j not in driven:
                raise FlexredValueError(
                    f"servo joints={joints!r}: {j!r} is not a joint an input acts on; allowed: {', '.join(driven)}"
                )
            cols += [c for c in np.flatnonzero(B[arm.coordinates.index(j)] != 0) if c not in cols]
    Bs = B[:, sorted(cols)]
    BBt = Bs @ Bs.T
    K = _plus_constant(arm.K, kp * BBt)
    D = affine_matrix(kd * BBt, "D") if arm.D is None else _plus_constant(arm.D, kd * BBt)
    return dataclasses.replace(arm, K=K, D=D, name=f"{arm.name}_servoed", _cache={},
                               description=f"{arm.description}; joint servo kp={kp:g}, kd={kd:g} on inputs "
                                           f"{[arm.inputs[c] for c in sorted(cols)]}")  # fmt: skip


def _plus_constant(X, extra: np.ndarray):
    """The :class:`~flexred.models.arm.terms.AffineMatrix` ``X + extra`` (one more constant term)."""
    import sympy as sp

    from flexred.arrays import read_only_copy
    from flexred.models.arm.terms import AffineMatrix

    return AffineMatrix(X.shape, X.symbolic, tuple(X.terms) + ((sp.Integer(1), read_only_copy(extra)),))
