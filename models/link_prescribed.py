r"""A chain's links driven by prescribed joint-angle motions (rheonomic joints), from its energies.

With the joint angles prescribed, ``q(t)``, the link coordinates ``e`` follow the Lagrange
equations of their own rows (the joint rows would give the torques that realize the motion):

.. math::

    \frac{d}{dt}\frac{\partial T}{\partial \dot e} - \frac{\partial T}{\partial e} + \frac{\partial U}{\partial e} = 0
    \;\Longrightarrow\;
    M_{ee}\,\ddot e = -M_{eq}\,\ddot q - \frac{\partial^2 T}{\partial \dot e\,\partial x}\dot x
                      + \frac{\partial T}{\partial e} - \frac{\partial U}{\partial e},

``x = (q, e)``, all of it by casadi AD from the chain's ``T``, ``U`` (foreshortening, gravity and
the centrifugal and Coriolis loads of the motion included), integrated by CVODES (BDF). This is
the model of a joint held on its trajectory by an ideal servo. It needs no equilibrium at rest,
so it takes a chain under gravity (start it from :func:`flexred.models.link_statics.loaded_equilibrium`).

Examples
--------
>>> import numpy as np
>>> from flexred.models.links import flexible_link, planar_chain
>>> chain = planar_chain([flexible_link(1.0, 60.0, 0.4, tip_mass=0.1, n_modes=2)])
>>> run = prescribed_joint_motion(chain, lambda t: [quintic_angle(t, 0.0, 1.0, 1.0)], np.linspace(0, 1, 11))
>>> run.outputs["defl1"].shape
(11,)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from flexred.errors import FlexredValueError, IntegrationError

__all__ = ["PrescribedMotion", "prescribed_joint_motion", "quintic_angle"]


def quintic_angle(t, start: float, stop: float, duration: float):
    """A rest-to-rest quintic from ``start`` to ``stop`` [rad] over ``duration`` [s], held after (casadi SX in ``t``).

    ``s = τ³(10 - 15τ + 6τ²)``, ``τ = clip(t / duration, 0, 1)``: zero rate and acceleration at both ends.
    """
    import casadi

    tau = casadi.fmin(casadi.fmax(t / float(duration), 0.0), 1.0)
    return float(start) + (float(stop) - float(start)) * tau**3 * (10 - 15 * tau + 6 * tau**2)


@dataclass(frozen=True)
class PrescribedMotion:
    """A simulation of a chain's links under prescribed joint motions.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Time grid [s].
    angles : numpy.ndarray, shape (N, n_joints)
        The prescribed joint angles [rad].
    coordinates : tuple of str
        The link coordinates ``e`` (n).
    e, e_dot : numpy.ndarray, shape (N, n)
        Link coordinates and rates along the grid.
    outputs : dict of numpy.ndarray, shape (N,)
        ``chain.outputs`` along the grid (e.g. ``defl<i>`` [m]).
    """

    t: Any = field(repr=False)
    angles: Any = field(repr=False)
    coordinates: tuple[str, ...]
    e: Any = field(repr=False)
    e_dot: Any = field(repr=False)
    outputs: dict = field(repr=False)


def prescribed_joint_motion(chain, angles_of_time: Callable, t: Sequence[float], *, e0: Sequence[float] | None = None,
                            e_dot0: Sequence[float] | None = None, parameters: Mapping | None = None,
                            rtol: float = 1e-9, atol: float = 1e-12) -> PrescribedMotion:  # fmt: skip
    """Integrate the link coordinates of ``chain`` with the joint angles prescribed.

    Parameters
    ----------
    chain : flexred.models.links.ChainEnergies
    angles_of_time : callable
        ``angles_of_time(t)`` -> one casadi expression per joint (order ``chain.angles``) of the
        casadi SX symbol ``t`` [s], twice differentiable (e.g. :func:`quintic_angle`); rates and
        accelerations by AD.
    t : sequence of float, shape (N,)
        Increasing time grid [s]; the simulation starts at ``t[0]``.
    e0, e_dot0 : sequence of float, optional
        Initial link coordinates and rates (default zero; for a start at rest under gravity pass
        ``loaded_equilibrium(chain, angles at t[0]).deflection``).
    parameters : mapping symbol -> value, optional
    rtol, atol : float
        CVODES tolerances.

    Returns
    -------
    PrescribedMotion

    Raises
    ------
    FlexredValueError
        A bad time grid, a wrong number of angle expressions or initial values.
    IntegrationError
        CVODES fails (e.g. too much work for tolerances too tight for the stiffest mode).
    """
    import casadi

    from flexred.codegen.generate import sympy_to_casadi
    from flexred.models.solver_calls import solver_call

    grid = np.asarray(t, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0):
        raise FlexredValueError(f"t must be an increasing 1-D grid of >= 2 finite times [s], got shape {grid.shape}")
    angle_syms = [chain.coordinate(a) for a in chain.angles]
    rate_of = dict(zip(chain.coordinates, chain.velocities))
    e_syms = [c for c in chain.coordinates if c not in angle_syms]
    n, m = len(e_syms), len(angle_syms)
    e0 = np.zeros(n) if e0 is None else np.asarray(e0, dtype=float).ravel()
    e_dot0 = np.zeros(n) if e_dot0 is None else np.asarray(e_dot0, dtype=float).ravel()
    if e0.shape != (n,) or e_dot0.shape != (n,):
        raise FlexredValueError(f"e0 and e_dot0 need {n} values each (coordinates {[s.name for s in e_syms]}), "
                                f"got {e0.size} and {e_dot0.size}")  # fmt: skip
    params = dict(parameters or {})
    time = casadi.SX.sym("t")
    q = angles_of_time(time)
    if len(q) != m:
        raise FlexredValueError(f"angles_of_time must return {m} angles (order {chain.angles}), got {len(q)}")
    q = casadi.densify(casadi.vertcat(*q))  # dense: a held joint's rate is a structural zero
    qd = casadi.densify(casadi.jacobian(q, time))
    qdd = casadi.densify(casadi.jacobian(qd, time))
    e, ed = casadi.SX.sym("e", n), casadi.SX.sym("e_dot", n)
    qs, qds = casadi.SX.sym("q", m), casadi.SX.sym("q_dot", m)
    symbols = angle_syms + [rate_of[s] for s in angle_syms] + e_syms + [rate_of[s] for s in e_syms] + list(params)
    sx = [qs[i] for i in range(m)] + [qds[i] for i in range(m)] + [e[i] for i in range(n)] + [ed[i] for i in range(n)]
    sx += [casadi.SX(float(v)) for v in params.values()]
    outs = list(chain.outputs)
    exprs = sympy_to_casadi([chain.T, chain.U] + [chain.outputs[k] for k in outs], symbols, sx)
    T, U, out_exprs = exprs[0], exprs[1], exprs[2:]
    p_e = casadi.gradient(T, ed)
    M_ee, M_eq = casadi.jacobian(p_e, ed), casadi.jacobian(p_e, qds)
    x, xd = casadi.vertcat(qs, e), casadi.vertcat(qds, ed)
    rhs = (
        -casadi.mtimes(M_eq, qdd)
        - casadi.mtimes(casadi.jacobian(p_e, x), xd)
        + casadi.gradient(T, e)
        - casadi.gradient(U, e)
    )
    edd = casadi.solve(M_ee, rhs)
    edd = casadi.substitute([edd], [qs, qds], [q, qd])[0]
    tau = casadi.SX.sym("tau")  # the clock as a state
    state = casadi.vertcat(e, ed, tau)
    ode = casadi.substitute([casadi.vertcat(ed, edd, 1.0)], [time], [tau])[0]
    F = casadi.integrator("prescribed", "cvodes", {"x": state, "ode": ode}, float(grid[0]), grid[1:],
                          {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})  # fmt: skip
    x0 = np.concatenate([e0, e_dot0, [grid[0]]])
    try:
        with solver_call():  # interrupts delivered, casadi's failure printout captured
            xf = np.array(F(x0=x0)["xf"], dtype=float)
    except RuntimeError as exc:  # CVODES: too much work, convergence failures
        detail = str(exc).strip().splitlines()[-1]
        raise IntegrationError(f"the prescribed joint motion could not be integrated over t = [{grid[0]:g}, {grid[-1]:g}] s "
                               f"(rtol={rtol:g}, atol={atol:g}): {detail}") from None  # fmt: skip
    X = np.column_stack([x0, xf]).T  # (N, 2n + 1)
    angles = casadi.Function("angles", [time], [q])
    A = np.array([np.array(angles(tk), dtype=float).ravel() for tk in grid])
    out_fn = casadi.Function("outputs", [qs, e], [casadi.vertcat(*out_exprs)])
    Y = np.array([np.array(out_fn(A[k], X[k, :n]), dtype=float).ravel() for k in range(grid.size)])
    return PrescribedMotion(grid, A, tuple(s.name for s in e_syms), X[:, :n], X[:, n:2 * n],
                            {k: Y[:, j] for j, k in enumerate(outs)})  # fmt: skip
