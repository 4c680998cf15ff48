r"""Your own arm: a configuration-dependent linear model from energies or from matrices.

An :class:`ArmModel` is :math:`M(θ) \ddot q + D(θ) \dot q + K(θ) q = B u`, :math:`y = C(θ) q`,
symbolic in the configuration angles ``θ`` and the parameters ``p``:

* :meth:`ArmModel.from_energies` takes sympy ``T(q, q̇)`` and ``U(q)``, linearizes them about the
  configurations at rest with zero deflection (:mod:`flexred.models.manipulator.linearize`),
  condenses the massless coordinates statically (their rows of ``M`` vanish) and linearizes
  the output expressions (``C`` may depend on ``θ``);
* :meth:`ArmModel.from_matrices` takes ``M(θ)``, ``K(θ)`` (and ``D(θ)``) as sympy matrices or in
  affine form ``[(f_k(θ), M_k), ...]`` with constant numeric ``M_k``.

:meth:`ArmModel.second_order` gives the numeric
:class:`~flexred.models.second_order.SecondOrderModel` at one configuration; the generated,
cached, batched evaluator is :func:`flexred.codegen.load_arm`, and every stage (the sweep, the
reduction methods, the certificates, ``compare``) takes the arm. See ``docs/own-arm.md``.

Examples
--------
A planar arm with one joint and one flexible tip deflection ``v`` (massless link, tip mass m):

>>> import sympy as sp
>>> th, v, thd, vd = sp.symbols("theta v theta_dot v_dot", real=True)
>>> J, m, l, k = sp.symbols("J m l k", positive=True)
>>> T = J * thd**2 / 2 + m * ((l * thd) ** 2 + (vd + l * thd) ** 2) / 4
>>> U = k * v**2 / 2
>>> arm = ArmModel.from_energies(T, U, coordinates=[th, v], velocities=[thd, vd], angles=[th],
...                              inputs={"tau": th}, outputs={"tip": l * th + v},
...                              parameters={J: 1.0, m: 1.0, l: 1.0, k: 100.0}, name="one_link")
>>> arm.coordinates, arm.inputs, arm.outputs
(('theta', 'v'), ('tau',), ('tip',))
>>> arm.second_order(theta_rad=[0.0]).n_rigid
1
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import sympy as sp

from flexred.models.angles import finite_angles
from flexred.models.arm.io import read_arm_fields, write_arm_file
from flexred.models.arm.derive import derive_from_energies
from flexred.models.arm.spec import (
    ArmUnits,
    Damping,
    UnitsFromArmUnits,
    angle_values,
    damping_spec,
    parameter_values,
    units_spec,
)
from flexred.models.arm.symbols import parameters_spec, symbol_list
from flexred.models.arm.terms import AffineMatrix, affine_matrix
from flexred.models.gravity import GravityEquilibrium, check_equilibrium_arm
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = ["ArmModel", "ARM_VERSION", "Damping", "ArmUnits"]

#: Version of the arm derivation and of its hash (bump when either changes).
ARM_VERSION = "flexred.models.arm/1"

#: relative tolerance of the numeric checks of M, K at construction (symmetry, definiteness)
CHECK_RTOL = 1e-9


def _names(value, count: int, label: str, prefix: str) -> tuple[str, ...]:
    if value is None:
        return tuple(f"{prefix}{i + 1}" for i in range(count))
    if isinstance(value, str) or not all(isinstance(v, str) for v in value):
        raise FlexredTypeError(f"{label} must be a sequence of names (str), got {value!r}")
    names = tuple(value)
    if len(names) != count:
        raise DimensionError(f"{label} has {len(names)} names; {count} are required")
    if len(set(names)) != count:
        raise FlexredValueError(f"{label} = {names} has repeated names")
    for n in names:
        if not n.isidentifier():
            raise FlexredValueError(
                f"{label}: {n!r} is not a valid name (letters, digits, _; not starting with a digit)"
            )
    return names


@dataclass(frozen=True, eq=False)
class ArmModel(UnitsFromArmUnits):
    r"""A configuration-dependent linear arm model (build it with :meth:`from_energies` or :meth:`from_matrices`).

    Attributes
    ----------
    name : str
        Identifier (cache directory and dataset title).
    M, K : AffineMatrix, shape (n, n)
        Mass and stiffness matrices in the angle and parameter symbols.
    D : AffineMatrix or None
        Damping matrix given as a matrix (``from_matrices(D=...)``), or None.
    B : numpy.ndarray, shape (n, m)
        Constant generalized forces per unit input (read-only).
    C : AffineMatrix, shape (p, n)
        Position output matrix (may depend on the angles and parameters).
    C_velocity, C_acceleration : AffineMatrix or None
        Velocity (``y = C_v q'``) and acceleration (``y = C_a q''``) output matrices.
    angles : tuple of sympy.Symbol
        The configuration angles [rad]; :attr:`angle_names` their names.
    parameters : tuple of sympy.Symbol
        Parameters, in the order numeric values are taken.
    parameter_defaults : mapping or None
        Default parameter values (name -> value), when given.
    coordinates, inputs, outputs : tuple of str
        Names (n, m, p).
    damping : Damping or None
        Rayleigh or modal damping (applied on top of ``D``).
    units : ArmUnits
        Units of time, coordinates, inputs, outputs and parameters.
    description : str
        Free text (how the model was made).
    equilibrium : GravityEquilibrium or None
        With gravity (``from_energies(..., gravity=...)``): the static equilibrium ``e*(θ)``, ``τ*(θ)``
        about which ``M``, ``K`` are linearized (the model is one of deviations from it); None otherwise.
    """

    name: str
    M: AffineMatrix
    K: AffineMatrix
    D: AffineMatrix | None
    B: np.ndarray
    C: AffineMatrix
    angles: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    parameter_defaults: Mapping | None
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    damping: Damping | None
    units: ArmUnits
    description: str = ""
    C_velocity: AffineMatrix | None = None
    C_acceleration: AffineMatrix | None = None
    equilibrium: GravityEquilibrium | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ---------------------------------------------------------------------------------------
    # construction
    @classmethod
    def from_matrices(cls, M, K, B, C, *, angles, D=None, coordinates=None, inputs=None, outputs=None,
                      parameters=(), damping=None, units=None, name: str = "arm", description: str = "",
                      check: bool = True, C_velocity=None, C_acceleration=None) -> "ArmModel":  # fmt: skip
        r"""An arm from its matrices.

        Parameters
        ----------
        M, K : sympy.Matrix, array_like or list of (f_k, M_k)
            Mass and stiffness matrices (n, n): sympy matrices in the angle and parameter
            symbols, numeric matrices, or the affine form ``[(f_k(θ, p), M_k), ...]`` with
            sympy scalars ``f_k`` and constant numeric ``M_k`` (``M = Σ f_k M_k``).
        B : array_like, shape (n, m)
            Constant generalized force per unit input.
        C : sympy.Matrix, array_like or list of (f_k, C_k), shape (p, n)
            Output matrix (``y = C q``).
        angles : sequence of sympy.Symbol or str
            The configuration angles [rad] the matrices depend on (also angles they do not
            depend on may be listed: the generated functions take all of them).
        D : like M, optional
            Damping matrix.
        coordinates, inputs, outputs : sequence of str, optional
            Names (default ``q1..``, ``u1..``, ``y1..``); ``outputs`` names the position
            outputs, then the velocity, then the acceleration outputs.
        parameters : sequence of sympy.Symbol, or mapping symbol -> default value
            The parameter symbols (every other free symbol is an error).
        C_velocity, C_acceleration : like C, optional
            Velocity and acceleration sensors (``y = C_v q'``, ``y = C_a q''``: these have a
            feedthrough ``C_a M⁻¹ B``).
        damping : Damping, mapping or tuple, optional
            Rayleigh ``{"rayleigh": (alpha, beta)}`` or modal ``{"modal": ratios}`` damping.
        units : ArmUnits or mapping, optional
            ``{"time": "s", "coordinates": ..., "inputs": ..., "outputs": ..., "parameters": ...}``.
        name : str
            An identifier.
        check : bool
            Check ``M``, ``K`` (symmetric; at the default parameters, when given, ``M`` positive
            semidefinite and ``K`` without negative eigenvalues at a few configurations).

        Raises
        ------
        FlexredValueError
            Non-symmetric or indefinite ``M``, ``K`` with negative eigenvalues, symbols that
            are neither angles nor parameters, affine terms of mismatched shapes (each message
            names the argument), a negative damping ratio.
        NonFiniteError
            NaN or infinity in ``B`` or in any numeric or symbolic entry of ``M``, ``K``, ``D``,
            ``C``, ``C_velocity``, ``C_acceleration`` (``sympy.nan``, ``oo``, ``zoo``), or in the
            damping.
        """
        Ma = affine_matrix(M, "M")
        n = Ma.shape[0]
        if Ma.shape != (n, n):
            raise DimensionError(f"M has shape {Ma.shape}; a square matrix is required")
        Ka = affine_matrix(K, "K", (n, n))
        Da = None if D is None else affine_matrix(D, "D", (n, n))
        try:
            Barr = np.array(B, dtype=float)
        except (TypeError, ValueError):
            raise FlexredTypeError(f"B must be a constant numeric matrix (n, m), got {type(B).__name__}") from None
        if Barr.ndim == 1:
            Barr = Barr[:, None]
        if Barr.ndim != 2 or Barr.shape[0] != n or Barr.shape[1] == 0:
            raise DimensionError(f"B has shape {Barr.shape}; ({n}, m) with m >= 1 is required")
        if not np.isfinite(Barr).all():
            where = tuple(int(i) for i in np.argwhere(~np.isfinite(Barr))[0])
            raise NonFiniteError(
                f"B{list(where)} = {Barr[where]}: B has NaN or infinite entries; finite numbers are required"
            )
        Barr.setflags(write=False)
        Ca = affine_matrix(C, "C")
        if Ca.shape[1] != n:
            raise DimensionError(f"C has shape {Ca.shape}; (p, {n}) is required")
        Cv = None if C_velocity is None else affine_matrix(C_velocity, "C_velocity")
        Cacc = None if C_acceleration is None else affine_matrix(C_acceleration, "C_acceleration")
        for label, X in (("C_velocity", Cv), ("C_acceleration", Cacc)):
            if X is not None and X.shape[1] != n:
                raise DimensionError(f"{label} has shape {X.shape}; (p, {n}) is required")
        free = Ma.free_symbols | Ka.free_symbols | Ca.free_symbols | (Da.free_symbols if Da else set())
        for X in (Cv, Cacc):
            free |= X.free_symbols if X is not None else set()
        known = {s.name: s for s in free}
        angle_syms = symbol_list(angles, "angles", known)
        if not angle_syms:
            raise FlexredValueError(
                "angles is empty; give at least one configuration angle (it may be one M does not depend on)"
            )
        param_syms, defaults = parameters_spec(parameters, known)
        clash = {s.name for s in angle_syms} & {s.name for s in param_syms}
        if clash:
            raise FlexredValueError(f"angles and parameters share the names {sorted(clash)}")
        allowed = set(angle_syms) | set(param_syms)
        for label, X in (("M", Ma), ("K", Ka), ("D", Da), ("C", Ca), ("C_velocity", Cv), ("C_acceleration", Cacc)):
            if X is None:
                continue
            unknown = X.free_symbols - allowed
            if unknown:
                raise FlexredValueError(
                    f"{label} depends on {sorted(map(str, unknown))}, which are neither angles "
                    f"{[s.name for s in angle_syms]} nor parameters {[s.name for s in param_syms]}; "
                    "declare them in angles= or parameters="
                )
        coordinates = _names(coordinates, n, "coordinates", "q")
        inputs = _names(inputs, Barr.shape[1], "inputs", "u")
        n_out = Ca.shape[0] + sum(X.shape[0] for X in (Cv, Cacc) if X is not None)
        outputs = _names(outputs, n_out, "outputs", "y")
        arm = cls(
            name=_check_name(name), M=Ma, K=Ka, D=Da, B=Barr, C=Ca, angles=angle_syms, parameters=param_syms,
            parameter_defaults=defaults, coordinates=coordinates, inputs=inputs, outputs=outputs,
            damping=damping_spec(damping),
            units=units_spec(units, coordinates, inputs, outputs, [s.name for s in angle_syms], [s.name for s in param_syms]),
            description=str(description), C_velocity=Cv, C_acceleration=Cacc,
        )  # fmt: skip
        if check:
            arm._check_matrices()
        return arm

    @classmethod
    def from_energies(cls, T, U, *, coordinates, angles, inputs, outputs=None, velocities=None, parameters=None,
                      damping=None, units=None, name: str = "arm", description: str = "", velocity_outputs=None,
                      acceleration_outputs=None, gravity=None) -> "ArmModel":  # fmt: skip
        r"""An arm from its kinetic energy ``T(q, q̇)`` and potential energy ``U(q)``.

        Parameters
        ----------
        T, U : sympy.Expr
            Energies [J]: ``T`` a quadratic form in the velocities, ``U`` with zero gradient at
            zero deflection (every configuration at rest is an equilibrium), or, with ``gravity``,
            with a gravity potential in :data:`flexred.models.gravity.GRAVITY_SYMBOLS`.
        coordinates : sequence of sympy.Symbol
            Generalized coordinates ``q`` (or sympy ``dynamicsymbols`` of ``t``).
        angles : sequence of sympy.Symbol or str
            The coordinates that set the configuration; the model is linearized about every
            configuration of these at rest with the other coordinates ("deflections") zero.
        inputs : mapping name -> direction
            Each input's generalized-force direction: a coordinate (a unit force on it), a
            mapping coordinate -> coefficient, or a sequence of ``n`` numbers.
        outputs : mapping name -> sympy.Expr, optional
            Sensor signals as expressions of the coordinates and parameters (e.g. a tip position
            in the base frame); linearized, ``C = ∂y/∂q`` at rest. Default: every retained
            coordinate.
        velocity_outputs, acceleration_outputs : mapping name -> sympy.Expr, optional
            Sensors of the first and second time derivative of an expression of the
            coordinates (``C_v = C_a = ∂g/∂q`` at rest; a tip velocity, an accelerometer).
            Output order: positions, velocities, accelerations.
        velocities : sequence of sympy.Symbol, optional
            The symbols of ``q̇`` in ``T`` (default: ``<name>_dot`` of each coordinate).
        parameters : sequence of sympy.Symbol, or mapping symbol -> default value, optional
            Default: every other free symbol of ``T``, ``U`` and the outputs, sorted by name.
        damping, units, name, description
            As :meth:`from_matrices`.
        gravity : sequence of 2 or 3 float, Gravity or mapping, optional
            The free-fall acceleration vector in the base frame [m/s²], pointing down, e.g.
            ``(0, -9.81, 0)`` for y up (:func:`flexred.models.gravity.gravity_spec`;
            ``Gravity.from_direction(unit_vector, magnitude)`` too). The model is then linearized
            about the static equilibrium at every configuration (joints held by the constant
            holding torques, deflections ``e*(θ)``; :attr:`equilibrium`), and ``K`` may be
            indefinite (a joint above horizontal). See ``docs/own-arm.md`` (*Gravity*).

        Returns
        -------
        ArmModel
            Coordinates: those with mass (the massless ones, whose rows of ``M`` vanish
            identically, are condensed out statically: ``K_aa - K_ac K_cc⁻¹ K_ca``, and
            likewise ``C``).

        Raises
        ------
        FlexredValueError
            Coordinates that appear neither in ``T`` nor ``U``, an angle that is not a
            coordinate, an output expression in unknown symbols, an input acting on a massless
            coordinate, energies that admit no linearization.
        """
        parts = derive_from_energies(T, U, coordinates=coordinates, angles=angles, inputs=inputs, outputs=outputs,
                                     velocities=velocities, parameters=parameters, velocity_outputs=velocity_outputs,
                                     acceleration_outputs=acceleration_outputs, gravity=gravity)  # fmt: skip
        arm = cls.from_matrices(
            parts.M, parts.K, parts.B, parts.C, angles=parts.angles, coordinates=parts.coordinates,
            inputs=parts.inputs, outputs=parts.outputs, parameters=parts.parameters, damping=damping, units=units,
            C_velocity=parts.C_velocity, C_acceleration=parts.C_acceleration, check=parts.equilibrium is None,
            name=name, description=description or f"from energies ({len(parts.condensed)} massless coordinates condensed: {', '.join(parts.condensed) or 'none'})",
        )  # fmt: skip
        if parts.equilibrium is None:
            return arm
        import dataclasses

        arm = dataclasses.replace(arm, equilibrium=parts.equilibrium, _cache={})
        check_equilibrium_arm(arm)  # M symmetric, positive semidefinite; K symmetric (it may be indefinite)
        return arm

    @classmethod
    def from_urdf(cls, urdf, *, flexible=None, joints=None, locked=None, gravity=None, base=None, tip=None,
                  outputs=("tip_x", "tip_y", "tip_z"), damping=None, name: str | None = None) -> "ArmModel":  # fmt: skip
        r"""An arm from a URDF robot description, some links made flexible (needs ``flexred[urdf]``).

        The serial chain from ``base`` to ``tip`` (masses, inertias, origins, joint axes, limits;
        links fixed to a chain link, and branches locked at zero, lumped into it), its energies
        in sympy (:func:`flexred.models.urdf.urdf_energies`, docs/urdf.md), then
        :meth:`from_energies`. Coordinates: the free joint angles [rad] named as the URDF joints,
        then each flexible link's modal coordinates ``<link>_e1..`` [m] (a spatial link's also
        ``<link>_v1..`` [m] out of plane and ``<link>_t1..`` [rad] twist); inputs ``tau_<joint>``
        [N m]; outputs ``tip_x, tip_y, tip_z``, the tip link's origin in the base frame [m].

        Parameters
        ----------
        urdf : str or os.PathLike
            A URDF file or its XML text.
        flexible : mapping link name -> spec, optional
            ``{"upper_arm_link": flexible_link(L, 2.4e4, 2.0, n_modes=2)}``
            (:func:`flexred.models.links.flexible_link`, the spec a planar chain takes; ``L`` must
            be the URDF's distance from the link's joint to the next joint, which a wrong length's
            error names, or None for that length), or the shorthand ``{"EI": 2.4e4, "mass_per_length": 2.0,
            "n_modes": 2}``: the link becomes a uniform beam from its joint to the next joint,
            bending in the plane of its joint's motion (:mod:`flexred.models.urdf_beam`), and with
            ``EI_out``, ``GJ`` out of it and in torsion (docs/urdf.md, *Spatial links*).
        joints : sequence of str, optional
            The free joints (the configuration angles); default every movable joint of the chain.
        locked : mapping joint -> angle [rad], optional
            Angles of the other joints (default 0).
        gravity : array_like of 3, optional
            The acceleration of free fall [m/s²] in the base frame (URDF's convention, e.g.
            ``(0, 0, -9.81)`` for z up). Not zero: the arm is linearized about its static
            equilibrium under gravity, held by constant joint torques (``from_energies(...,
            gravity=)``, docs/own-arm.md "Gravity").
        base, tip : str, optional
            The fixed base link (default: the root) and the last link (default: the only leaf).
        outputs : sequence of str
            Which of ``tip_x, tip_y, tip_z`` to measure (e.g. the two in the plane of a planar arm).
        damping, name
            As :meth:`from_energies` (default name: the URDF robot's).

        Raises
        ------
        FlexredValueError
            (:class:`~flexred.errors.UrdfError`) a missing inertia, a flexible link not in the
            URDF, a closed kinematic loop, a prismatic joint on the chain, a base and tip not
            connected (each naming the element); a gravity that is not a finite 3-vector.
        """
        import numpy as _np

        from flexred.models.urdf import urdf_energies, urdf_units

        E = urdf_energies(
            urdf,
            base=base,
            tip=tip,
            flexible=flexible,
            joints=joints,
            locked=locked,
            gravity=gravity,
            symbolic_gravity=True,
        )
        loaded = bool(_np.any(E.gravity != 0))  # then linearized about the static equilibrium (from_energies)
        if (
            isinstance(outputs, str)
            or not outputs
            or any(o not in E.outputs for o in outputs)
            or len(set(outputs)) != len(outputs)
        ):
            raise FlexredValueError(f"outputs = {outputs!r} must be distinct names among {list(E.outputs)}")
        robot = E.robot_name
        flex = ", ".join(f"{k} ({b.describe()})" for k, b in E.beams.items()) or "none"
        return cls.from_energies(
            E.T, E.U, coordinates=E.coordinates, velocities=E.velocities, angles=E.angles, inputs=E.inputs,
            outputs={o: E.outputs[o] for o in outputs}, parameters={}, damping=damping, units=urdf_units(E), name=_urdf_name(robot) if name is None else name,
            description=f"from URDF {robot!r}, joints {[s.name for s in E.angles]}, flexible links: {flex}",
            gravity=tuple(E.gravity) if loaded else None,
        )  # fmt: skip

    # ---------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.M.shape[0]

    @property
    def angle_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.angles)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.parameters)

    @property
    def positive_parameters(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.parameters if s.is_positive)

    @property
    def used_angles(self) -> tuple[str, ...]:
        """The angles ``M``, ``K``, ``D`` or ``C`` depend on."""
        used = set()
        for X in self.matrices().values():
            used |= X.free_symbols
        return tuple(s.name for s in self.angles if s in used)

    @property
    def output_kinds(self) -> tuple[str, ...]:
        """``"position"``, ``"velocity"`` or ``"acceleration"`` for each name of :attr:`outputs`."""
        counts = [("position", self.C.shape[0])]
        for kind, X in (("velocity", self.C_velocity), ("acceleration", self.C_acceleration)):
            counts.append((kind, 0 if X is None else X.shape[0]))
        return tuple(kind for kind, count in counts for _ in range(count))

    def at(self, *, theta_rad=None, theta_deg=None, params=None):
        """The numeric model at one configuration (the protocol's name for :meth:`second_order`).

        See :class:`flexred.models.protocol.ParametricSecondOrder`.
        """
        return self.second_order(theta_rad=theta_rad, theta_deg=theta_deg, params=params)

    def affine_form(self, angles, *, params=None, fixed=None, **options):
        """The exact affine form in the kept ``angles`` (the others ``fixed`` [rad]), damping included.

        :func:`flexred.codegen.affine_arm.affine_from_arm` (``options``: its ``fit_theta``,
        ``check_theta``, ``damping_fit_tol``, ``check``, ``seed``); modal damping is fitted there with
        its error measured. Raises where there is no affine form (use :meth:`affine` for None instead).
        """
        from flexred.codegen.affine_arm import affine_from_arm

        return affine_from_arm(self, angles, params=params, fixed=fixed, **options)

    def affine(self, params=None):
        """The exact affine form ``X(θ) = Σ_k f_k(θ) X_k`` at ``params`` (default the defaults), or None.

        :func:`flexred.codegen.affine_arm.affine_from_arm`: None when an entry is not a rational function of
        the cosines and sines of the angles, with acceleration outputs, or when the damping is modal (lpv fits
        modal damping instead, with its error measured).
        """
        from flexred.errors import DimensionError, FlexredValueError, ParameterError

        if self.damping is not None and self.damping.kind != "rayleigh":
            return None  # modal damping: fitted by lpv (its error measured), not exact
        try:
            return self.affine_form(self.angle_names, params=params)
        except (ParameterError, DimensionError):
            raise
        except FlexredValueError:  # an entry not rational in cos/sin of the angles, acceleration outputs
            return None

    def default_parameters(self):
        """The default parameter values (mapping name -> value), or None."""
        return None if self.parameter_defaults is None else dict(self.parameter_defaults)

    def matrices(self) -> dict[str, AffineMatrix]:
        """``{"M", "K", "C"}`` (and ``"D"``) in the order code generation packs them."""
        out = {"M": self.M, "K": self.K}
        if self.D is not None:
            out["D"] = self.D
        out["C"] = self.C
        if self.C_velocity is not None:
            out["C_velocity"] = self.C_velocity
        if self.C_acceleration is not None:
            out["C_acceleration"] = self.C_acceleration
        return out

    @functools.cached_property
    def source_hash(self) -> str:
        """SHA-256 of everything that defines the model (symbolic and numeric parts, names, units)."""
        h = hashlib.sha256(ARM_VERSION.encode() + b"\x00" + self.name.encode())
        for label, X in self.matrices().items():
            h.update(label.encode() + X.digest().encode())
        h.update(np.ascontiguousarray(self.B).tobytes() + repr(self.B.shape).encode())
        meta = {
            "angles": [sp.srepr(s) for s in self.angles], "parameters": [sp.srepr(s) for s in self.parameters],
            "defaults": None if self.parameter_defaults is None else {k: float(v).hex() for k, v in self.parameter_defaults.items()},
            "coordinates": self.coordinates, "inputs": self.inputs, "outputs": self.outputs,
            "damping": None if self.damping is None else self.damping.as_json(), "units": self.units.as_dict(),
        }  # fmt: skip
        if self.equilibrium is not None:  # only then, so the hash of every arm without gravity is unchanged
            meta["equilibrium"] = self.equilibrium.digest()
        h.update(json.dumps(meta, sort_keys=True).encode())
        return h.hexdigest()

    def __hash__(self) -> int:
        return hash(self.source_hash)

    def __eq__(self, other) -> bool:
        return isinstance(other, ArmModel) and other.source_hash == self.source_hash

    def __reduce__(self):
        return (_rebuild, (self.name, self.M, self.K, self.D, self.B, self.C, self.angles, self.parameters,
                           self.parameter_defaults and dict(self.parameter_defaults), self.coordinates, self.inputs,
                           self.outputs, self.damping, self.units.as_dict(), self.description, self.C_velocity,
                           self.C_acceleration, self.equilibrium))  # fmt: skip

    # ---------------------------------------------------------------------------------------
    # saved arms (flexred.models.arm.io)
    def save(self, path) -> "Path":
        """Save the arm to a NetCDF file ``path`` (``.nc``) that :meth:`load` reads back exactly.

        The file holds the symbolic parts as ``sympy.srepr`` text, the numeric matrices as
        float64, the names, units, damping, parameter defaults, with gravity the :attr:`equilibrium`
        (the gravity vector, ``e*(θ)``, ``τ*(θ)``), the :attr:`source_hash` and a digest of its content (layout: :mod:`flexred.models.arm.io`). Written through a
        temporary file in the same directory and :func:`os.replace`.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        FlexredValueError
            ``path`` does not end in ``.nc``, its directory does not exist, or it is an existing
            file that is not a saved arm (flexred never replaces a file it did not write).
        """
        return write_arm_file(self, path)

    @classmethod
    def load(cls, path) -> "ArmModel":
        """The arm saved by :meth:`save` in ``path``: equal matrices bit for bit, the same names,
        units, damping, parameters, gravity equilibrium and :attr:`source_hash` (so the codegen cache and the sweeps
        recognise it). Nothing in the file is executed (no pickle, no ``eval``).

        Raises
        ------
        FlexredValueError
            No such file; not an arm file; a wrong format version; a damaged file (flipped byte,
            truncated, an edited value: the digest differs); a rebuilt arm whose hash differs
            from the recorded one. Each message names the file and what is wrong.
        """
        fields, recorded_hash = read_arm_fields(path)
        arm = cls(**fields)
        if arm.source_hash != recorded_hash:
            raise FlexredValueError(
                f"saved arm {str(path)!r}: the rebuilt arm has source hash {arm.source_hash[:16]}..., the file records "
                f"{recorded_hash[:16]}... (saved by a flexred with another arm hash, {ARM_VERSION} here); re-save the arm"
            )
        return arm

    def with_damping(self, damping) -> "ArmModel":
        """A copy with other damping (``None`` removes it)."""
        import dataclasses

        return dataclasses.replace(self, damping=damping_spec(damping), _cache={})

    # ---------------------------------------------------------------------------------------
    # numeric evaluation (lambdified sympy; the generated, batched one is flexred.codegen.load_arm)
    def _lambdified(self):
        fn = self._cache.get("lambdified")
        if fn is None:
            scalars = []
            for X in self.matrices().values():
                scalars += X.scalars()
            args = list(self.angles) + list(self.parameters)
            fn = sp.lambdify(args, scalars, modules="numpy", cse=True) if scalars else (lambda *a: [])
            self._cache["lambdified"] = fn
        return fn

    def evaluate(self, theta_rad, params=None) -> dict[str, np.ndarray]:
        """Numeric ``M``, ``K``, ``C`` (and ``D``) at many configurations (lambdified sympy).

        Parameters
        ----------
        theta_rad : array_like, shape (N, n_angles)
            Angles [rad], columns in the order of :attr:`angle_names`.
        params : see :meth:`second_order`

        Returns
        -------
        dict
            ``{"M": (N, n, n), "K": ..., "C": (N, p, n), ["D": ...]}``.
        """
        theta = np.atleast_2d(finite_angles(theta_rad, "theta_rad", "rad"))
        if theta.ndim != 2 or theta.shape[1] != len(self.angles):
            raise DimensionError(
                f"theta_rad has shape {theta.shape}; (N, {len(self.angles)}) angles [rad] are required"
            )
        p = self.parameter_vector(params)
        N = theta.shape[0]
        raw = self._lambdified()(*theta.T, *p)
        values = np.empty((N, len(raw)))
        for j, v in enumerate(raw):
            values[:, j] = np.broadcast_to(np.asarray(v, dtype=float), (N,))
        out, offset = {}, 0
        for label, X in self.matrices().items():
            count = len(X.scalars())
            out[label] = X.assemble(values[:, offset : offset + count])
            offset += count
        return out

    def parameter_vector(self, params=None) -> np.ndarray:
        """Parameter values in the order of :attr:`parameter_names` (defaults for what is not given)."""
        return parameter_values(
            params, self.parameter_names, self.parameter_defaults, positive=self.positive_parameters
        )

    def second_order(self, *args, theta_rad=None, theta_deg=None, params=None):
        """The numeric model at one configuration.

        Parameters
        ----------
        theta_rad, theta_deg : sequence or mapping
            The configuration, in radians or degrees (exactly one; keyword only, so the unit
            is always written down): a sequence in the order of :attr:`angle_names` or a
            mapping name -> angle (angles the model does not depend on may be left out).
        params : mapping, parameter set or sequence, optional
            Parameter values; default :attr:`parameter_defaults`.

        Returns
        -------
        SecondOrderModel
            With the arm's coordinate, input and output names (and its damping, when the
            :class:`~flexred.models.second_order.SecondOrderModel` supports damping).

        Raises
        ------
        FlexredTypeError
            Angles given positionally or without their unit.
        """
        if args:
            raise FlexredTypeError(
                f"ArmModel.second_order takes the configuration by keyword with its unit: second_order(theta_rad=...) "
                f"or second_order(theta_deg=...), got positional {args!r}; angles are {list(self.angle_names)}"
            )
        theta = angle_values(self.angle_names, theta_rad, theta_deg, required=self.used_angles)
        mats = self.evaluate(theta[None, :], params)
        return self.numeric_model({k: v[0] for k, v in mats.items()})

    def numeric_model(self, mats: Mapping[str, np.ndarray]):
        """A :class:`SecondOrderModel` from numeric ``M``, ``K``, ``C`` (and ``D``) of one configuration."""
        from flexred.models.second_order import SecondOrderModel

        M, K, C = (np.asarray(mats[k], dtype=float) for k in ("M", "K", "C"))
        D = self.damping_matrix(M, K, mats.get("D"))
        kwargs = dict(coordinates=self.coordinates, inputs=self.inputs, outputs=self.outputs)
        if D is not None:
            kwargs["damping"] = D
        for label in ("C_velocity", "C_acceleration"):
            if label in mats:
                kwargs[label] = np.asarray(mats[label], dtype=float)
        if "units" in getattr(SecondOrderModel, "__dataclass_fields__", {}):
            kwargs["units"] = self.units
        return SecondOrderModel(M=M, K=K, B=self.B, C=C, **kwargs)

    def damping_matrix(self, M: np.ndarray, K: np.ndarray, D: np.ndarray | None = None) -> np.ndarray | None:
        """The total damping matrix at one configuration: ``D`` plus the Rayleigh or modal part (None: undamped)."""
        if self.damping is None:
            return D
        extra = self.damping.matrix(M, K)
        return extra if D is None else D + extra

    # ---------------------------------------------------------------------------------------
    def _check_matrices(self) -> None:
        for label, X in (("M", self.M), ("K", self.K), ("D", self.D)):
            if X is None:
                continue
            for k, (_, Xk) in enumerate(X.terms):
                if np.abs(Xk - Xk.T).max(initial=0.0) > CHECK_RTOL * max(np.abs(Xk).max(initial=0.0), 1e-300):
                    raise FlexredValueError(
                        f"{label}: affine term {k} matrix is not symmetric; {label} must be symmetric"
                    )
            if X.symbolic is not None:
                S = X.symbolic
                for i in range(S.shape[0]):
                    for j in range(i + 1, S.shape[1]):
                        diff = S[i, j] - S[j, i]
                        if diff != 0 and sp.expand(diff) != 0 and sp.simplify(diff) != 0:
                            raise FlexredValueError(
                                f"{label} is not symmetric: {label}[{i}, {j}] = {S[i, j]} but {label}[{j}, {i}] = {S[j, i]}"
                            )
        if self.parameter_defaults is None and self.parameters:
            return  # nothing numeric to check without values; second_order checks every model it makes
        rng = np.random.default_rng(0)
        samples = np.vstack([np.zeros(len(self.angles)), rng.uniform(-np.pi, np.pi, (3, len(self.angles)))])
        mats = self.evaluate(samples, None)
        for label in ("M", "K") + (("D",) if self.D is not None else ()):
            X = mats[label]
            eig = np.linalg.eigvalsh(0.5 * (X + np.swapaxes(X, 1, 2)))
            scale = np.maximum(np.abs(eig).max(axis=1), np.finfo(float).tiny)
            bad = eig[:, 0] < -CHECK_RTOL * scale
            if bad.any():
                k = int(np.argmax(bad))
                what = {
                    "M": "indefinite (a negative eigenvalue)",
                    "K": "has negative eigenvalues",
                    "D": "has negative eigenvalues",
                }[label]
                raise FlexredValueError(
                    f"{label} {what} at {dict(zip(self.angle_names, samples[k].round(4).tolist()))} rad with the default "
                    f"parameters: smallest eigenvalue {eig[k, 0]:.4g}; {label} must be positive semidefinite"
                )


def _urdf_name(robot: str) -> str:
    """An identifier from a URDF robot name (other characters become ``_``)."""
    import re

    text = re.sub(r"[^A-Za-z0-9_]", "_", robot)
    return text if text.isidentifier() else f"urdf_{text}"


def _check_name(name) -> str:
    if not isinstance(name, str) or not name.isidentifier():
        raise FlexredValueError(f"name = {name!r} must be an identifier (letters, digits, _), e.g. 'two_link'")
    return name


def _rebuild(name, M, K, D, B, C, angles, parameters, defaults, coordinates, inputs, outputs, damping, units, description,
             C_velocity=None, C_acceleration=None, equilibrium=None):  # fmt: skip
    return ArmModel(name=name, M=M, K=K, D=D, B=B, C=C, angles=angles, parameters=parameters,
                    parameter_defaults=None if defaults is None else MappingProxyType(defaults), coordinates=coordinates,
                    inputs=inputs, outputs=outputs, damping=damping,
                    units=units_spec(units, coordinates, inputs, outputs), description=description,
                    C_velocity=C_velocity, C_acceleration=C_acceleration, equilibrium=equilibrium)  # fmt: skip
