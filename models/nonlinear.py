r"""The nonlinear plant: equations of motion from ``T`` and ``U`` by automatic differentiation.

The energies (sympy) are translated once into casadi ``SX``
(:func:`flexred.codegen.generate.sympy_to_casadi`, a fraction of a second); everything else is
automatic differentiation, never the sympy Lagrange equations of
:mod:`flexred.models.manipulator.lagrange` (19 s to derive, a 3.5 MB export).

Massless coordinates
--------------------
The links are massless, so the mass matrix ``∂²T/∂q̇²`` of the 13 coordinates is singular. It is
worse than singular: its rank *changes*. At zero deflection it has rank 7 (the six tip rotations
of :mod:`flexred.models.manipulator.condense`, in the adapted coordinates, are massless); at a
deflected state its rank is 8 (the tip mass's distance from joint 3, ``sqrt(ℓ3² + v_y3² + v_z3²)``,
varies with the deflection and the 8th singular value grows like ``m3 (v/ℓ3)²``; measured in
``tests/test_nonlinear.py::test_literal_mass_matrix_changes_rank``). The literal equations of eq. 8
are therefore not a semi-explicit index-1 DAE, and no ODE solver can integrate them as they are.

This plant uses the adapted coordinates ``q = q(a, c)`` (retained ``a``, massless ``c``) and
imposes the massless coordinates' static equilibrium as a holonomic constraint,

.. math::

    \frac{\partial U}{\partial c}(a, c) = 0 \quad\Longrightarrow\quad
    c = c(a) = -H_{cc}(a)^{-1} g_c(a),

(``U`` is quadratic in ``c`` at fixed ``a``: ``H_cc`` is the algebraic Jacobian, checked
nonsingular), which is exact static condensation extended to large motion. What is neglected is
the inertia force on the ``c`` directions, ``(M_ca ä + M_cc c̈ + ...)``, which vanishes at zero
deflection and is of first order in the deflection elsewhere. The reduced Lagrangian

.. math::

    L(a, \dot a) = T\big(q(a), J(a)\dot a\big) - U\big(q(a)\big), \qquad
    q(a) = q(a, c(a)),\quad J = \partial q/\partial a,

is regular and gives the ODE

.. math::

    M(a)\, \ddot a = J^T f(\tau) - \frac{\partial U}{\partial a}
        - \Big(\frac{\partial (M \dot a)}{\partial a}\, \dot a - \frac{\partial T}{\partial a}\Big),
    \qquad M(a) = \frac{\partial^2 T}{\partial \dot a^2},

integrated by CVODES. Its linearization at rest is exactly the condensed model
(``M(a) = S_aᵀ M S_a``, ``K = K_aa - K_ac K_cc⁻¹ K_ca``), and ``T + U`` is conserved in free
motion (both tested).

Units: physical (SI). With :data:`~flexred.models.manipulator.parameters.DEFAULT_PHYSICAL`
(``m3 = ℓ3 = Kb3 = 1``) the time unit is the report's normalized time ``τ = ω t``
(``ω = sqrt(Kb3/m3) = 1``) and the torques are normalized torques.

Examples
--------
>>> import numpy as np
>>> plant = nonlinear_plant()
>>> t = np.linspace(0.0, 1.0, 11)
>>> ds = plant.simulate(t, np.zeros((11, 3)), np.radians([0.0, 60.0, 60.0]))
>>> float(abs(ds["theta3"][-1] - np.radians(60.0))) < 1e-12
True
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import casadi
import numpy as np

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, IntegrationError, NonFiniteError
from flexred.models.solver_calls import SolverSession, solver_call
from flexred.arrays import read_only_copy

if TYPE_CHECKING:
    from flexred.codegen.library_cache import CompiledFunction

__all__ = [
    "NonlinearPlant",
    "nonlinear_plant",
    "nonlinear_plant_from_energies",
    "nonlinear_plant_from_arm_energies",
    "manipulator_outputs",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
]

#: Default relative and absolute tolerances of the CVODES integrator.
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-10
#: The step budget of CVODES per output interval of length ``dt``: ``MAX_STEPS`` plus
#: ``STEPS_PER_TIME_UNIT`` per time unit of ``dt`` (rounded up to ``MAX_STEPS`` times a power of
#: two), unless ``max_steps=`` says otherwise. It only stops a runaway integration (an
#: interval that would need more steps fails with ``IntegrationError`` saying so); a benign
#: motion on long output intervals gets the steps it needs.
MAX_STEPS = 5000
STEPS_PER_TIME_UNIT = 100_000


def step_budget(dt_max: float, max_steps: int | None = None) -> int:
    """The CVODES step budget of an output interval of length ``dt_max`` [s] (see :data:`MAX_STEPS`).

    Parameters
    ----------
    dt_max : float
        The longest output interval [s] the integrator is used for (> 0).
    max_steps : int, optional
        An explicit budget (>= 1) instead of the one scaled with ``dt_max``.

    Returns
    -------
    int

    Raises
    ------
    FlexredTypeError, FlexredValueError
        ``max_steps`` is not an integer >= 1.
    """
    if max_steps is not None:
        if isinstance(max_steps, bool) or not isinstance(max_steps, numbers.Integral) or max_steps < 1:
            raise FlexredValueError(
                f"max_steps={max_steps!r} is not allowed; an integer >= 1 (CVODES steps per output interval) is required"
            )
        return int(max_steps)
    scaled = MAX_STEPS + STEPS_PER_TIME_UNIT * float(dt_max)
    return MAX_STEPS * 2 ** max(0, math.ceil(math.log2(scaled / MAX_STEPS)))


def cvodes_options(rtol: float, atol: float, max_steps: int) -> dict:
    """casadi options of a CVODES integrator: tolerances, step budget, and no printing of its own
    (SUNDIALS warnings, statistics; failures are reported by the caller's exception)."""
    return {
        "abstol": atol,
        "reltol": rtol,
        "max_num_steps": int(max_steps),
        "disable_internal_warnings": True,
        "print_stats": False,
        "verbose": False,
        "show_eval_warnings": False,
    }


def integration_failure_detail(detail: str, max_steps: int, u=None) -> str:
    """What a CVODES failure message means, in words (the last line of casadi's message kept)."""
    text = detail.strip().splitlines()[-1] if detail.strip() else detail
    if "CV_TOO_MUCH_WORK" in detail:
        return (
            f"CVODES used up its step budget of {max_steps} steps in this interval (CV_TOO_MUCH_WORK): the motion "
            "needs more steps at these tolerances; pass a larger max_steps=, looser rtol/atol, or shorter "
            "output intervals"
        )
    if u is not None and np.any(np.asarray(u) != 0):
        return f"{text}; smaller torques, or a plant model valid for such motion, may be needed"
    return text


def _check_real_array(value, name: str, shape: tuple | None = None) -> np.ndarray:
    if isinstance(value, (str, bytes)) or value is None:
        raise FlexredTypeError(
            f"{name}={value!r} has type {type(value).__name__}; an array of real numbers is required"
        )
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{name}={value!r} is not an array of real numbers ({exc})") from None
    if shape is not None and arr.shape != shape:
        raise DimensionError(f"{name} has shape {arr.shape}; shape {shape} is required")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise NonFiniteError(f"{name}{list(where)}={arr[where]} is not finite; finite values are required")
    return arr


def check_time_grid(t) -> np.ndarray:
    """Validate a time grid: 1-d, at least two finite, strictly increasing values [s].

    Raises
    ------
    FlexredTypeError, DimensionError, NonFiniteError, FlexredValueError
    """
    arr = _check_real_array(t, "t")
    if arr.ndim != 1 or arr.size < 2:
        raise DimensionError(f"t has shape {arr.shape}; a 1-d grid of at least 2 times [s] is required")
    dt = np.diff(arr)
    if not (dt > 0).all():
        k = int(np.argmin(dt > 0))
        raise FlexredValueError(
            f"t is not strictly increasing: t[{k + 1}] - t[{k}] = {dt[k]!r} (dt <= 0); strictly increasing times are required"
        )
    return arr


@dataclass(frozen=True, eq=False)
class NonlinearPlant:
    """A nonlinear Lagrangian plant ``M(a) ä + h(a, ȧ) + ∂U/∂a = B(a) u`` with named outputs.

    Built by :func:`nonlinear_plant` (the manipulator) or :func:`nonlinear_plant_from_energies`
    (any ``T``, ``U``). The state is ``x = [a; ȧ]``.

    Attributes
    ----------
    name : str
        Label of the plant.
    coordinates : tuple of str
        The retained (differential) coordinates ``a`` (n).
    condensed : tuple of str
        The massless coordinates ``c`` solved from ``∂U/∂c = 0`` (may be empty).
    original_coordinates : tuple of str
        The coordinates the energies are written in (``q = q(a, c)``).
    inputs : tuple of str
        Input names (m).
    outputs : tuple of str
        Output names (p), see :attr:`output_units`.
    output_units : tuple of str
        Unit of each output.
    coordinate_units : tuple of str
        Unit of each retained coordinate.
    angles : tuple of str
        The coordinates that define a configuration at rest (all others are zero there).
    parameter_names : tuple of str
        Parameters of the casadi functions, in order.
    parameters : numpy.ndarray, shape (n_p,)
        The parameter values used by :meth:`simulate` (read-only).
    mass_matrix_function, rhs_function, ode_function, output_function, energy_function, algebraic_jacobian_function : casadi.Function
        ``M(a, p)``; ``rhs(a, ȧ, u, p)`` (the right-hand side of ``M ä = rhs``); ``ode(x, u, p) -> ẋ``;
        ``y(x, p)`` (outputs, then the original coordinates ``q``); ``E(x, p) -> (T, U)``;
        ``H_cc(a, p)`` (the algebraic Jacobian; 0 x 0 without massless coordinates). All casadi SX,
        with exact derivatives by automatic differentiation (for an MPC or an observer).
    damping_function : casadi.Function or None
        ``D(a, p)``, the damping matrix of the force ``-D(a) ȧ`` in ``rhs`` (None: undamped).
    gravity : tuple of 3 float or None
        The free-fall vector [m/s²] when the plant has gravity: it then starts and is linearized at the
        static equilibrium (:meth:`equilibrium`; :mod:`flexred.models.plant_gravity`).
    input_matrix_function : casadi.Function or None
        ``B(a, p) = ∂rhs/∂u`` at rest (for the equilibrium's holding inputs).
    compiled_ode : flexred.codegen.library_cache.CompiledFunction or None
        ``ode_function`` compiled to C (from the cache), which :meth:`simulate`, :meth:`step`
        and :meth:`ode` evaluate; None: they evaluate ``ode_function`` (see :attr:`right_hand_side`).
    """

    name: str
    coordinates: tuple[str, ...]
    condensed: tuple[str, ...]
    original_coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    coordinate_units: tuple[str, ...]
    angles: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameters: np.ndarray
    mass_matrix_function: casadi.Function = field(repr=False)
    rhs_function: casadi.Function = field(repr=False)
    ode_function: casadi.Function = field(repr=False)
    output_function: casadi.Function = field(repr=False)
    energy_function: casadi.Function = field(repr=False)
    algebraic_jacobian_function: casadi.Function = field(repr=False)
    stiffness_function: casadi.Function = field(repr=False)
    potential_gradient_function: casadi.Function | None = field(default=None, repr=False)
    damping_function: casadi.Function | None = field(default=None, repr=False)
    compiled_ode: CompiledFunction | None = field(default=None, repr=False)
    gravity: tuple[float, float, float] | None = None
    input_matrix_function: casadi.Function | None = field(default=None, repr=False)
    _integrators: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ sizes and states
    @property
    def n(self) -> int:
        """Number of retained coordinates (the state has ``2 n`` entries)."""
        return len(self.coordinates)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``a`` then ``ȧ`` (``<name>_dot``)."""
        return self.coordinates + tuple(f"{c}_dot" for c in self.coordinates)

    def rest_state(self, angles) -> np.ndarray:
        """The state at rest with zero deflection at the configuration ``angles`` [rad].

        Parameters
        ----------
        angles : array_like, shape (len(self.angles),)
            Values of :attr:`angles`, in that order [rad].

        Returns
        -------
        numpy.ndarray, shape (2 n,)
        """
        ang = _check_real_array(angles, "angles", (len(self.angles),))
        x = np.zeros(2 * self.n)
        for name, value in zip(self.angles, ang):
            x[self.coordinates.index(name)] = value
        return x

    def equilibrium(self, angles) -> tuple[np.ndarray, np.ndarray]:
        """The static equilibrium at ``angles`` [rad]: the state ``x*`` (2 n,) at rest and the holding input
        ``u*`` (m,) that keeps it there (the input offset of the linear model). Without gravity the rest state
        (zero deflection) and zero input, checked to be an equilibrium.

        Raises
        ------
        EquilibriumError
            Newton's method fails at ``angles`` (gravity plants; the configuration named).
        FlexredValueError
            A plant without gravity whose rest state at ``angles`` is no equilibrium.
        """
        if self.gravity is None:
            x = self.rest_state(angles)
            self._check_equilibrium(x[: self.n])
            return x, np.zeros(len(self.inputs))
        from flexred.models.plant_gravity import plant_equilibrium

        return plant_equilibrium(self, angles)

    def _check_state(self, x, name: str = "x0") -> np.ndarray:
        return _check_real_array(x, name, (2 * self.n,))

    @property
    def right_hand_side(self) -> str:
        """What :meth:`simulate` evaluates: ``"compiled C (<library>)"`` or ``"casadi SX"``."""
        return "casadi SX" if self.compiled_ode is None else f"compiled C ({self.compiled_ode.path})"

    def _integrated_ode(self) -> casadi.Function:
        """The function the integrators evaluate: the compiled library, else ``ode_function``."""
        return self.ode_function if self.compiled_ode is None else self.compiled_ode.function

    # ------------------------------------------------------------------ evaluations
    def mass_matrix(self, a) -> np.ndarray:
        """``M(a) = ∂²T/∂ȧ²`` (n x n) at the retained coordinates ``a``."""
        a = _check_real_array(a, "a", (self.n,))
        return np.array(self.mass_matrix_function(a, self.parameters))

    def linearize(self, angles) -> tuple[np.ndarray, np.ndarray]:
        """Mass and stiffness matrices of the linearization at rest at ``angles``.

        ``M = ∂²T/∂ȧ²`` and ``K = ∂²U/∂a²`` at ``a = rest_state(angles)[:n]``, ``ȧ = 0``, by
        automatic differentiation of the reduced energies (the velocity terms are quadratic in
        ``ȧ`` and contribute nothing at rest).

        Parameters
        ----------
        angles : array_like, shape (len(self.angles),)
            Configuration [rad].

        Returns
        -------
        M, K : numpy.ndarray, shape (n, n)
            Rows and columns in the order of :attr:`coordinates`.

        Raises
        ------
        FlexredValueError
            The rest state at ``angles`` is no equilibrium (``∂U/∂a ≠ 0``) of a plant built without
            ``gravity=``, so there is no linearization "at rest" there. With gravity the linearization
            is about the static equilibrium (:meth:`equilibrium`).
        """
        a = self.equilibrium(angles)[0][: self.n]  # rest state, or the static equilibrium under gravity
        return np.array(self.mass_matrix_function(a, self.parameters)), np.array(
            self.stiffness_function(a, self.parameters)
        )

    def damping_matrix(self, angles) -> np.ndarray:
        """The damping matrix ``D`` (n, n) of the linearization at rest at ``angles`` [rad] (zeros if undamped;
        at the static equilibrium under gravity)."""
        a = (self.rest_state(angles) if self.gravity is None else self.equilibrium(angles)[0])[: self.n]
        if self.damping_function is None:
            return np.zeros((self.n, self.n))
        return np.array(self.damping_function(a, self.parameters))

    def _check_equilibrium(self, a: np.ndarray) -> None:
        """Refuse a rest state that is no equilibrium (``∂U/∂a ≠ 0``; a plant without ``gravity=``)."""
        if self.potential_gradient_function is not None:
            _check_gradient_vanishes(self, self.potential_gradient_function, a)

    def algebraic_jacobian(self, a) -> np.ndarray:
        """``H_cc = ∂²U/∂c²`` at the retained coordinates ``a`` (nonsingular for a well-posed plant)."""
        a = _check_real_array(a, "a", (self.n,))
        return np.array(self.algebraic_jacobian_function(a, self.parameters))

    def ode(self, x, u) -> np.ndarray:
        """``ẋ = f(x, u)`` at one state and input (the right-hand side :meth:`simulate` integrates)."""
        x = self._check_state(x, "x")
        u = _check_real_array(u, "u", (len(self.inputs),))
        return np.array(self._integrated_ode()(x, u, self.parameters)).ravel()

    def energy(self, x) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, U)`` [J] at the state ``x`` (2 n,)."""
        x = self._check_state(x, "x")
        T, U = self.energy_function(x, self.parameters)
        return float(T), float(U)

    def output(self, x) -> dict[str, float]:
        """The named outputs at the state ``x`` (2 n,)."""
        x = self._check_state(x, "x")
        y = np.array(self.output_function(x, self.parameters)).ravel()
        return dict(zip(self.outputs, y[: len(self.outputs)].tolist()))

    # ------------------------------------------------------------------ integration
    def _integrator(
        self, steps: int | None, rtol: float, atol: float, method: str = "adams", max_steps: int = MAX_STEPS
    ):
        """The one-interval integrator (``steps=None``), its accumulation over ``steps > 0``
        intervals, or one integration over ``-steps`` intervals of one input (``steps < 0``).

        With ``steps=None`` or ``> 0`` each interval is integrated from a fresh start of CVODES
        (the held input jumps between intervals; stepping over the jumps without a restart is ten
        times less accurate). With ``steps = -L``, ``(x, [p; dt], u) -> x(dt), ..., x(L dt)``
        (n x L): one CVODES run through ``L`` intervals of length ``dt`` with the same input,
        which needs no restart (three times fewer steps, and ten times more accurate in free
        vibration than restarting at every sample). At most ``max_steps`` CVODES steps per
        interval. All are positional (casadi converts fewer arguments than for the integrator's
        own keyword call).
        """
        key = (steps, rtol, atol, method, max_steps)
        F = self._integrators.get(key)
        if F is None:
            if steps is None or steps < 0:
                x = casadi.MX.sym("x", 2 * self.n)
                u = casadi.MX.sym("u", len(self.inputs))
                p = casadi.MX.sym("p", len(self.parameter_names))
                dt = casadi.MX.sym("dt")
                opts = cvodes_options(rtol, atol, max_steps)
                if _check_method(method) == "adams":  # the plant is not stiff: no Jacobian, cheap restarts
                    opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
                f = self._integrated_ode()
                if method == "adams" and not f.is_a("External"):
                    # no Jacobian is ever used: do not let the integrator's set-up differentiate f
                    f = casadi.Function("ode_nojac", f.sx_in(), f.call(f.sx_in()), f.name_in(), f.name_out(),
                                        {"enable_fd": True, "enable_forward": False, "enable_reverse": False,
                                         "enable_jacobian": False})  # fmt: skip
                # one step of unit length; dt enters as a parameter (time scaling)
                pdt = casadi.vertcat(p, dt)
                grid = 1.0 if steps is None else [float(k) for k in range(1, 1 - steps)]  # in units of dt
                S = casadi.integrator("step", "cvodes", {"x": x, "p": pdt, "u": u, "ode": dt * f(x, u, p)}, 0.0, grid,
                                      opts)  # fmt: skip
                xs, ps, us = (casadi.MX.sym(n_, k) for n_, k in (("x", 2 * self.n), ("p_dt", pdt.numel()),
                                                                 ("u", len(self.inputs))))  # fmt: skip
                F = casadi.Function("interval", [xs, ps, us], [S(x0=xs, p=ps, u=us)["xf"]])
            else:
                F = self._integrator(None, rtol, atol, method, max_steps).mapaccum(steps)
            if len(self._integrators) >= 16:  # a bounded cache
                self._integrators.pop(next(iter(self._integrators)))
            self._integrators[key] = F
        return F

    def step(
        self,
        x,
        u,
        dt: float,
        *,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        t: float = 0.0,
        method: str = "adams",
        max_steps: int | None = None,
    ) -> np.ndarray:
        """Integrate one interval of length ``dt`` with the input held constant.

        Parameters
        ----------
        x : array_like, shape (2 n,)
            State at the start of the interval.
        u : array_like, shape (m,)
            Input over the interval [N m].
        dt : float
            Length of the interval [s] (> 0, finite).
        rtol, atol : float, optional
            CVODES tolerances.
        t : float, optional
            Start time, only for the error message.
        method : {"adams", "bdf"}, optional
            CVODES method: Adams with functional iteration (default; the plant is not stiff), or
            BDF with Newton iteration (casadi's default).
        max_steps : int, optional
            Most CVODES steps in the interval (default :func:`step_budget` of ``dt``: scaled with
            the interval's length).

        Returns
        -------
        numpy.ndarray, shape (2 n,)
            The state at the end.

        Raises
        ------
        IntegrationError
            The integrator fails or the state becomes non-finite (the message gives the time and
            the state where it happened).
        """
        x = self._check_state(x, "x")
        u = _check_real_array(u, "u", (len(self.inputs),))
        dt = _check_positive(dt, "dt")
        budget = step_budget(dt, max_steps)
        F = self._integrator(None, float(rtol), float(atol), method, budget)
        return self._advance(F, x, u, np.r_[self.parameters, dt], float(t), budget)

    def _advance(self, F, x, u: np.ndarray, p_dt, t: float, budget: int) -> np.ndarray:
        """One interval with the one-interval integrator ``F`` (``x``: array or casadi DM; ``p_dt``:
        parameters, then ``dt``); the arguments are checked by the caller."""
        try:
            with solver_call():
                xf = F(x, p_dt, u)
        except RuntimeError as exc:
            raise self._failure(t, np.array(x).ravel(), u, str(exc), budget) from None
        end = np.array(xf.nonzeros())
        if not np.isfinite(end).all():
            raise self._failure(t, np.array(x).ravel(), u, "non-finite state at the end of the step", budget)
        return end

    def _failure(self, t: float, x: np.ndarray, u: np.ndarray, detail: str, max_steps: int) -> IntegrationError:
        state = ", ".join(f"{n}={v:.6g}" for n, v in zip(self.state_names, x))
        return IntegrationError(
            f"the integration of plant {self.name!r} failed in the interval starting at t = {t:.6g} s, "
            f"with the input u = {np.array2string(u, precision=6)} [{', '.join(self.inputs)}] and the state at "
            f"its start {state}: {integration_failure_detail(detail, max_steps, u)}; the trajectory is not "
            "computed past this point",
            time=float(t),
            state=np.array(x),
            input=np.array(u),
        )

    def simulate(
        self,
        t,
        u,
        theta0_rad=None,
        *,
        x0=None,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        method: str = "adams",
        max_steps: int | None = None,
    ):
        """Simulate the plant on the time grid ``t`` with the inputs held over each interval.

        Parameters
        ----------
        t : array_like, shape (N,)
            Strictly increasing times [s] (N >= 2; with the default parameters the unit is the
            report's normalized time).
        u : array_like, shape (N, m) or (N - 1, m) or (m,), or callable
            Inputs [N m] in the order of :attr:`inputs`: ``u[k]`` is held on ``[t[k], t[k+1])``
            (zero-order hold; a last row is ignored); a 1-d array is a constant input. A
            callable ``u(t_k, x_k) -> (m,)`` is sampled at each ``t[k]`` with the state there
            (a controller in the loop).
        theta0_rad : array_like, shape (len(self.angles),), optional
            Initial configuration at rest with zero deflection [rad] (values of :attr:`angles`).
        x0 : array_like, shape (2 n,), optional
            Initial state ``[a; ȧ]`` instead of ``theta0_rad`` (exactly one of the two is given).
        rtol, atol : float, optional
            CVODES tolerances (on the state, in SI units).
        method : {"adams", "bdf"}, optional
            See :meth:`step`.
        max_steps : int, optional
            Most CVODES steps per interval of ``t`` (default :func:`step_budget` of the longest
            interval: :data:`MAX_STEPS` plus :data:`STEPS_PER_TIME_UNIT` per time unit).

        Returns
        -------
        xarray.Dataset
            Dimension ``time`` [s] and ``coordinate`` (:attr:`coordinates`); variables
            ``position`` and ``velocity`` (time, coordinate), ``u`` (time, input; the value
            held from each time on, NaN at the last), ``kinetic_energy``, ``potential_energy``
            [J], one variable per output (:attr:`outputs`, with ``units``), and ``q``
            (time, original_coordinate): all coordinates of the energies. ``attrs`` record the
            tolerances and the formulation.

        Raises
        ------
        FlexredTypeError, DimensionError, NonFiniteError, FlexredValueError
            Bad ``t`` (``dt <= 0``, NaN), ``u`` of the wrong shape or non-finite, a bad initial
            state, or a start at rest (``theta0_rad``) that is no equilibrium (gravity).
        IntegrationError
            The integrator fails (e.g. huge torques, or an interval needs more than ``max_steps``
            steps): the message gives the time, the state and what happened.
        KeyboardInterrupt
            SIGINT during the integration (never turned into an ``IntegrationError``).
        """
        import xarray as xr

        t = check_time_grid(t)
        N = t.size
        m = len(self.inputs)
        if (theta0_rad is None) == (x0 is None):
            raise FlexredValueError(f"give exactly one of theta0_rad and x0 (got theta0_rad={theta0_rad!r}, x0={x0!r})")
        if x0 is None:  # at rest: zero deflection, or the static equilibrium under gravity (checked / solved)
            x_start = self.equilibrium(theta0_rad)[0]
        else:
            x_start = self._check_state(x0, "x0")
        rtol, atol = _check_positive(rtol, "rtol"), _check_positive(atol, "atol")
        _check_method(method)
        budget = step_budget(float(np.diff(t).max()), max_steps)
        X = np.empty((N, 2 * self.n))
        X[0] = x_start
        U = np.full((N, m), np.nan)
        if callable(u):
            self._integrate_with_controller(u, t, x_start, X, U, rtol, atol, method, budget)
        else:
            self._integrate_held_inputs(u, t, x_start, X, U, rtol, atol, method, budget)
        Y = np.array(self.output_function.map(N)(X.T, self.parameters)).T
        Tk, Uk = self.energy_function.map(N)(X.T, self.parameters)
        n = self.n
        outputs = {name: ("time", Y[:, j], {"units": unit})
                   for j, (name, unit) in enumerate(zip(self.outputs, self.output_units))}  # fmt: skip
        ds = xr.Dataset(  # in one construction: adding the outputs one by one cost more than the integration
            {
                "position": (("time", "coordinate"), X[:, :n], {"units": "see coordinate_units"}),
                "velocity": (("time", "coordinate"), X[:, n:], {"units": "coordinate units per s"}),
                "u": (("time", "input"), U, {"units": "N m", "note": "held from each time on; NaN at the last time"}),
                "kinetic_energy": ("time", np.array(Tk).ravel(), {"units": "J"}),
                "potential_energy": ("time", np.array(Uk).ravel(), {"units": "J"}),
                "q": (("time", "original_coordinate"), Y[:, len(self.outputs) :], {"units": "rad or m"}),
                **outputs,
            },
            coords={
                "time": ("time", t, {"units": "s"}),
                "coordinate": list(self.coordinates),
                "coordinate_units": ("coordinate", list(self.coordinate_units)),
                "input": list(self.inputs),
                "original_coordinate": list(self.original_coordinates),
            },
            attrs={
                "plant": self.name,
                "rtol": rtol,
                "atol": atol,
                "integrator": f"casadi cvodes ({method})",
                "right_hand_side": self.right_hand_side,
                "input_hold": "zero-order hold on each interval of t",
                "condensed_coordinates": ", ".join(self.condensed),
                "formulation": "massless coordinates from dU/dc = 0 (holonomic static condensation)",
                "parameters": ", ".join(f"{k}={v:.10g}" for k, v in zip(self.parameter_names, self.parameters)),
            },
        )
        return ds

    def _integrate_with_controller(self, u, t, x_start, X, U, rtol, atol, method, budget) -> None:
        """:meth:`simulate` with a callable ``u(t_k, x_k)``: one interval at a time; fills ``X`` and ``U`` in place."""
        N, m = t.size, U.shape[1]
        interval = _IntervalCall(self._integrator(None, rtol, atol, method, budget), self.parameters, 2 * self.n, m)
        x = x_start
        with SolverSession() as session:  # each call as inside solver_call, the set-up once per simulation
            for k in range(N - 1):
                tk = float(t[k])
                uk = _check_real_array(u(tk, x.copy()), f"u({tk!r}, x)", (m,))
                U[k] = uk
                try:
                    x = session.call(interval, x, uk, t[k + 1] - t[k])
                except RuntimeError as exc:
                    raise self._failure(tk, x, uk, str(exc), budget) from None
                if not np.isfinite(x).all():
                    raise self._failure(tk, X[k], uk, "non-finite state at the end of the step", budget)
                X[k + 1] = x

    def _integrate_held_inputs(self, u, t, x_start, X, U, rtol, atol, method, budget) -> None:
        """:meth:`simulate` with a table of inputs: held segments in one integrator call each; fills ``X`` and ``U``."""
        N, m = t.size, U.shape[1]
        U[:-1] = self._input_table(u, N, m)
        P = np.vstack([np.tile(self.parameters[:, None], (1, N - 1)), np.diff(t)[None, :]])
        ok = True
        try:
            with solver_call():
                for continuous, a, b in held_input_segments(t, U[:-1]):
                    if continuous:  # one input over [t[a], t[b]]: no restart at the samples inside
                        G = self._integrator(-(b - a), rtol, atol, method, budget)
                        p_run = np.r_[self.parameters, (t[b] - t[a]) / (b - a)]
                        X[a + 1 : b + 1] = np.array(G(X[a], p_run, U[a])).T
                    else:  # the input changes at every sample: a restart per interval
                        F = self._integrator(b - a, rtol, atol, method, budget)
                        X[a + 1 : b + 1] = np.array(F(X[a], P[:, a:b], U[a:b].T)).T
                    if not np.isfinite(X[a + 1 : b + 1]).all():
                        ok = False
                        break
        except RuntimeError:
            ok = False
        if not ok:  # locate the failing interval step by step, then raise with its time and state
            x = x_start
            for k in range(N - 1):
                x = self.step(
                    x, U[k], t[k + 1] - t[k], rtol=rtol, atol=atol, t=float(t[k]), method=method, max_steps=budget
                )
                X[k + 1] = x
            raise IntegrationError(  # pragma: no cover - the accumulated steps failed, the single ones not
                "the integrator failed over the whole grid but not step by step; use a callable u",
                time=float(t[0]),
                state=x_start,
                input=U[0],
            )

    def _input_table(self, u, N: int, m: int) -> np.ndarray:
        arr = _check_real_array(u, "u")
        if arr.ndim == 1:
            if arr.shape != (m,):
                raise DimensionError(
                    f"u has shape {arr.shape}; allowed are ({m},) (constant), ({N}, {m}) or ({N - 1}, {m}) "
                    f"for the inputs {self.inputs}"
                )
            return np.broadcast_to(arr, (N - 1, m))
        if arr.ndim == 2 and arr.shape[1] == m and arr.shape[0] in (N, N - 1):
            return arr[: N - 1]
        raise DimensionError(
            f"u has shape {arr.shape}; allowed are ({m},) (constant), ({N}, {m}) or ({N - 1}, {m}) "
            f"for the inputs {self.inputs} on a grid of {N} times"
        )


def held_input_segments(t: np.ndarray, table: np.ndarray) -> list[tuple[bool, int, int]]:
    """Split the intervals of ``t`` into segments ``(continuous, a, b)`` (intervals ``a .. b-1``).

    ``continuous``: at least two intervals with the same input row and of one length ``dt``
    (``t[a] + i dt`` equal to ``t[a + i]`` within 1e-12 of the grid's largest time), integrated in
    one CVODES run; otherwise intervals whose input changes at every sample, each restarted.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        The time grid [s].
    table : numpy.ndarray, shape (N - 1, m)
        The input held on each interval.

    Returns
    -------
    list of (bool, int, int)
        Covering ``0 .. N-1`` in order.
    """
    dt = np.diff(t)
    scale = 1e-12 * max(1.0, float(np.abs(t).max()))
    same = np.all(table[1:] == table[:-1], axis=1) & (np.abs(dt[1:] - dt[:-1]) <= scale)  # interval k+1 joins k
    segments: list[tuple[bool, int, int]] = []
    k, count = 0, dt.size
    while k < count:
        b = k + 1
        while b < count and same[b - 1]:
            b += 1
        steps = np.arange(b - k + 1)
        uniform = np.abs(t[k : b + 1] - t[k] - steps * (t[b] - t[k]) / (b - k)).max() <= scale  # t[k] + i dt exactly
        if b - k >= 2 and uniform:
            segments.append((True, k, b))
        elif segments and not segments[-1][0]:
            segments[-1] = (False, segments[-1][1], b)
        else:
            segments.append((False, k, b))
        k = b
    return segments


class _IntervalCall:
    """One interval of the one-interval integrator ``(x, [p; dt], u) -> x_end`` through casadi's
    ``Function.buffer`` (arguments in numpy arrays it reads in place: no conversion per call,
    which costs as much as a tenth of an interval's integration). One per :meth:`NonlinearPlant.simulate`
    call, so concurrent simulations do not share the arrays."""

    def __init__(self, function: casadi.Function, parameters: np.ndarray, nx: int, nu: int):
        self._buffer, self._evaluate = function.buffer()
        self._x, self._p, self._u, self._out = np.zeros(nx), np.append(parameters, 0.0), np.zeros(nu), np.zeros(nx)
        for i, arg in enumerate((self._x, self._p, self._u)):
            self._buffer.set_arg(i, memoryview(arg))
        self._buffer.set_res(0, memoryview(self._out))

    def __call__(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The state at the end of an interval of length ``dt`` from ``x`` with ``u`` held.

        Raises
        ------
        RuntimeError
            The integrator failed (casadi's message).
        """
        self._x[:], self._u[:], self._p[-1] = x, u, dt
        self._evaluate()
        if self._buffer.ret() != 0:
            raise RuntimeError(f"the integrator returned status {self._buffer.ret()}")
        return self._out.copy()


def _check_method(method) -> str:
    if method not in ("adams", "bdf"):
        raise FlexredValueError(f"method={method!r} is not allowed; use 'adams' or 'bdf'")
    return method


def _check_positive(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FlexredTypeError(f"{name}={value!r} has type {type(value).__name__}; a real number > 0 is required")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise FlexredValueError(f"{name}={value!r} is not allowed; a finite number > 0 is required")
    return v


# ---------------------------------------------------------------------------------------- damping
#: Cyclic Jacobi sweeps of :func:`modal_damping_sx` (quadratic convergence: 10 sweeps reach
#: rounding for the small retained models; the build checks the result against numpy's eigh).
JACOBI_SWEEPS = 10


def modal_damping_sx(M, K, ratios: Sequence[float], n_rigid: int, sweeps: int = JACOBI_SWEEPS):
    r"""The modal damping matrix ``D = M Φ_f diag(2 ζ_i ω_i) Φ_fᵀ M`` as a casadi SX expression of ``M``, ``K``.

    ``M = RᵀR`` (casadi ``chol``); the symmetric ``A = R⁻ᵀ K R⁻¹ = V Λ Vᵀ`` by ``sweeps`` cyclic
    Jacobi sweeps (each rotation ``t = sign(d) 2a_pq / (|d| + sqrt(d² + 4a_pq²))``, ``d = a_qq - a_pp``;
    no branch on the data, so the expression is smooth wherever the eigenvalues are distinct); then
    ``Φ = R⁻¹ V`` and ``M Φ = Rᵀ V``, so ``D = Rᵀ V diag(2 ζ_i ω_i) Vᵀ R``. The ratio of each
    eigenpair is picked by its rank among the eigenvalues (the lowest ``n_rigid`` are the rigid
    modes, undamped), as :func:`flexred.models.second_order.modal_damping` does in ascending
    frequency.

    Parameters
    ----------
    M, K : casadi.SX, shape (n, n)
        Mass (positive definite) and stiffness (positive semidefinite) matrices.
    ratios : sequence of float
        One ratio for every flexible mode, or one per flexible mode (ascending frequency).
    n_rigid : int
        Number of rigid-body modes (zero eigenvalues of ``K``).
    """
    n = M.shape[0]
    R = casadi.chol(M)  # upper triangular, M = R^T R
    Z = casadi.solve(R.T, K)  # R^-T K
    A_sx = casadi.solve(R.T, Z.T)  # R^-T K R^-1
    A = [[A_sx[i, j] for j in range(n)] for i in range(n)]
    V = [[casadi.SX(1.0 if i == j else 0.0) for j in range(n)] for i in range(n)]
    for _ in range(sweeps):
        for p_ in range(n - 1):
            for q_ in range(p_ + 1, n):
                apq, d = A[p_][q_], A[q_][q_] - A[p_][p_]
                sign = casadi.if_else(d >= 0, 1.0, -1.0)
                t = sign * 2 * apq / (casadi.fabs(d) + casadi.sqrt(d * d + 4 * apq * apq) + 1e-300)
                c = 1 / casadi.sqrt(1 + t * t)
                s_ = t * c
                for k in range(n):  # A <- A J (columns p, q)
                    akp, akq = A[k][p_], A[k][q_]
                    A[k][p_], A[k][q_] = c * akp - s_ * akq, s_ * akp + c * akq
                for k in range(n):  # A <- J^T A (rows p, q)
                    apk, aqk = A[p_][k], A[q_][k]
                    A[p_][k], A[q_][k] = c * apk - s_ * aqk, s_ * apk + c * aqk
                for k in range(n):  # V <- V J
                    vkp, vkq = V[k][p_], V[k][q_]
                    V[k][p_], V[k][q_] = c * vkp - s_ * vkq, s_ * vkp + c * vkq
    lam = [A[i][i] for i in range(n)]
    zetas = list(ratios) * (n - n_rigid) if len(ratios) == 1 else list(ratios)
    weights = []
    for i in range(n):
        rank = 0
        for j in range(n):
            if j != i:
                rank = rank + (
                    casadi.if_else(lam[j] < lam[i], 1, 0) if j > i else casadi.if_else(lam[j] <= lam[i], 1, 0)
                )
        zeta = 0
        for k, z in enumerate(zetas):
            zeta = zeta + float(z) * casadi.if_else(rank == n_rigid + k, 1, 0)
        omega = casadi.sqrt(casadi.fmax(lam[i], 0) + 1e-300)  # finite derivative at a rigid mode
        weights.append(2 * zeta * omega)
    Vm = casadi.SX(n, n)
    for i in range(n):
        for j in range(n):
            Vm[i, j] = V[i][j]
    RtV = casadi.mtimes(R.T, Vm)
    D = casadi.mtimes(casadi.mtimes(RtV, casadi.diag(casadi.vertcat(*weights))), RtV.T)
    return (D + D.T) / 2


def _damping_sx(damping, Mr, Kr, a, p, pvals, a_names, angles, freeze_at):
    """The damping matrix of :func:`nonlinear_plant_from_energies` as SX in ``a`` (or frozen), or None."""
    from flexred.models.arm.spec import damping_spec
    from flexred.models.second_order import RIGID_RTOL, modal_damping

    spec = damping_spec(damping)
    if spec is None:
        if freeze_at is not None:
            raise FlexredValueError(f"freeze_damping_at={freeze_at!r} is given without damping")
        return None
    fMK = casadi.Function("MK", [a, p], [Mr, Kr])
    rest = np.zeros(len(a_names))
    for ang, value in zip(angles, np.full(len(angles), 0.3) if freeze_at is None else freeze_at):
        rest[a_names.index(ang)] = value
    M0, K0 = (np.array(X) for X in fMK(rest, pvals))
    lam = np.linalg.eigvalsh(np.linalg.solve(np.linalg.cholesky(M0), np.linalg.solve(np.linalg.cholesky(M0), K0).T))
    n_rigid = int(np.sum(np.abs(lam) <= RIGID_RTOL * np.abs(lam).max(initial=0.0)))
    if spec.kind == "modal" and len(spec.ratios) not in (1, len(a_names) - n_rigid):
        raise FlexredValueError(
            f"damping ratios {list(spec.ratios)}: one ratio, or one per flexible mode ({len(a_names) - n_rigid}), is required"
        )
    if freeze_at is not None:  # the damping of the rest configuration freeze_at, held
        _check_real_array(freeze_at, "freeze_damping_at", (len(angles),))
        return casadi.SX(spec.matrix(M0, K0))
    if spec.kind == "rayleigh":
        return spec.alpha * Mr + spec.beta * Kr
    D = modal_damping_sx(Mr, Kr, spec.ratios, n_rigid)
    # the expression checked against numpy's eigh at a generic configuration (10 Jacobi sweeps enough?)
    D0 = np.array(casadi.Function("D0", [a, p], [D])(rest, pvals))
    reference = modal_damping(M0, K0, spec.ratios[0] if len(spec.ratios) == 1 else np.array(spec.ratios))
    if np.abs(D0 - reference).max() > 1e-9 * max(np.abs(reference).max(), 1e-300):
        raise FlexredValueError(
            f"the modal damping of the plant differs from numpy's by {np.abs(D0 - reference).max():.3g} at rest "
            f"(relative to {np.abs(reference).max():.3g}): Jacobi sweeps did not converge (JACOBI_SWEEPS={JACOBI_SWEEPS})"
        )
    return D


def _plant_functions(a, ad, tau, p, Mr, Kr, rhs, force, H, energies, output_map) -> dict:
    """The casadi functions of :func:`nonlinear_plant_from_energies` (all but the damping), keyed by the
    :class:`NonlinearPlant` field they fill: ``M``, ``K``, ``dU/da``, the right-hand side, ``B``, ``H_cc``, the
    energies ``(T_red, U_red)``, the outputs (``output_map = (y_sx, q, q_a)``) and the ODE ``ẋ = [ȧ; M⁻¹ rhs]``."""
    T_red, U_red = energies
    y_sx, q, q_a = output_map
    na = a.numel()
    fM = casadi.Function("M", [a, p], [Mr], ["a", "p"], ["M"])
    potential_gradient = casadi.Function("dU_da", [a, p], [casadi.gradient(U_red, a)], ["a", "p"], ["dU_da"])
    fK = casadi.Function("K", [a, p], [casadi.substitute(Kr, ad, casadi.SX.zeros(na))], ["a", "p"], ["K"])
    frhs = casadi.Function("rhs", [a, ad, tau, p], [rhs], ["a", "a_dot", "u", "p"], ["rhs"])
    fB = casadi.Function(
        "B", [a, p], [casadi.substitute(casadi.jacobian(force, tau), ad, casadi.SX.zeros(na))], ["a", "p"], ["B"]
    )
    fH = casadi.Function("H_cc", [a, p], [H], ["a", "p"], ["H_cc"])
    x = casadi.vertcat(a, ad)
    fE = casadi.Function("energy", [x, p], [T_red, U_red], ["x", "p"], ["T", "U"])
    fy = casadi.Function("y", [x, p], [casadi.vertcat(casadi.substitute(y_sx, q, q_a), q_a)], ["x", "p"], ["y"])
    # ODE: ẋ = [ȧ; M⁻¹ rhs]; the n x n solve is a (small) SX expression, common subexpressions shared
    xs = casadi.vertcat(a, ad)
    acc = casadi.solve(fM(a, p), frhs(a, ad, tau, p))
    fode = casadi.Function("ode", [xs, tau, p], [casadi.cse(casadi.vertcat(ad, acc))], ["x", "u", "p"], ["x_dot"])

    return {
        "mass_matrix_function": fM,
        "rhs_function": frhs,
        "ode_function": fode,
        "output_function": fy,
        "energy_function": fE,
        "algebraic_jacobian_function": fH,
        "stiffness_function": fK,
        "potential_gradient_function": potential_gradient,
        "input_matrix_function": fB,
    }


# ---------------------------------------------------------------------------------------- building
def nonlinear_plant_from_energies(
    T,
    U,
    coordinates: Sequence,
    velocities: Sequence,
    parameters: Sequence,
    parameter_values,
    inputs: Sequence,
    generalized_forces: Sequence,
    *,
    angles: Sequence[str],
    outputs: Mapping[str, tuple] | None = None,
    retained: Sequence | None = None,
    condensed: Sequence | None = None,
    coordinate_map: Mapping | None = None,
    coordinate_units: Sequence[str] | None = None,
    damping=None,
    freeze_damping_at: Sequence[float] | None = None,
    name: str = "plant",
    compile: bool | None = None,
    gravity=None,
) -> NonlinearPlant:
    """Build a :class:`NonlinearPlant` from a kinetic and a potential energy (sympy).

    Parameters
    ----------
    T : sympy.Expr
        Kinetic energy [J], a quadratic form in ``velocities``.
    U : sympy.Expr
        Potential energy [J] in ``coordinates``.
    coordinates, velocities : sequence of sympy.Symbol
        Generalized coordinates ``q`` and their rates (same order).
    parameters : sequence of sympy.Symbol
        Parameter symbols; ``parameter_values`` gives their values (same order).
    parameter_values : array_like, shape (len(parameters),)
    inputs : sequence of sympy.Symbol
        Input symbols (e.g. joint torques [N m]).
    generalized_forces : sequence of sympy.Expr
        ``f(q, q̇, u)`` (one per coordinate): the virtual work is ``f · δq``. It may depend on the
        velocities (a viscous joint torque ``tau1 - c q1_dot``): they are ``q̇ = J(a) ȧ`` of the
        retained velocities. :meth:`NonlinearPlant.linearize` gives ``M``, ``K`` only (such
        damping is not in them).
    angles : sequence of str
        Names of the retained coordinates that define a configuration at rest.
    outputs : mapping name -> (sympy.Expr, unit), optional
        Named outputs in ``coordinates`` and ``parameters``; default: the coordinates.
    retained : sequence of sympy.Symbol, optional
        New coordinates ``a`` (the state); default ``coordinates`` minus ``condensed``.
    condensed : sequence of sympy.Symbol, optional
        Massless coordinates ``c`` (entries of ``coordinates``), solved from ``∂U/∂c = 0``.
    coordinate_map : mapping, optional
        ``{q_i: expression in retained, condensed}`` for each coordinate that is not itself
        retained or condensed (a coordinate change ``q = q(a, c)``).
    coordinate_units : sequence of str, optional
        Unit of each retained coordinate (default ``"rad"`` for ``angles``, else ``"m"``).
    damping : Damping, mapping or tuple, optional
        The damping force ``-D(a) ȧ`` of the linear model (:class:`flexred.models.arm.Damping` or
        its specs ``{"rayleigh": (alpha, beta)}``, ``{"modal": ratios}``), from the *current*
        configuration: Rayleigh ``D = α M(a) + β K(a)``; modal ``D = M Φ_f diag(2 ζ_i ω_i) Φ_fᵀ M``
        with the modes of ``K(a) φ = ω² M(a) φ`` at the current ``a``, computed inside the casadi
        expression (:func:`modal_damping_sx`: Cholesky ``M = RᵀR``, cyclic Jacobi sweeps on
        ``R⁻ᵀ K R⁻¹``, the ratios assigned by frequency rank). ``K(a) = ∂²U/∂a²``. At rest the
        plant's linearization has the linear model's ``M``, ``D``, ``K``.
    freeze_damping_at : sequence of float, optional
        Angles [rad] (of ``angles``): the damping matrix computed once at that rest configuration
        and held constant (to compare with the damping that follows the configuration).
    name : str
    compile : bool or None, optional
        Evaluate the ODE right-hand side compiled to C in :meth:`~NonlinearPlant.simulate`
        (about six times faster than casadi SX). ``None`` (default): compiled where a C compiler
        exists (:func:`flexred.codegen.compiler.find_c_compiler`), casadi SX otherwise; ``True``:
        compiled, or :class:`~flexred.codegen.compiler.CompilerUnavailableError`; ``False``: SX.
        The library is cached (:mod:`flexred.codegen.library_cache`: ``$FLEXRED_CACHE_DIR``, keyed
        by the generated C source, verified before loading), so only the first construction of
        a right-hand side compiles it (``gcc -O2``, a few seconds for the manipulator). The
        compiled function's derivatives, which only ``method="bdf"`` asks for, are casadi's finite
        differences; ``ode_function`` stays SX (exact derivatives).

    Returns
    -------
    NonlinearPlant

    Raises
    ------
    FlexredValueError
        ``U`` is not quadratic in the condensed coordinates, the algebraic Jacobian ``∂²U/∂c²`` is
        singular at rest, the mass matrix is not positive definite at rest, the rest state with
        every angle zero is no equilibrium without ``gravity=`` (``U`` with a nonzero gradient there, the
        same error as :func:`nonlinear_plant_from_arm_energies`; other rest
        states are checked by :meth:`NonlinearPlant.linearize` and ``simulate(theta0_rad=)``), or
        the names do not fit.
    CompilerUnavailableError
        ``compile=True`` and no C compiler on ``PATH``.
    CacheError
        The compiled library's cache entry fails the trust checks or cannot be written, or the
        compiler fails.

    Notes
    -----
    ``gravity`` (the free-fall vector [m/s²], as :meth:`flexred.models.arm.ArmModel.from_energies`): ``U``
    holds the gravity symbols :data:`flexred.models.gravity.GRAVITY_SYMBOLS`; the plant then starts at
    the static equilibrium (:meth:`NonlinearPlant.equilibrium`, the holding input its input offset).
    """
    import sympy as sp

    from flexred.models.gravity import check_gravity_symbols, gravity_spec

    gravity = gravity_spec(gravity)
    check_gravity_symbols(T, U, gravity)
    if gravity is not None:
        U = sp.sympify(U).xreplace(gravity.substitution())

    use_compiler = _resolve_compile(compile)

    q_syms, qd_syms, p_syms, u_syms, pvals, c_syms, a_syms, q_of, a_names, outputs = _energy_plant_coordinates(
        coordinates,
        velocities,
        parameters,
        inputs,
        generalized_forces,
        parameter_values,
        condensed,
        retained,
        coordinate_map,
        angles,
        outputs,
    )
    na = len(a_syms)
    q, qd, p, tau, a, ad, c, T_sx, U_sx, f_sx, y_sx, map_sx = _energies_to_sx(
        T, U, generalized_forces, outputs, q_syms, qd_syms, p_syms, u_syms, c_syms, a_syms, q_of
    )

    # --- massless coordinates from dU/dc = 0 ---
    H, q_a = _condensed_coordinates_sx(U_sx, q, map_sx, c, c_syms)
    q_a = casadi.densify(q_a)
    J = casadi.jacobian(q_a, a)
    qd_a = casadi.densify(casadi.mtimes(J, ad))
    T_red = casadi.substitute(T_sx, casadi.vertcat(q, qd), casadi.vertcat(q_a, qd_a))
    U_red = casadi.substitute(U_sx, q, q_a)
    Mr = casadi.hessian(T_red, ad)[0]
    Kr = casadi.hessian(U_red, a)[0]
    mom = casadi.gradient(T_red, ad)
    velocity_terms = casadi.jtimes(mom, a, ad) - casadi.gradient(T_red, a)  # (∂(M ȧ)/∂a) ȧ, one forward sweep
    # f(q, q̇, u) with q = q(a), q̇ = J(a) ȧ: velocity-dependent forces (viscous friction) included
    force = casadi.mtimes(J.T, casadi.substitute(f_sx, casadi.vertcat(q, qd), casadi.vertcat(q_a, qd_a)))
    rhs = force - casadi.gradient(U_red, a) - velocity_terms
    D_sx = _damping_sx(damping, Mr, Kr, a, p, pvals, a_names, angles, freeze_damping_at)
    fD = None
    if D_sx is not None:
        rhs = rhs - casadi.mtimes(D_sx, ad)
        fD = casadi.Function("D", [a, p], [casadi.substitute(D_sx, ad, casadi.SX.zeros(na))], ["a", "p"], ["D"])

    functions = _plant_functions(a, ad, tau, p, Mr, Kr, rhs, force, H, (T_red, U_red), (y_sx, q, q_a))

    units = (
        tuple(coordinate_units)
        if coordinate_units is not None
        else tuple("rad" if n in angles else "m" for n in a_names)
    )
    plant = NonlinearPlant(
        name=name,
        coordinates=a_names,
        condensed=tuple(str(s) for s in c_syms),
        original_coordinates=tuple(str(s) for s in q_syms),
        inputs=tuple(str(s) for s in u_syms),
        outputs=tuple(outputs),
        output_units=tuple(str(v[1]) for v in outputs.values()),
        coordinate_units=units,
        angles=tuple(angles),
        parameter_names=tuple(str(s) for s in p_syms),
        parameters=read_only_copy(pvals),
        damping_function=fD,
        gravity=None if gravity is None else gravity.vector,
        **functions,
    )
    _check_well_posed(plant)
    if gravity is None:
        _check_rest_is_equilibrium(plant, functions["potential_gradient_function"])
    if use_compiler:  # only a well-posed plant is compiled (and enters the cache)
        plant = dataclasses.replace(plant, compiled_ode=_compiled(functions["ode_function"]))
    return plant


def _energies_to_sx(T, U, generalized_forces, outputs, q_syms, qd_syms, p_syms, u_syms, c_syms, a_syms, q_of):
    """The energies, generalized forces, outputs and coordinate map of
    :func:`nonlinear_plant_from_energies` translated once to casadi ``SX``, with the symbols they are in."""
    import sympy as sp

    from flexred.codegen.generate import sympy_to_casadi

    na, nc, npar, nu = len(a_syms), len(c_syms), len(p_syms), len(u_syms)
    q = casadi.SX.sym("q", len(q_syms))
    qd = casadi.SX.sym("qd", len(q_syms))
    p = casadi.SX.sym("p", npar)
    tau = casadi.SX.sym("u", nu)
    a = casadi.SX.sym("a", na)
    ad = casadi.SX.sym("ad", na)
    c = casadi.SX.sym("c", nc)
    base_syms = q_syms + qd_syms + p_syms + u_syms
    base_sx = (
        [q[i] for i in range(q.numel())]
        + [qd[i] for i in range(qd.numel())]
        + [p[i] for i in range(npar)]
        + [tau[i] for i in range(nu)]
    )
    out_exprs = [sp.sympify(v[0]) for v in outputs.values()]
    T_sx, U_sx, *rest = sympy_to_casadi([T, U, *generalized_forces, *out_exprs], base_syms, base_sx)
    f_sx = casadi.vertcat(*rest[: len(q_syms)])
    y_sx = casadi.vertcat(*rest[len(q_syms) :])
    map_sx = casadi.vertcat(
        *sympy_to_casadi(
            q_of,
            a_syms + c_syms + p_syms,
            [a[i] for i in range(na)] + [c[i] for i in range(nc)] + [p[i] for i in range(npar)],
        )
    )
    return q, qd, p, tau, a, ad, c, T_sx, U_sx, f_sx, y_sx, map_sx


def _energy_plant_coordinates(
    coordinates,
    velocities,
    parameters,
    inputs,
    generalized_forces,
    parameter_values,
    condensed,
    retained,
    coordinate_map,
    angles,
    outputs,
):
    """The checked symbol lists of :func:`nonlinear_plant_from_energies`, the coordinates as functions of the
    retained and condensed ones, the retained names and the outputs (default: every coordinate)."""
    import sympy as sp

    q_syms = list(coordinates)
    qd_syms = list(velocities)
    p_syms = list(parameters)
    u_syms = list(inputs)
    if len(q_syms) != len(qd_syms) or len(generalized_forces) != len(q_syms):
        raise DimensionError(
            f"coordinates ({len(q_syms)}), velocities ({len(qd_syms)}) and generalized_forces "
            f"({len(generalized_forces)}) must have the same length"
        )
    pvals = _check_real_array(parameter_values, "parameter_values", (len(p_syms),))
    c_syms = list(condensed or ())
    for c in c_syms:
        if c not in q_syms:
            raise FlexredValueError(f"condensed coordinate {c} is not among the coordinates {[str(s) for s in q_syms]}")
    a_syms = list(retained) if retained is not None else [s for s in q_syms if s not in c_syms]
    cmap = dict(coordinate_map or {})
    q_of = []
    for s in q_syms:
        if s in cmap:
            q_of.append(sp.sympify(cmap[s]))
        elif s in a_syms or s in c_syms:
            q_of.append(s)
        else:
            raise FlexredValueError(
                f"coordinate {s} is neither retained nor condensed and has no entry in coordinate_map"
            )
    a_names = tuple(str(s) for s in a_syms)
    for ang in angles:
        if ang not in a_names:
            raise FlexredValueError(f"angle {ang!r} is not a retained coordinate; retained are {a_names}")
    if outputs is None:
        outputs = {str(s): (s, "rad" if str(s) in angles else "m") for s in q_syms}
    return q_syms, qd_syms, p_syms, u_syms, pvals, c_syms, a_syms, q_of, a_names, outputs


def _condensed_coordinates_sx(U_sx, q, map_sx, c, c_syms):
    """``∂²U/∂c²`` and the coordinates ``q(a)`` with the massless ones from ``∂U/∂c = 0`` (U quadratic in c)."""
    nc = len(c_syms)
    U_ac = casadi.substitute(U_sx, q, map_sx)
    if nc:
        g = casadi.gradient(U_ac, c)
        H = casadi.jacobian(g, c)
        if casadi.depends_on(H, c):
            raise FlexredValueError(
                f"U is not quadratic in the condensed coordinates {[str(s) for s in c_syms]} (its Hessian in "
                "them depends on them); only massless coordinates entering U quadratically can be condensed"
            )
        g0 = casadi.substitute(g, c, casadi.SX.zeros(nc))
        c_of_a = -casadi.solve(H, g0)
        q_a = casadi.substitute(map_sx, c, c_of_a)
    else:
        H = casadi.SX.zeros(0, 0)
        q_a = map_sx
    return H, q_a


def nonlinear_plant_from_arm_energies(T, U, *, coordinates, angles, inputs, parameters, outputs=None, velocities=None,
                                      damping=None, freeze_damping_at=None,
                                      name: str = "arm", compile: bool | None = None, gravity=None,
                                      friction=None) -> NonlinearPlant:  # fmt: skip
    """The nonlinear plant of an arm given as :meth:`flexred.models.arm.ArmModel.from_energies` takes it.

    Same arguments and conventions as ``ArmModel.from_energies`` (``inputs`` as a mapping name ->
    generalized-force direction, ``velocities`` default ``<name>_dot``, ``outputs`` a mapping name ->
    expression); the massless coordinates it condenses (rows of ``M`` zero at rest) are the
    plant's condensed coordinates, solved from ``∂U/∂c = 0`` (see the module docstring). So the
    linearization of this plant at rest is that ``ArmModel``'s ``M(θ)``, ``K(θ)``.

    Parameters
    ----------
    parameters : mapping symbol -> value
        Required here: the plant is numeric.
    damping, freeze_damping_at
        As :func:`nonlinear_plant_from_energies`; give the ``damping`` of the ``ArmModel`` so that
        the plant has the linear model's damping (``arm.damping``).
    gravity
        As ``ArmModel.from_energies``: the plant starts at the static equilibrium (any ``U``: Newton).
    friction : mapping input name -> JointFriction or mapping, optional
        Joint viscous and smoothed Coulomb friction on the motion each input drives
        (:mod:`flexred.models.plant_gravity`).

    Returns
    -------
    NonlinearPlant
        Retained coordinates in the order of ``coordinates``; output units are not known and are
        recorded as ``""``.

    Raises
    ------
    FlexredTypeError, FlexredValueError
        As ``ArmModel.from_energies``; ``parameters`` without values; ``U`` with a nonzero gradient
        at zero deflection (gravity; the same error as :func:`nonlinear_plant_from_energies`).
    """
    import sympy as sp

    from flexred.models.arm.derive import derive_from_energies

    if not isinstance(parameters, Mapping):
        raise FlexredTypeError(f"parameters={parameters!r} must be a mapping symbol -> value for a numeric plant")
    from flexred.models.gravity import GRAVITY_SYMBOLS, check_gravity_symbols, gravity_spec
    from flexred.models.plant_gravity import friction_forces, friction_spec

    gravity = gravity_spec(gravity)
    check_gravity_symbols(T, U, gravity)
    U_structure = sp.sympify(U)  # the names, B and the massless coordinates: from the energies without gravity
    if gravity is None:
        _check_symbolic_rest_is_equilibrium(U, coordinates, angles)
    else:
        U_structure = U_structure.xreplace({g: 0 for g in GRAVITY_SYMBOLS})
    parts = derive_from_energies(T, U_structure, coordinates=coordinates, angles=angles, inputs=inputs,
                                 velocities=velocities, parameters=parameters)  # fmt: skip
    T, U = sp.sympify(T), sp.sympify(U)
    q = list(coordinates)
    if velocities is None:
        by_name = {s.name: s for s in T.free_symbols}
        qd = [by_name.get(f"{s.name}_dot", sp.Symbol(f"{s.name}_dot", real=True)) for s in q]
    else:
        qd = list(velocities)
    p_syms = [k if isinstance(k, sp.Symbol) else next(s for s in (T.free_symbols | U.free_symbols) if s.name == k)
              for k in parameters]  # fmt: skip
    values = [float(v) for v in parameters.values()]
    u_syms = [sp.Symbol(n, real=True) for n in parts.inputs]
    index = {s.name: i for i, s in enumerate(q)}
    forces = [sp.Integer(0)] * len(q)
    for r, cname in enumerate(parts.coordinates):
        forces[index[cname]] = sum((float(parts.B[r, j]) * u_syms[j] for j in range(len(u_syms)) if parts.B[r, j]),
                                   sp.Integer(0))  # fmt: skip
    friction = friction_spec(friction, parts.inputs)
    if friction:
        B_full = np.zeros((len(q), len(parts.inputs)))
        for r, cname in enumerate(parts.coordinates):
            B_full[index[cname]] = parts.B[r]
        forces = [f + g for f, g in zip(forces, friction_forces(friction, B_full, parts.inputs, qd))]
    out = None if outputs is None else {str(k): (sp.sympify(v), "") for k, v in outputs.items()}
    angle_names = tuple(str(a.name if isinstance(a, sp.Symbol) else a) for a in parts.angles)
    condensed = [q[index[c]] for c in parts.condensed]
    return nonlinear_plant_from_energies(
        T,
        U,
        q,
        qd,
        p_syms,
        values,
        u_syms,
        forces,
        angles=angle_names,
        outputs=out,
        damping=damping,
        freeze_damping_at=freeze_damping_at,
        retained=[s for s in q if s not in condensed],
        condensed=condensed,
        name=name,
        compile=compile,
        gravity=gravity,
    )


def _resolve_compile(compile) -> bool:
    """Whether to compile: ``compile`` (True, False, or None: where a C compiler exists).

    Raises
    ------
    FlexredTypeError
        ``compile`` is not a bool or None.
    CompilerUnavailableError
        ``compile=True`` without a C compiler on ``PATH``.
    """
    from flexred.codegen import compiler

    if compile is not None and not isinstance(compile, (bool, np.bool_)):
        raise FlexredTypeError(
            f"compile={compile!r} has type {type(compile).__name__}; True (compiled C), False (casadi SX) or None "
            "(compiled where a C compiler exists) is required"
        )
    found = compiler.find_c_compiler() is not None
    if compile and not found:
        raise compiler.CompilerUnavailableError(
            "compile=True needs a C compiler, but none is on PATH (looked for 'gcc' and 'cc'); install one, or pass "
            "compile=None (compiled where a compiler exists, else casadi SX) or compile=False (casadi SX)"
        )
    return found if compile is None else bool(compile)


def _compiled(function: casadi.Function):
    """``function`` compiled to C, from the cache (:func:`flexred.codegen.library_cache.compiled_function`;
    derivatives by finite differences, which the default Adams/functional integration never asks for)."""
    from flexred.codegen.library_cache import compiled_function

    return compiled_function(function)


def _check_well_posed(plant: NonlinearPlant) -> None:
    """The algebraic Jacobian is nonsingular and the mass matrix positive definite at a rest state."""
    x = plant.rest_state(np.full(len(plant.angles), 0.3))  # a generic configuration
    a = x[: plant.n]
    if plant.condensed:
        H = plant.algebraic_jacobian(a)
        s = np.linalg.svd(H, compute_uv=False)
        if s[-1] <= 1e-12 * s[0]:
            raise FlexredValueError(
                f"the algebraic Jacobian ∂²U/∂c² of the condensed coordinates {plant.condensed} is singular "
                f"(singular values {s}); every massless coordinate needs stiffness"
            )
    M = plant.mass_matrix(a)
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    if w[0] <= 1e-12 * w[-1]:
        raise FlexredValueError(
            f"the mass matrix of the retained coordinates {plant.coordinates} is not positive definite at rest "
            f"(eigenvalues {w}); declare the massless coordinates as condensed"
        )


def _not_at_equilibrium(where: str) -> FlexredValueError:
    """The one error of both plant builders for a potential whose gradient does not vanish at rest."""
    return FlexredValueError(
        f"U has a nonzero gradient at rest with zero deflection ({where}): the configurations at rest are not "
        "equilibria (a potential such as gravity); U must have zero gradient at zero deflection, or, for gravity, "
        "be written with flexred.models.gravity.gravity_potential and the plant built with gravity= (it then starts "
        "at the static equilibrium, NonlinearPlant.equilibrium)"
    )


def _check_gradient_vanishes(plant: NonlinearPlant, potential_gradient, a: np.ndarray) -> None:
    """``∂U/∂a = 0`` at the retained coordinates ``a`` (a rest state), or :func:`_not_at_equilibrium`."""
    g = np.array(potential_gradient(a, plant.parameters)).ravel()
    K = np.array(plant.stiffness_function(a, plant.parameters))
    scale = 1.0 + float(np.abs(K).max(initial=0.0))
    if not np.isfinite(g).all() or np.abs(g).max(initial=0.0) > 1e-9 * scale:
        k = int(np.argmax(np.abs(np.nan_to_num(g, nan=np.inf))))
        angles = {name: float(a[plant.coordinates.index(name)]) for name in plant.angles}
        raise _not_at_equilibrium(f"∂U/∂{plant.coordinates[k]} = {g[k]:.6g} at rest at {angles} rad")


def _check_rest_is_equilibrium(plant: NonlinearPlant, potential_gradient) -> None:
    """At build time: the rest state with every angle zero is an equilibrium. (Other rest states
    are checked where they are used: :meth:`NonlinearPlant.linearize`, ``simulate(theta0_rad=)``;
    a plant whose angles carry springs of their own is at rest only at its spring's zero.)"""
    _check_gradient_vanishes(plant, potential_gradient, plant.rest_state(np.zeros(len(plant.angles)))[: plant.n])


def _check_symbolic_rest_is_equilibrium(U, coordinates, angles) -> None:
    """``∂U/∂q = 0`` at zero deflection (the coordinates not in ``angles`` zero), symbolically."""
    import sympy as sp

    U = sp.sympify(U)
    names = {str(a) for a in angles}

    def is_angle(c) -> bool:  # a Symbol, or a dynamicsymbol theta(t) named by "theta" or by itself
        return str(c) in names or (getattr(c, "args", None) and str(getattr(c, "func", "")) in names)

    q = [c for c in coordinates if isinstance(c, sp.Basic)]
    rest = {c: 0 for c in q if not is_angle(c)}
    bad = []
    for c in q:
        g = sp.simplify(sp.diff(U, c).subs(rest))
        if g != 0:
            bad.append(f"∂U/∂{c} = {g}")
    if bad:
        raise _not_at_equilibrium(", ".join(bad))


def manipulator_outputs(energies=None) -> dict:
    """Named outputs of the manipulator: joint angles [rad], tip deflections [m], positions [m].

    ``theta1..3``; ``v_y2, v_z2, v_y3, v_z3`` (tip deflections of links 2 and 3 in their root
    frames); ``vbar_y3, vbar_z3`` (the tip's displacement from link 3's undeformed line through
    joint 3 plus that of link 2's tip rotations, in units of ``ℓ3``; dimensionless); ``x2, y2,
    z2`` (joint 3) and ``x3, y3, z3`` (the tip) in the base frame.
    """
    import sympy as sp

    from flexred.models.manipulator.energies import default_energies, mass_positions

    e = default_energies() if energies is None else energies
    V = {s.name: s for s in e.coordinates}
    l3 = e.symbol("l3")
    p2, p3 = mass_positions(e.coordinates, e.parameters, frame="base")
    out = {n: (V[n], "rad") for n in ("theta1", "theta2", "theta3")}
    out.update({n: (V[n], "m") for n in ("v_y2", "v_z2", "v_y3", "v_z3")})
    out["vbar_y3"] = ((V["v_y3"] + l3 * V["phi_z2"]) / l3, "1")
    out["vbar_z3"] = (
        (V["v_z3"] + l3 * sp.sin(V["theta3"]) * V["phi_x2"] - l3 * sp.cos(V["theta3"]) * V["phi_y2"]) / l3,
        "1",
    )
    for label, pos in (("2", p2), ("3", p3)):
        for axis, expr in zip("xyz", pos):
            out[f"{axis}{label}"] = (expr, "m")
    return out


@functools.lru_cache(maxsize=8)
def _manipulator_plant(values: tuple[float, ...], compile: bool, damping: tuple | None = None) -> NonlinearPlant:
    """The manipulator's plant; ``damping`` ``(kind, alpha, beta, ratios)`` of a Damping, or None (undamped)."""
    import sympy as sp

    from flexred.models.manipulator.condense import default_coordinate_change
    from flexred.models.manipulator.energies import default_energies

    e = default_energies()
    change = default_coordinate_change(e)
    by_name = {s.name: s for s in e.coordinates}
    a_syms = [by_name.get(n, sp.Symbol(n, real=True)) for n in change.retained]
    c_syms = [by_name[n] for n in change.condensed]
    others = [s for s in e.coordinates if s not in a_syms and s not in c_syms]
    # invert the definitions a = a(q) (linear in the deflections at fixed angles)
    (solution,) = sp.solve([d - s for d, s in zip(change.definitions, a_syms)], others, dict=True)
    units = tuple("rad" if n.startswith("theta") else "1" for n in change.retained)
    spec, name = None, "manipulator"
    if damping is not None:
        kind, alpha, beta, ratios = damping
        spec = {"rayleigh": (alpha, beta)} if kind == "rayleigh" else {"modal": ratios}
        name = f"manipulator_{kind}_damped"
    return nonlinear_plant_from_energies(
        e.T,
        e.U,
        e.coordinates,
        e.velocities,
        e.parameters,
        np.array(values),
        e.inputs,
        e.generalized_forces,
        angles=("theta1", "theta2", "theta3"),
        outputs=manipulator_outputs(e),
        retained=a_syms,
        condensed=c_syms,
        coordinate_map=solution,
        coordinate_units=units,
        damping=spec,
        name=name,
        compile=compile,
    )


def nonlinear_plant(params=None, *, compile: bool | None = None, damping=None) -> NonlinearPlant:
    """The nonlinear plant of the 13-coordinate manipulator (energies of eqs. 6-7).

    Parameters
    ----------
    params : PhysicalParameters or NormalizedParameters, optional
        Default :data:`~flexred.models.manipulator.parameters.DEFAULT_PHYSICAL`
        (``m3 = ℓ3 = Kb3 = 1``: time is normalized time, torques are normalized torques). A
        normalized set is turned into physical values with ``m3 = ℓ3 = Kb3 = 1``.
    compile : bool or None, optional
        The right-hand side compiled to C (default None: where a C compiler exists, else casadi
        SX; see :func:`nonlinear_plant_from_energies`). The library is cached, so only the first
        construction on a machine compiles it.
    damping : Damping or mapping, optional
        Structural damping (:class:`~flexred.models.arm.spec.Damping`, or ``{"rayleigh": (α, β)}`` /
        ``{"modal": ζ}``): the force ``-D(a) ȧ`` with Rayleigh ``D = α M(a) + β K(a)`` or modal
        ``D = M Φ_f diag(2 ζ ω_i) Φ_fᵀ M`` from the modes at the *current* configuration, the meaning
        the linear built-in models get from ``flexred closedloop --modal-damping / --rayleigh``
        (default None: undamped). Building a modal-damped plant takes about half a minute the first
        time (the eigen-decomposition is part of the casadi expression).

    Returns
    -------
    NonlinearPlant
        State ``[a; ȧ]`` with the retained coordinates
        :data:`~flexred.models.manipulator.condense.COUPLED_COORDINATES` (``θ1, v̄_z2, v̄_z3, θ2,
        v̄_y2, θ3, v̄_y3``; angles [rad], ``v̄`` in units of ``ℓ3``); the six tip rotations are
        condensed (see the module docstring); inputs ``tau1..3`` [N m]; outputs
        :func:`manipulator_outputs`. Cached per parameter set (building takes about a second).

    Raises
    ------
    FlexredTypeError
        ``params`` is not a parameter set.
    CompilerUnavailableError
        ``compile=True`` without a C compiler.
    CacheError
        The compiled library's cache entry fails the trust checks or cannot be written.
    """
    from flexred.models.manipulator.parameters import (
        DEFAULT_PHYSICAL,
        NormalizedParameters,
        PhysicalParameters,
        physical_from_normalized,
    )

    if params is None:
        params = DEFAULT_PHYSICAL
    if isinstance(params, NormalizedParameters):
        params = physical_from_normalized(params)
    if not isinstance(params, PhysicalParameters):
        raise FlexredTypeError(
            f"params={params!r} has type {type(params).__name__}; PhysicalParameters or NormalizedParameters is required"
        )
    from flexred.models.arm.spec import damping_spec

    spec = damping_spec(damping)
    key = None if spec is None else (spec.kind, spec.alpha, spec.beta, tuple(spec.ratios))
    return _manipulator_plant(tuple(float(v) for v in params.values), _resolve_compile(compile), key)
