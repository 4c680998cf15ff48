"""A small hand-built :class:`~flexred.models.manipulator.symbolic.SymbolicModel` for tests and benchmarks.

Two point masses on a spatial two-link arm with one flexible tip deflection per link
(coordinates ``θ1, θ2, v2, θ3, v3``): ``M(θ)`` is the Hessian of the kinetic energy in the
velocities at zero deflection and ``K(θ)`` the Hessian of the potential energy, so both
depend on the angles through sines and cosines, and ``M`` is symmetric positive definite
for positive masses, inertias and lengths. It exercises the code generator independently of
the (slower) derivation of the manipulator in :mod:`flexred.models.manipulator`.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np
import sympy as sp

from flexred.models.manipulator.symbolic import SymbolicModel

__all__ = ["toy_model", "TOY_PARAMETER_NAMES"]

TOY_PARAMETER_NAMES = ("J1", "J2", "J3", "m2", "m3", "l2", "l3", "k2", "k3", "kc")


@lru_cache(maxsize=None)
def toy_model(name: str = "toy") -> SymbolicModel:
    """Return the toy model (5 coordinates, 3 inputs, 3 outputs, 10 parameters).

    Parameters
    ----------
    name : str
        Name given to the model (a Python identifier).

    Returns
    -------
    SymbolicModel
        ``source_hash`` is the SHA-256 of the energies' ``srepr`` and the name.
    """
    t = sp.Symbol("t")
    angles = sp.symbols("theta1 theta2 theta3", real=True)
    J1, J2, J3, m2, m3, l2, l3, k2, k3, kc = parameters = sp.symbols(" ".join(TOY_PARAMETER_NAMES), positive=True)
    q_names = ("theta1", "theta2", "v2", "theta3", "v3")
    q_funcs = [sp.Function(nm)(t) for nm in q_names]
    th1, th2, v2, th3, v3 = q_funcs
    # the arm's plane is turned by θ1 about the vertical axis; (x, z) are in-plane coordinates
    x2 = l2 * sp.cos(th2) - v2 * sp.sin(th2)
    z2 = l2 * sp.sin(th2) + v2 * sp.cos(th2)
    x3 = x2 + l3 * sp.cos(th2 + th3) - v3 * sp.sin(th2 + th3)
    z3 = z2 + l3 * sp.sin(th2 + th3) + v3 * sp.cos(th2 + th3)
    r2 = sp.Matrix([x2 * sp.cos(th1), x2 * sp.sin(th1), z2])
    r3 = sp.Matrix([x3 * sp.cos(th1), x3 * sp.sin(th1), z3])
    qd = [sp.diff(q, t) for q in q_funcs]
    T = (J1 * qd[0] ** 2 + J2 * qd[1] ** 2 + J3 * qd[3] ** 2) / 2
    T += m2 * r2.diff(t).dot(r2.diff(t)) / 2 + m3 * r3.diff(t).dot(r3.diff(t)) / 2
    # a coupling spring whose lever arm depends on θ3 and on the (fixed) diagonal length
    U = k2 * v2**2 / 2 + k3 * v3**2 / 2 + kc * (v2 * sp.cos(th3) + v3 * l2 / sp.sqrt(l2**2 + l3**2)) ** 2 / 2
    q_syms = sp.symbols("q0:5")
    qd_syms = sp.symbols("qd0:5")
    to_syms = {d: s for d, s in zip(qd, qd_syms)}
    to_syms.update({q: s for q, s in zip(q_funcs, q_syms)})
    T_s = T.subs(to_syms)
    U_s = U.subs({q: s for q, s in zip(q_funcs, q_syms)})
    at_rest = {q_syms[0]: angles[0], q_syms[1]: angles[1], q_syms[2]: 0, q_syms[3]: angles[2], q_syms[4]: 0}
    M = sp.hessian(T_s, qd_syms).subs(at_rest)
    K = sp.hessian(U_s, q_syms).subs(at_rest)
    M = M.applyfunc(sp.expand)
    K = K.applyfunc(sp.expand)
    B = np.zeros((5, 3))
    B[0, 0] = B[1, 1] = B[3, 2] = 1.0
    C = B.T.copy()
    B.setflags(write=False)
    C.setflags(write=False)
    digest = hashlib.sha256(f"{name}|{sp.srepr(T_s)}|{sp.srepr(U_s)}".encode()).hexdigest()
    return SymbolicModel(
        name=name,
        M=sp.ImmutableMatrix(M),
        K=sp.ImmutableMatrix(K),
        B=B,
        C=C,
        angles=tuple(angles),
        parameters=tuple(parameters),
        coordinates=q_names,
        inputs=("tau1", "tau2", "tau3"),
        outputs=("theta1", "theta2", "theta3"),
        source_hash=digest,
    )
