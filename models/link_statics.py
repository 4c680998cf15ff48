r"""Static equilibrium of a chain's links under gravity with the joints held, and the small vibrations about it.

:func:`flexred.models.links.locked_linearization` linearizes about zero deflection and refuses a
configuration where gravity acts across a link (zero deflection is then no equilibrium). Here the
link coordinates ``e`` first find their static equilibrium ``e*`` with the joint angles held,

.. math::

    \frac{\partial U}{\partial e}(\theta, e^*) = 0 \qquad (\text{Newton; exact in one step for } U
    \text{ quadratic in } e,\ \text{as for a chain's energies}),

and the vibrations are those of ``M(θ, e*) δë + K(θ, e*) δe = 0`` with ``M = ∂²T/∂ė²`` and
``K = ∂²U/∂e²`` at ``e*`` (the bending stiffness plus the geometric stiffness of the gravity
preload carried by the foreshortening terms). Joints held at rest: no gyroscopic or centrifugal
terms.

Examples
--------
>>> from flexred.models.links import flexible_link, planar_chain
>>> chain = planar_chain([flexible_link(1.0, 60.0, 0.4, tip_mass=0.1, n_modes=3)], gravity=(0.0, -9.81))
>>> eq = loaded_equilibrium(chain, [0.0])              # horizontal: the link sags
>>> round(float(eq.outputs["defl1"]), 4)               # w(L) [m], down
-0.0136
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from flexred.errors import FlexredValueError

__all__ = ["LoadedEquilibrium", "loaded_equilibrium"]


@dataclass(frozen=True)
class LoadedEquilibrium:
    """A chain's static equilibrium with the joints held, and the linearization about it.

    Attributes
    ----------
    angles_rad : tuple of float
        The held joint angles [rad] (order of ``chain.angles``).
    coordinates : tuple of str
        The link coordinates ``e`` (n).
    deflection : numpy.ndarray, shape (n,)
        ``e*`` [m or rad per coordinate].
    M, K : numpy.ndarray, shape (n, n)
        Mass and stiffness (bending + geometric stiffness of the preload) about ``e*`` (SI).
    outputs : dict
        ``chain.outputs`` evaluated at the equilibrium (e.g. ``defl<i>`` [m], ``tip<i>_x`` [m]).
    iterations : int
        Newton steps taken.
    """

    angles_rad: tuple[float, ...]
    coordinates: tuple[str, ...]
    deflection: Any = field(repr=False)
    M: Any = field(repr=False)
    K: Any = field(repr=False)
    outputs: dict = field(repr=False)
    iterations: int = 0

    def frequencies(self, count: int | None = None) -> np.ndarray:
        """Natural frequencies [rad/s] about the equilibrium, ascending; ``-sqrt(|ω²|)`` marks a divergence
        (an unstable equilibrium, e.g. a link standing up beyond its buckling load)."""
        import scipy.linalg

        w2 = scipy.linalg.eigh(self.K, self.M, eigvals_only=True)
        w = np.sign(w2) * np.sqrt(np.abs(w2))
        return w if count is None else w[:count]


def loaded_equilibrium(chain, angles_rad: Sequence[float], *, parameters: Mapping | None = None, tol: float = 1e-12,
                       max_iterations: int = 20) -> LoadedEquilibrium:  # fmt: skip
    """Solve ``∂U/∂e = 0`` for the link coordinates with the joints held at ``angles_rad``, and linearize there.

    Parameters
    ----------
    chain : flexred.models.links.ChainEnergies
    angles_rad : sequence of float
        Joint angles [rad], in the order of ``chain.angles``.
    parameters : mapping symbol -> value, optional
        Values of the energies' free symbols.
    tol : float
        Newton stops when the step's largest entry is below ``tol`` times ``max(1, |e|)``.
    max_iterations : int

    Returns
    -------
    LoadedEquilibrium

    Raises
    ------
    FlexredValueError
        Wrong number of angles; Newton does not converge, or the stiffness at the iterate is
        singular (the message names the configuration).
    """
    import casadi

    from flexred.codegen.generate import sympy_to_casadi

    angle_syms = [chain.coordinate(a) for a in chain.angles]
    if len(angles_rad) != len(angle_syms):
        raise FlexredValueError(
            f"give {len(angle_syms)} joint angles (order {chain.angles}), got angles_rad={list(angles_rad)!r}"
        )
    rate_of = dict(zip(chain.coordinates, chain.velocities))
    params = dict(parameters or {})
    e = [c for c in chain.coordinates if c not in angle_syms]
    ed = [rate_of[c] for c in e]
    # joints held at rest: joint rates zero
    held = angle_syms + [rate_of[s] for s in angle_syms] + list(params)
    held_values = [float(v) for v in angles_rad] + [0.0] * len(angle_syms) + [float(v) for v in params.values()]
    x, xd, h = casadi.SX.sym("e", len(e)), casadi.SX.sym("e_dot", len(e)), casadi.SX.sym("held", len(held))
    outs = list(chain.outputs)
    exprs = sympy_to_casadi([chain.T, chain.U] + [chain.outputs[k] for k in outs], e + ed + held,
                            [x[i] for i in range(len(e))] + [xd[i] for i in range(len(e))] + [h[i] for i in range(len(held))])  # fmt: skip
    T, U, out_exprs = exprs[0], exprs[1], exprs[2:]
    grad, hess = casadi.gradient(U, x), casadi.hessian(U, x)[0]
    newton = casadi.Function("newton", [x, h], [grad, hess])
    mass = casadi.Function("mass", [x, xd, h], [casadi.hessian(T, xd)[0]])
    output = casadi.Function("outputs", [x, h], [casadi.vertcat(*out_exprs)])
    where = f"angles_rad={[float(v) for v in angles_rad]!r} ({', '.join(chain.angles)})"
    ek = np.zeros(len(e))
    for k in range(1, max_iterations + 1):
        g, H = (np.array(v, dtype=float) for v in newton(ek, held_values))
        try:
            step = np.linalg.solve(H, -g.ravel())
        except np.linalg.LinAlgError:
            raise FlexredValueError(f"static equilibrium at {where}: the link stiffness ∂²U/∂e² is singular at "
                                    f"e={ek.tolist()!r}") from None  # fmt: skip
        ek = ek + step
        if not np.all(np.isfinite(ek)):
            raise FlexredValueError(f"static equilibrium at {where}: Newton diverged (e={ek.tolist()!r})")
        if np.abs(step).max() <= tol * max(1.0, np.abs(ek).max()):
            break
    else:
        raise FlexredValueError(f"static equilibrium at {where}: Newton did not converge in {max_iterations} steps "
                                f"(last step {np.abs(step).max():.3g}, e={ek.tolist()!r})")  # fmt: skip
    _, K = (np.array(v, dtype=float) for v in newton(ek, held_values))
    M = np.array(mass(ek, np.zeros(len(e)), held_values), dtype=float)
    values = np.array(output(ek, held_values), dtype=float).ravel()
    return LoadedEquilibrium(tuple(float(v) for v in angles_rad), tuple(s.name for s in e), ek, M, K,
                             {k: float(v) for k, v in zip(outs, values)}, k)  # fmt: skip
