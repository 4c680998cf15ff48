r"""The static equilibrium of a gravity-loaded arm as closed-form functions of the box angles.

A parametric model of a gravity-loaded arm (docs/lpv.md, *Gravity*) is a model of the deviations
``δq = q − q*(θ)``, ``δu = u − τ*(θ)`` from the static equilibrium. :class:`EquilibriumMap` carries
what maps a plant onto it:

* ``e*(θ) = Σ_k f_k(θ) E_k`` the static deflections and ``τ*(θ) = Σ_k f_k(θ) T_k`` the holding
  torques, with ``f_k`` trigonometric monomials of the box angles
  (a :class:`~flexred.codegen.affine.TrigBasis` without denominators);
* ``q*(θ) = S θ + q_0 + P e*(θ)``: the full coordinates of the equilibrium (``S`` places the box angles,
  ``q_0`` the fixed angles, ``P`` the deflections).

Numeric only (no sympy); it evaluates batched with numpy, as casadi SX in closed form
(:meth:`EquilibriumMap.casadi`) and is stored beside the reduced coefficients
(:meth:`EquilibriumMap.to_arrays`, :meth:`EquilibriumMap.from_arrays`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from flexred.arrays import read_only_copy
from flexred.codegen.affine import TrigBasis
from flexred.errors import DimensionError

__all__ = ["EquilibriumMap", "ARRAY_PREFIX"]

#: Prefix of the equilibrium's arrays in the coefficient files (``equilibrium_deflection``, ...).
ARRAY_PREFIX = "equilibrium_"

_NUMERIC = ("deflection", "holding_torque", "selection", "offset", "placement")


@dataclass(frozen=True, eq=False)
class EquilibriumMap:
    """``e*(θ)``, ``τ*(θ)`` and ``q*(θ)`` of a gravity-loaded arm over a box of angles.

    Attributes
    ----------
    basis : TrigBasis
        Coefficient functions ``f_k`` (n_f) of the box angles [rad] (no denominators).
    deflection : ndarray (n_f, n_e)
        ``E_k``: ``e*(θ) = Σ f_k(θ) E_k`` [units of the deflection coordinates].
    holding_torque : ndarray (n_f, m)
        ``T_k``: ``τ*(θ) = Σ f_k(θ) T_k`` [input units].
    selection : ndarray (n, n_a)
        ``S``: the full coordinate of each box angle.
    offset : ndarray (n,)
        ``q_0``: the fixed angles [rad] in their coordinates (0 elsewhere).
    placement : ndarray (n, n_e)
        ``P``: the full coordinate of each deflection.
    deflections : tuple of str
        Names of the deflection coordinates (``arm.equilibrium.deflections``).
    inputs : tuple of str
    gravity : tuple of 3 float
        The free-fall vector in the base frame [m/s²].
    units : dict
        ``{"deflections": [...], "inputs": [...], "coordinates": [...]}`` (one unit per name).
    account : dict
        How ``e*``, ``τ*`` (and ``M``, ``K``, ``C``) were made: ``kind`` ``"exact"`` or ``"fit"``, the
        fit's degree, sizes and measured relative errors (docs/lpv.md, *Gravity*).
    """

    basis: TrigBasis
    deflection: np.ndarray
    holding_torque: np.ndarray
    selection: np.ndarray
    offset: np.ndarray
    placement: np.ndarray
    deflections: tuple[str, ...]
    inputs: tuple[str, ...]
    gravity: tuple[float, float, float]
    units: dict
    account: dict

    def __post_init__(self) -> None:
        for name in _NUMERIC:
            object.__setattr__(self, name, read_only_copy(getattr(self, name)))
        nf, na = self.basis.size, len(self.basis.angle_names)
        n, ne, m = self.offset.shape[0], len(self.deflections), len(self.inputs)
        expected = {"deflection": (nf, ne), "holding_torque": (nf, m), "selection": (n, na), "placement": (n, ne)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise DimensionError(f"EquilibriumMap: {name} has shape {getattr(self, name).shape}, expected {shape}")
        if self.basis.den_coef.shape[0]:
            raise DimensionError("EquilibriumMap: the basis must have no denominators (trigonometric polynomials)")
        object.__setattr__(self, "deflections", tuple(str(d) for d in self.deflections))
        object.__setattr__(self, "inputs", tuple(str(u) for u in self.inputs))
        object.__setattr__(self, "gravity", tuple(float(g) for g in self.gravity))
        object.__setattr__(self, "units", json.loads(json.dumps(dict(self.units))))
        object.__setattr__(self, "account", json.loads(json.dumps(dict(self.account))))

    @property
    def angle_names(self) -> tuple[str, ...]:
        return self.basis.angle_names

    def __call__(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """``(e* (N, n_e), τ* (N, m))`` at the configurations ``theta`` (N, n_a) [rad]."""
        f = self.basis(theta)
        return f @ self.deflection, f @ self.holding_torque

    def coordinates(self, theta) -> np.ndarray:
        """``q*(θ) = S θ + q_0 + P e*(θ)``, shape (N, n): the full coordinates of the equilibrium."""
        theta = self.basis.check_theta(theta)
        e, _ = self(theta)
        return theta @ self.selection.T + self.offset[None, :] + e @ self.placement.T

    def casadi(self, theta):
        """``(q*, e*, τ*)`` as casadi expressions of a symbolic ``theta`` (n_a), closed form."""
        import casadi as ca

        f = self.basis.casadi(theta)
        e = ca.mtimes(ca.DM(self.deflection.T), f) if self.deflection.size else ca.SX.zeros(0, 1)
        tau = ca.mtimes(ca.DM(self.holding_torque.T), f)
        q = ca.mtimes(ca.DM(self.selection), theta) + ca.DM(self.offset)
        if self.deflection.size:
            q = q + ca.mtimes(ca.DM(self.placement), e)
        return q, e, tau

    def description(self) -> str:
        """One line for reports and manifests."""
        g = ", ".join(f"{v:g}" for v in self.gravity)
        return f"deviations from the static equilibrium under gravity g = ({g}) m/s^2"

    def as_json(self) -> dict:
        """What a manifest or report says about the equilibrium (JSON-ready)."""
        return {
            "linearized_about": self.description(),
            "gravity": {"vector": list(self.gravity), "units": "m/s^2"},
            "deflections": [{"name": d, "unit": u} for d, u in zip(self.deflections, self.units["deflections"])],
            "holding_torques": [{"name": i, "unit": u} for i, u in zip(self.inputs, self.units["inputs"])],
            "state": "x = [V^T (q - q*(theta)); V^T qdot] (rom_deviation); input u - tau*(theta)",
            "fit": dict(self.account),
        }

    # --- storage (beside the reduced coefficients) ----------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {ARRAY_PREFIX + name: np.ascontiguousarray(getattr(self, name), dtype=float) for name in _NUMERIC}
        out[ARRAY_PREFIX + "cos_powers"] = np.ascontiguousarray(self.basis.cos_powers)
        out[ARRAY_PREFIX + "sin_powers"] = np.ascontiguousarray(self.basis.sin_powers)
        return out

    def attrs(self) -> dict:
        return {
            "deflections": list(self.deflections),
            "inputs": list(self.inputs),
            "gravity": list(self.gravity),
            "units": self.units,
            "account": self.account,
            "n": int(self.offset.shape[0]),
            "n_terms": int(self.basis.size),
        }

    @classmethod
    def from_arrays(cls, arrays: dict, attrs: dict, angle_names) -> "EquilibriumMap":
        """The map from :meth:`to_arrays` and :meth:`attrs` (``.mat`` arrays are reshaped by the attributes)."""
        na, nf, n = len(angle_names), int(attrs["n_terms"]), int(attrs["n"])
        ne, m = len(attrs["deflections"]), len(attrs["inputs"])
        shapes = {"deflection": (nf, ne), "holding_torque": (nf, m), "selection": (n, na), "offset": (n,),
                  "placement": (n, ne), "cos_powers": (nf, na), "sin_powers": (nf, na)}  # fmt: skip
        a = {k: np.asarray(arrays[ARRAY_PREFIX + k]).reshape(s) for k, s in shapes.items()}
        basis = TrigBasis(
            angle_names=tuple(angle_names),
            cos_powers=a["cos_powers"].astype(np.int64),
            sin_powers=a["sin_powers"].astype(np.int64),
            denominator=np.full(nf, -1, dtype=np.int64),
            den_coef=np.zeros((0, 0)),
            den_cos_powers=np.zeros((0, 0, na), dtype=np.int64),
            den_sin_powers=np.zeros((0, 0, na), dtype=np.int64),
        )
        return cls(basis=basis, **{k: a[k] for k in _NUMERIC}, deflections=tuple(attrs["deflections"]),
                   inputs=tuple(attrs["inputs"]), gravity=tuple(attrs["gravity"]), units=attrs["units"],
                   account=attrs["account"])  # fmt: skip
