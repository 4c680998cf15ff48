r"""Order-by-order comparison of reduction methods on the report's examples (``flexred compare``).

For each case (Example 1, Example 2, the configuration sweep's worst case) and each order
``1 .. n-1``, every method is run and its reduced model is measured:

``error_short``, ``error_long``
    :math:`\max_{t_k, i, j} |y_{ij}(t_k) - y_{r,ij}(t_k)| / \max_{t_k,i,j} |y_{ij}(t_k)|`, unit
    step responses sampled exactly (matrix exponential of the augmented system) on a uniform
    grid of at least 20 samples per period of the fastest pole (at least 2001 samples), on
    ``[0, T_short]`` and ``[0, T_long]``;
``rhp_poles``
    poles with :math:`\operatorname{Re}\lambda > 10^{-7}\max(1, \rho)` (:math:`\rho`: spectral
    radius of the full model; the sweep's ``RHP_RTOL`` and scale, so both count the same poles:
    a rigid double pole split by rounding into :math:`\pm\sqrt{\varepsilon\|A_r\|}` stays
    below it, the printed Example 2 model's pair at :math:`\operatorname{Re}\lambda = +10^{-5}`
    does not);
``rigid_kept``
    the reduced model has at least as many poles with :math:`|\lambda| \le 10^{-6}\rho` as the
    full one (the rigid-body double poles);
``bound``
    the certified bound :func:`flexred.reduction.certificate.horizon_certificate` on the long-horizon
    step error, in the same normalization.

Methods: the report's shifted balanced truncation (``shifted_bt``) and the flexred methods of
:mod:`flexred.reduction.reductors.structure` at the case's shift, python-control's ``balred`` (slycot
``ab09md``; it keeps every pole with ``Re λ >= 0``), and the report's printed model
(``printed``, at its order only). A method that fails at an order (an exception, or a model of
another order) is listed with its reason, never dropped.

The target (issue 4): wherever the report's method (computed or printed) gives a model of
order ``r``, the best flexred model of order ``<= r`` without right-half-plane poles has at
most a tenth of its long-horizon error; :func:`target_lines` says per case and order whether
this holds and, where not, by how much and why.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.linalg as sla

from flexred.errors import FlexredValueError
from flexred.reduction._validation import system_arrays
from flexred.reduction.algorithms.metrics import step_samples

__all__ = [
    "CASE_NAMES",
    "FLEXRED_METHODS",
    "CompareCase",
    "CompareRow",
    "SweepWorstCase",
    "sweep_worst_configuration",
    "TargetLine",
    "build_case",
    "compare_case",
    "run_comparison",
    "target_lines",
    "format_table",
    "format_targets",
    "write_csv",
    "plot_comparison",
]

CASE_NAMES = ("example1", "example2", "sweep")
#: methods of flexred that promise marginal stability (closed left half plane, rigid modes kept)
FLEXRED_METHODS = ("rigid_modal", "structure_bt", "structure_bt_free", "rigid_shifted_bt")
REPORT_METHODS = ("shifted_bt", "printed")
#: the report's algorithm at the shift that minimizes the certified long-horizon bound (optional)
CERTIFIED_SHIFT_METHOD = "shifted_bt_cert"
#: candidate shifts of CERTIFIED_SHIFT_METHOD, relative to the case's shift
CERTIFIED_SHIFT_FACTORS = np.logspace(-2.0, 0.5, 8)
#: methods bounded in the gap metric instead of on a shifted axis (no shift, any pole location)
GAP_METHODS = ("ncf_bt",)
#: LQG balanced truncation (no shift: the plain LQG Riccati pair, default weights), on request
LQG_METHOD = "lqg_bt"
ALL_METHODS = ("shifted_bt", "printed", "balred", *FLEXRED_METHODS, *GAP_METHODS)
DEFAULT_METHODS = ALL_METHODS
KNOWN_METHODS = (*ALL_METHODS, CERTIFIED_SHIFT_METHOD, LQG_METHOD)
#: a pole counts as right-half-plane when Re λ > RHP_RTOL · max(1, ρ_full) (= reduction.sweep.RHP_RTOL)
RHP_RTOL = 1e-7
RIGID_RTOL = 1e-6
CSV_COLUMNS = (
    "example",
    "method",
    "order",
    "error_short",
    "error_long",
    "rhp_poles",
    "rigid_kept",
    "bound",
    "gap_bound",
    "nu_gap",
    "nu_gap_frequency",
    "status",
)


@dataclass(frozen=True, eq=False)
class CompareCase:
    """One system to compare methods on.

    Attributes
    ----------
    name : str
        ``"example1"``, ``"example2"`` or ``"sweep"``.
    description : str
        What the system is (for the table header).
    full : object
        The full model (control.StateSpace or SecondOrderModel).
    n_states : int
    shift : float
        Shift ``a`` used by every method (the report's, recovered from its print).
    horizons : (float, float)
        ``(T_short, T_long)`` in the model's time unit.
    printed : control.StateSpace or None
        The report's printed reduced model, if any.
    printed_order : int or None
        Its order (the degree of its printed denominator).
    printed_poles : ndarray or None
        Its poles (roots of the printed denominator); the realization of a printed MIMO model
        may repeat them (one companion block per input), so they are counted from here.
    title : str
        Short title for the figure (default: ``name``).
    """

    name: str
    description: str
    full: object
    n_states: int
    shift: float
    horizons: tuple[float, float]
    printed: object | None = None
    printed_order: int | None = None
    printed_poles: np.ndarray | None = None
    title: str = ""


@dataclass(frozen=True)
class CompareRow:
    """One (case, method, order) entry; numbers are None where the method failed."""

    example: str
    method: str
    order: int
    error_short: float | None = None
    error_long: float | None = None
    rhp_poles: int | None = None
    rigid_kept: bool | None = None
    bound: float | None = None
    status: str = "ok"
    #: a-priori bound on the ν-gap δν(G, G_r) (``ncf_bt``: min(1, 2 Σ discarded σ)), else None
    gap_bound: float | None = None
    #: measured ν-gap δν(G, G_r) (``with_gap``); 1 where the winding condition fails
    nu_gap: float | None = None
    #: frequency [rad / time unit] of the largest chordal distance (None where the gap is 1 by winding)
    nu_gap_frequency: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class TargetLine:
    """Whether the target holds for one report model (case, method, order)."""

    example: str
    order: int
    report_method: str
    report_error: float | None
    best_method: str | None
    best_order: int | None
    best_error: float | None
    met: bool
    reason: str


# ---------------------------------------------------------------------------------------------
# exact step-response samples (vectorized block stepping)


def _n_samples(horizon: float, *systems_A) -> int:
    rho = max(float(np.abs(np.linalg.eigvals(A)).max()) if A.size else 0.0 for A in systems_A)
    return int(min(max(2001, math.ceil(20 * horizon * rho / (2 * math.pi)) + 1), 400_001))


# ---------------------------------------------------------------------------------------------
# cases


def _example1_case() -> CompareCase:
    import control

    from flexred.models.one_link import report_tenth_order_model
    from flexred.models.report.example1 import HR_DENOMINATOR, HR_NUMERATOR
    from flexred.reduction.studies.example1 import recover_shift

    model = report_tenth_order_model()
    full = model.to_statespace()
    shift = recover_shift(model).simplest_decimal
    num = [p.value for p in HR_NUMERATOR]  # highest power first, the leading (exact) 1 included
    den = [p.value for p in HR_DENOMINATOR]
    printed = control.ss(control.tf(num, den))
    return CompareCase(
        name="example1",
        title="Example 1: one-link arm",
        description=f"one-link arm, 10th-order model of Table 1 (printed roots), a = {shift:g}",
        full=full,
        n_states=full.nstates,
        shift=float(shift),
        horizons=(1.0, 50.0),
        printed=printed,
        printed_order=2,
        printed_poles=np.roots(den),
    )


def _radial_model(theta3: float, params):
    from flexred.models.manipulator.identify import RADIAL_B, RADIAL_C, radial_matrices
    from flexred.models.second_order import SecondOrderModel

    M, K = radial_matrices(theta3, params)
    return SecondOrderModel(M, K, np.array(RADIAL_B), np.array(RADIAL_C))


def _identified():
    from flexred.models.manipulator.identify import RadialParameters
    from flexred.reduction.studies.example2 import identify_parameters_and_shift

    _, joint = identify_parameters_and_shift()
    return RadialParameters.from_array(joint.x[:5]), float(joint.x[5])


def _printed_example2():
    from flexred.models.report import example2 as printed_report

    den = printed_report.REDUCED_DENOMINATOR.coefficients()
    nums = [[p.coefficients() for p in row] for row in printed_report.REDUCED_NUMERATORS]
    return _common_denominator_realization(nums, den)


def _common_denominator_realization(nums, den):
    """Realization of ``N_ij(s) / d(s)``: one controllable companion block per input (m·deg states)."""
    import control

    den = np.asarray(den, dtype=float)
    leading = den[0]
    den = den / leading
    r = den.size - 1
    p, m = len(nums), len(nums[0])
    companion = np.zeros((r, r))
    companion[0] = -den[1:]
    companion[1:, :-1] = np.eye(r - 1)
    A = sla.block_diag(*([companion] * m))
    B = np.zeros((r * m, m))
    C = np.zeros((p, r * m))
    D = np.zeros((p, m))
    for j in range(m):
        B[j * r, j] = 1.0
        for i in range(p):
            num = np.asarray(nums[i][j], dtype=float) / leading
            num = np.concatenate([np.zeros(r + 1 - num.size), num])
            D[i, j] = num[0]
            C[i, j * r : (j + 1) * r] = num[1:] - num[0] * den[1:]
    return control.ss(A, B, C, D)


def _example2_case() -> CompareCase:
    from flexred.models.report import example2 as printed_report
    from flexred.reduction.studies.example2 import THETA3

    params, shift = _identified()
    full = _radial_model(THETA3, params)
    return CompareCase(
        name="example2",
        title="Example 2: radial model, θ3 = 60°",
        description=(
            f"radial model at θ2 = θ3 = 60°, identified parameters, a = {shift:.6g} "
            "(printed NR/DENR realized with one companion block per input, 14 states, order 7)"
        ),
        full=full,
        n_states=2 * full.n,
        shift=shift,
        horizons=(5.0, 40.0),
        printed=_printed_example2(),
        printed_order=printed_report.REDUCED_ORDER,
        printed_poles=np.roots(printed_report.REDUCED_DENOMINATOR.coefficients()),
    )


#: the ``sweep`` case: the configuration grid [deg] searched for the worst case (``flexred sweep``'s
#: default grid; the radial model depends on θ3 only, so θ2 repeats the same 37 models, which the
#: sweep reduces once), the report's method and order there, the shift and the horizons
SWEEP_THETA2 = "0:90:10"
SWEEP_THETA3 = "0:180:37"
SWEEP_ORDER = 7
#: the report's shift a = 0.2 (section 3, Example 2), also ``flexred sweep``'s default
SWEEP_SHIFT = 0.2
SWEEP_HORIZONS = (5.0, 40.0)
#: samples of the sweep's step responses on [0, T_long] (at least 20 per period of the fastest
#: pole on the grid; raised and the sweep rerun when the grid needs more)
SWEEP_MIN_SAMPLES = 2001


@dataclass(frozen=True)
class SweepWorstCase:
    """The configuration of a radial sweep where the report's method has the largest long-horizon error.

    Attributes
    ----------
    theta2, theta3 : float
        The worst configuration [deg] (θ1 = 0); the first one in grid order among equal errors.
    error : float
        Its relative step error ``max |y - y_r| / max |y|`` on ``[0, T_long]`` (sweep variable
        ``step_error_rel``).
    n_configs : int
        Configurations searched.
    n_time : int
        Samples on ``[0, T_long]`` (own grid: the largest number used, :func:`_n_samples`).
    source : str
        ``"flexred.reduction.sweep"`` or ``"own grid"`` (a loop over configurations with
        :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation`, an independent cross-check).
    """

    theta2: float
    theta3: float
    error: float
    n_configs: int
    n_time: int
    source: str


def _sweep_parameters():
    """The package default parameters (:data:`flexred.models.manipulator.parameters.DEFAULT_NORMALIZED`)."""
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    return DEFAULT_NORMALIZED


def _samples_for(horizon: float, rho: float) -> int:
    """At least SWEEP_MIN_SAMPLES and 20 samples per period ``2π/ρ`` on ``[0, horizon]``."""
    return int(max(SWEEP_MIN_SAMPLES, math.ceil(20 * horizon * rho / (2 * math.pi)) + 1))


def sweep_worst_configuration(theta2=SWEEP_THETA2, theta3=SWEEP_THETA3, *, own_grid: bool = False) -> SweepWorstCase:
    """Find the worst configuration of the report's method (order 7, ``a = 0.2``) over a radial sweep.

    The radial model is the generated one (:func:`flexred.codegen.load`) with the package default
    parameters; with ``own_grid=False`` the grid runs through :func:`flexred.reduction.sweep.sweep`
    (the batched kernel), with ``own_grid=True`` through a loop of
    :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation` and this module's exact step
    samples (the same definition of the error, an independent implementation).

    Parameters
    ----------
    theta2, theta3 : str or sequence of float
        Grid axes [deg], as for :func:`flexred.reduction.sweep.sweep` (``"START:STOP:COUNT"``).

    Raises
    ------
    FlexredValueError
        Bad grid axes; or no configuration gives an order-7 model.
    """
    from flexred import codegen
    from flexred.reduction.sweep.api import parse_axis

    axis2, axis3 = parse_axis(theta2, "sweep_theta2"), parse_axis(theta3, "sweep_theta3")
    model = codegen.load("radial")
    params = _sweep_parameters()
    horizon = SWEEP_HORIZONS[1]
    n_configs = axis2.degrees.size * axis3.degrees.size
    if not own_grid:
        from flexred.reduction.sweep.api import sweep

        n_time = SWEEP_MIN_SAMPLES
        while True:
            ds = sweep(
                model,
                theta2=axis2,
                theta3=axis3,
                order=SWEEP_ORDER,
                shift=SWEEP_SHIFT,
                params=params,
                method="shifted_bt",
                horizon=horizon,
                n_time=n_time,
                progress=False,
                executor="serial",
            )
            needed = _samples_for(horizon, float(np.nanmax(ds.frequencies.values)))
            if needed <= n_time:
                break
            n_time = needed
        # this module's definition (_step_relative_error): the largest error over the largest response
        with np.errstate(invalid="ignore", divide="ignore"):
            relative = ds.step_error.values / ds.step_peak_channel.max(("output", "input")).values
        values = np.where(ds.status.values == 0, relative, np.nan)  # (theta2, theta3)
        if not np.isfinite(values).any():
            raise FlexredValueError(
                f"sweep_theta2={theta2!r}, sweep_theta3={theta3!r}: the sweep gave no order-{SWEEP_ORDER} model"
            )
        i2, i3 = np.unravel_index(int(np.nanargmax(values)), values.shape)
        return SweepWorstCase(
            float(axis2.degrees[i2]),
            float(axis3.degrees[i3]),
            float(values[i2, i3]),
            n_configs,
            n_time,
            "flexred.reduction.sweep",
        )
    from flexred.reduction.reductors.shifted import shifted_balanced_truncation

    worst = None
    n_time = SWEEP_MIN_SAMPLES
    for d2 in axis2.degrees:
        for d3 in axis3.degrees:
            full = model.second_order(np.deg2rad([0.0, d2, d3]), params)
            try:
                reduced = shifted_balanced_truncation(full, SWEEP_ORDER, SWEEP_SHIFT).reduced
            except FlexredValueError:
                continue
            n_time = max(
                n_time,
                _n_samples(
                    horizon,
                    np.asarray(system_arrays(full, "full")[0]),
                    np.asarray(system_arrays(reduced, "reduced")[0]),
                ),
            )
            err = _step_relative_error(full, reduced, horizon)
            if worst is None or err > worst[2]:
                worst = (float(d2), float(d3), err)
    if worst is None:
        raise FlexredValueError(
            f"sweep_theta2={theta2!r}, sweep_theta3={theta3!r}: no configuration gave an order-{SWEEP_ORDER} model"
        )
    return SweepWorstCase(*worst, n_configs, n_time, "own grid")


def _sweep_case(use_sweep_module: bool = True, theta2=SWEEP_THETA2, theta3=SWEEP_THETA3) -> CompareCase:
    """The radial model at the configuration of the sweep where the report's method is worst (long horizon)."""
    from flexred import codegen

    worst = sweep_worst_configuration(theta2, theta3, own_grid=not use_sweep_module)
    full = codegen.load("radial").second_order(np.deg2rad([0.0, worst.theta2, worst.theta3]), _sweep_parameters())
    from flexred.reduction.sweep.api import parse_axis

    def axis_text(label: str, value) -> str:
        degrees = value if isinstance(value, str) else ", ".join(f"{d:g}" for d in parse_axis(value, label).degrees)
        return f"{label} = {degrees}"

    grid = f"{axis_text('θ2', theta2)}, {axis_text('θ3', theta3)}"
    return CompareCase(
        name="sweep",
        title=f"sweep worst case: radial, θ3 = {worst.theta3:g}°",
        description=(
            f"generated radial model (flexred.codegen.load) with the default parameters at θ2 = {worst.theta2:g}°, "
            f"θ3 = {worst.theta3:g}°: the configuration of the sweep over {grid} [deg] ({worst.n_configs} "
            f"configurations, {worst.source}) where the report's order-{SWEEP_ORDER} model has the largest "
            f"T = {SWEEP_HORIZONS[1]:g} step error ({worst.error:.3g}), a = {SWEEP_SHIFT:g}"
        ),
        full=full,
        n_states=2 * full.n,
        shift=SWEEP_SHIFT,
        horizons=SWEEP_HORIZONS,
        printed=None,
    )


def build_case(
    name: str, *, use_sweep_module: bool = True, sweep_theta2=SWEEP_THETA2, sweep_theta3=SWEEP_THETA3
) -> CompareCase:
    """Build the named case (``"example1"``, ``"example2"``, ``"sweep"``).

    ``sweep_theta2``, ``sweep_theta3`` [deg] are the grid searched by the ``sweep`` case
    (:func:`sweep_worst_configuration`; ``use_sweep_module=False``: the own-grid loop).

    Raises
    ------
    FlexredValueError
        Unknown name, or a bad grid.
    """
    builders: dict[str, Callable[[], CompareCase]] = {
        "example1": _example1_case,
        "example2": _example2_case,
        "sweep": lambda: _sweep_case(use_sweep_module, sweep_theta2, sweep_theta3),
    }
    if name not in builders:
        raise FlexredValueError(f"example: unknown {name!r} (allowed: {', '.join(CASE_NAMES)})")
    return builders[name]()


def arm_case(arm, *, theta_deg, params=None, shift: float, horizons: tuple[float, float]) -> CompareCase:
    """A case of a user-defined arm at one configuration (``flexred compare --model FILE.py:NAME``).

    Parameters
    ----------
    arm : ArmModel
    theta_deg : mapping or sequence
        The configuration [deg] (see :meth:`ArmModel.second_order`).
    params : optional
        Parameter values (default: the arm's defaults).
    shift : float
        Shift ``a > 0`` [1/time unit of the arm].
    horizons : (float, float)
        Short and long step-response horizons [time unit of the arm].
    """
    full = arm.second_order(theta_deg=theta_deg, params=params)
    where = ", ".join(f"{k} = {v:g}°" for k, v in (theta_deg.items() if hasattr(theta_deg, "items")
                                                  else zip(arm.angle_names, theta_deg)))  # fmt: skip
    unit = arm.units.time
    return CompareCase(
        name=arm.name, title=f"{arm.name}: {where}",
        description=(f"arm {arm.name} ({', '.join(arm.inputs)} -> {', '.join(arm.outputs)}) at {where}, time in {unit}, "
                     f"a = {shift:g} 1/{unit}, horizons {horizons[0]:g} and {horizons[1]:g} {unit}"),
        full=full, n_states=2 * full.n, shift=float(shift), horizons=(float(horizons[0]), float(horizons[1])),
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# measurements


def _step_relative_error(full, reduced, horizon: float) -> float:
    Af, Bf, Cf, Df = system_arrays(full, "full")
    Ar, Br, Cr, Dr = system_arrays(reduced, "reduced")
    n = _n_samples(horizon, Af, Ar)
    yf = step_samples(Af, Bf, Cf, Df, horizon, n)
    yr = step_samples(Ar, Br, Cr, Dr, horizon, n)
    if not (np.isfinite(yf).all() and np.isfinite(yr).all()):
        return float("inf")
    return float(np.abs(yf - yr).max() / np.abs(yf).max())


def _full_peak(full, horizon: float) -> float:
    A, B, C, D = system_arrays(full, "full")
    return float(np.abs(step_samples(A, B, C, D, horizon, _n_samples(horizon, A))).max())


def _measure(
    case: CompareCase,
    method: str,
    order: int,
    reduced,
    rho_full: float,
    n_zero_full: int,
    with_bound: bool,
    poles=None,
    gap_bound: float | None = None,
    with_gap: bool = False,
) -> CompareRow:
    from flexred.reduction.certificate import horizon_certificate

    if poles is None:
        poles = np.linalg.eigvals(np.asarray(system_arrays(reduced, "reduced")[0]))
    rhp = int(np.count_nonzero(poles.real > RHP_RTOL * max(1.0, rho_full)))
    rigid = int(np.count_nonzero(np.abs(poles) <= RIGID_RTOL * rho_full)) >= n_zero_full
    short, long_ = case.horizons
    e_short = _step_relative_error(case.full, reduced, short)
    e_long = _step_relative_error(case.full, reduced, long_)
    bound = None
    if with_bound:
        try:
            cert = horizon_certificate(case.full, reduced, long_, weights=None)
            bound = cert.step / _full_peak(case.full, long_)
        except (FlexredValueError, np.linalg.LinAlgError):  # no admissible weight / a failed Schur form
            bound = None
    nu, nu_frequency = None, None
    if with_gap:
        from flexred.reduction.algorithms.gap import nu_gap

        gap = nu_gap(case.full, reduced)
        nu = float(gap.value)
        nu_frequency = float(gap.frequency) if gap.winding_condition and np.isfinite(gap.frequency) else None
    return CompareRow(case.name, method, order, e_short, e_long, rhp, rigid, bound, "ok", gap_bound, nu, nu_frequency)


def _reduce(case: CompareCase, method: str, order: int):
    """The reduced model and its a-priori ν-gap bound (None where the method has none), or raise
    FlexredValueError with the reason it is not one of ``order``."""
    if method == "balred":
        import control

        full_ss = case.full if isinstance(case.full, control.StateSpace) else case.full.to_statespace()
        try:
            reduced = control.balred(full_ss, order)
        except ValueError as exc:
            raise FlexredValueError(f"balred: {exc}") from exc
        if reduced.nstates != order:
            raise FlexredValueError(f"balred returned order {reduced.nstates} (keeps every jω-axis pole)")
        return reduced, None
    if method == LQG_METHOD:
        from flexred.models.errors import StabilityError
        from flexred.reduction.reductors.lqg_bt import lqg_balanced_truncation

        try:
            return lqg_balanced_truncation(case.full, order, 0.0).reduced, None
        except (StabilityError, ValueError) as exc:
            raise FlexredValueError(f"lqg_bt: {exc}") from exc
    if method == CERTIFIED_SHIFT_METHOD:
        from flexred.reduction.certificate import certified_shift

        choice = certified_shift(
            case.full, order, case.horizons[1], method="shifted_bt", shifts=case.shift * CERTIFIED_SHIFT_FACTORS
        )
        return choice.result.reduced, None
    from flexred.reduction.reductors.methods import METHODS

    result = METHODS[method](case.full, order, case.shift)
    return result.reduced, getattr(result, "gap_bound", None)


def _case_tasks(case: CompareCase, methods: Sequence[str], orders: Sequence[int] | None) -> int:
    """Number of rows :func:`compare_case` computes (for the progress bar)."""
    orders = list(range(1, case.n_states)) if orders is None else list(orders)
    count = 0
    for method in methods:
        if method == "printed":
            count += int(case.printed is not None and case.printed_order in orders)
        else:
            count += len(orders)
    return count


def compare_case(
    case: CompareCase,
    *,
    methods: Sequence[str] = ALL_METHODS,
    orders: Sequence[int] | None = None,
    with_bound: bool = True,
    with_gap: bool = False,
    progress=None,
) -> list[CompareRow]:
    """Rows for every method and order of one case (failures included, with their reason).

    ``with_gap``: also measure the ν-gap δν(full, reduced) of every row
    (:func:`flexred.reduction.algorithms.gap.nu_gap`; about 0.5-5 s per row). The a-priori gap bound of the
    methods that have one (``ncf_bt``) is always reported.

    ``progress``: an object with ``update(n)`` (a tqdm bar) told of every finished row, or None.
    """
    A_full = np.asarray(system_arrays(case.full, "full")[0])
    full_poles = np.linalg.eigvals(A_full)
    rho = float(np.abs(full_poles).max())
    n_zero = int(np.count_nonzero(np.abs(full_poles) <= RIGID_RTOL * rho))
    orders = list(range(1, case.n_states)) if orders is None else list(orders)
    rows: list[CompareRow] = []
    for method in methods:
        if method == "printed":
            if case.printed is None:
                continue
            order = case.printed_order
            if order in orders:
                rows.append(
                    _measure(
                        case,
                        "printed",
                        order,
                        case.printed,
                        rho,
                        n_zero,
                        with_bound,
                        poles=case.printed_poles,
                        with_gap=with_gap,
                    )
                )
                if progress is not None:
                    progress.update(1)
            continue
        for order in orders:
            try:
                reduced, gap_bound = _reduce(case, method, order)
            except (FlexredValueError, np.linalg.LinAlgError) as exc:
                rows.append(CompareRow(case.name, method, order, status=f"failed: {exc}"))
            else:
                rows.append(
                    _measure(
                        case, method, order, reduced, rho, n_zero, with_bound, gap_bound=gap_bound, with_gap=with_gap
                    )
                )
            if progress is not None:
                progress.update(1)
    return rows


def run_comparison(
    names: Sequence[str] = CASE_NAMES,
    *,
    methods: Sequence[str] = ALL_METHODS,
    orders: Sequence[int] | None = None,
    with_bound: bool = True,
    with_gap: bool = False,
    use_sweep_module: bool = True,
    sweep_theta2=SWEEP_THETA2,
    sweep_theta3=SWEEP_THETA3,
    progress: bool = False,
) -> tuple[list[CompareCase], list[CompareRow]]:
    """Build the cases and compare; returns ``(cases, rows)``.

    ``sweep_theta2``, ``sweep_theta3``: the grid [deg] searched for the ``sweep`` case's
    configuration (see :func:`sweep_worst_configuration`). ``progress``: show a tqdm bar on
    stderr (one step per case built and per row computed).

    Raises
    ------
    FlexredValueError
        Unknown case or method names, or a bad sweep grid.
    """
    from flexred.reduction.reductors.methods import METHODS

    unknown = [m for m in methods if m not in KNOWN_METHODS and m not in METHODS]
    if unknown:
        raise FlexredValueError(f"methods: unknown {unknown} (allowed: {', '.join(KNOWN_METHODS)})")
    if "sweep" in names:  # a bad grid is reported before any work
        from flexred.reduction.sweep.api import parse_axis

        parse_axis(sweep_theta2, "sweep_theta2")
        parse_axis(sweep_theta3, "sweep_theta3")
    import sys

    from tqdm import tqdm

    with tqdm(
        total=len(names),
        desc="compare: building cases",
        unit="case",
        file=sys.stderr,
        disable=not progress,
        leave=False,
    ) as bar:
        cases = []
        for name in names:
            bar.set_postfix_str(name)
            cases.append(
                build_case(
                    name, use_sweep_module=use_sweep_module, sweep_theta2=sweep_theta2, sweep_theta3=sweep_theta3
                )
            )
            bar.update(1)
    case_orders = {
        case.name: None if orders is None else [r for r in orders if 1 <= r < case.n_states] for case in cases
    }
    total = sum(_case_tasks(case, methods, case_orders[case.name]) for case in cases)
    rows: list[CompareRow] = []
    with tqdm(total=total, desc="compare", unit="model", file=sys.stderr, disable=not progress) as bar:
        for case in cases:
            bar.set_postfix_str(case.name)
            rows += compare_case(
                case,
                methods=methods,
                orders=case_orders[case.name],
                with_bound=with_bound,
                with_gap=with_gap,
                progress=bar,
            )
    return cases, rows


# ---------------------------------------------------------------------------------------------
# the target


def target_lines(rows: Sequence[CompareRow]) -> list[TargetLine]:
    """Check the target for every model of the report's method (computed ``shifted_bt`` and ``printed``)."""
    lines = []
    for report in rows:
        if report.method not in REPORT_METHODS or not report.ok:
            continue
        candidates = [
            r
            for r in rows
            if r.example == report.example
            and r.method in FLEXRED_METHODS
            and r.ok
            and r.order <= report.order
            and r.rhp_poles == 0
            and r.error_long is not None
        ]
        if not candidates:
            lines.append(
                TargetLine(
                    report.example,
                    report.order,
                    report.method,
                    report.error_long,
                    None,
                    None,
                    None,
                    False,
                    _no_candidate_reason(rows, report),
                )
            )
            continue
        best = min(candidates, key=lambda r: (r.error_long, r.order))
        ratio = best.error_long / report.error_long if report.error_long else math.inf
        met = ratio <= 0.1
        if met:
            reason = f"ratio {ratio:.2e}"
        else:
            reason = f"ratio {ratio:.3g} (needs <= 0.1, misses by a factor {ratio / 0.1:.3g}); " + _why(
                rows, report, best
            )
        lines.append(
            TargetLine(
                report.example,
                report.order,
                report.method,
                report.error_long,
                best.method,
                best.order,
                best.error_long,
                met,
                reason,
            )
        )
    return lines


def _no_candidate_reason(rows, report) -> str:
    lower = sorted({r.order for r in rows if r.example == report.example and r.method in FLEXRED_METHODS and r.ok})
    smallest = lower[0] if lower else None
    return (
        f"no flexred model of order <= {report.order}: keeping the rigid-body double poles exactly needs "
        f"{smallest} states, and a second-order (jω-axis) model has an even order; a model of order "
        f"{report.order} with poles in the closed left half plane cannot follow the t² growth of the rigid-body "
        f"response (the report's model of this order has {report.rhp_poles} right-half-plane pole(s))"
        if smallest
        else "no flexred model succeeded"
    )


def _why(rows, report, best) -> str:
    if not best.rigid_kept:
        return (
            f"the best marginally stable model ({best.method}, order {best.order}) cannot keep all rigid-body "
            "double poles at this order, so it misses the t² growth of the full response"
        )
    return (
        f"the report's order-{report.order} model is already accurate on this horizon "
        f"(error {report.error_long:.3g}); the best flexred model ({best.method}, order {best.order}) is "
        "limited by the truncated flexible modes' oscillation"
    )


# ---------------------------------------------------------------------------------------------
# output


def _fmt(value, spec=".2e") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(value, spec)


def format_table(cases: Sequence[CompareCase], rows: Sequence[CompareRow]) -> str:
    """Text table, one block per case: rows = orders, one line per method."""
    out = []
    for case in cases:
        short, long_ = case.horizons
        out.append(f"== {case.name}: {case.description}")
        out.append(
            f"   errors: max |y - y_r| / max |y| of the unit step responses on [0, {short:g}] (short) and "
            f"[0, {long_:g}] (long); bound: certified bound on the long-horizon error, same normalization; "
            "gap_bnd: a-priori bound on the nu-gap (ncf_bt); nu_gap: measured nu-gap (--gap)"
        )
        header = (
            f"{'order':>5}  {'method':<18} {'err_short':>10} {'err_long':>10} {'bound':>10} {'gap_bnd':>9} "
            f"{'nu_gap':>9} {'rhp':>4} {'rigid':>5}  status"
        )
        out.append(header)
        out.append("-" * len(header))
        case_rows = sorted(
            (r for r in rows if r.example == case.name),
            key=lambda r: (r.order, KNOWN_METHODS.index(r.method) if r.method in KNOWN_METHODS else 99),
        )
        last_order = None
        for r in case_rows:
            if last_order is not None and r.order != last_order:
                out.append("")
            last_order = r.order
            status = "ok" if r.ok else r.status[:90]
            out.append(
                f"{r.order:>5}  {r.method:<18} {_fmt(r.error_short):>10} {_fmt(r.error_long):>10} {_fmt(r.bound):>10} "
                f"{_fmt(r.gap_bound, '.3g'):>9} {_fmt(r.nu_gap, '.3g'):>9} "
                f"{_fmt(r.rhp_poles, 'd'):>4} {_fmt(r.rigid_kept):>5}  {status}"
            )
        out.append("")
    return "\n".join(out)


def format_targets(lines: Sequence[TargetLine]) -> str:
    """One line per report model: met / not met, best flexred model and ratio, or the reason."""
    out = ["Target: best flexred model of the same or lower order, no RHP pole, long-horizon error <= 0.1 x report's"]
    for t in lines:
        flag = "MET    " if t.met else "NOT MET"
        best = f"{t.best_method} (order {t.best_order}) {t.best_error:.2e}" if t.best_method else "none"
        out.append(
            f"  {flag} {t.example:<9} order {t.order} {t.report_method:<10} error {_fmt(t.report_error)} | best {best} | {t.reason}"
        )
    n_met = sum(t.met for t in lines)
    out.append(f"  {n_met} of {len(lines)} report models met the target")
    return "\n".join(out)


def write_csv(rows: Sequence[CompareRow], path) -> None:
    """CSV with :data:`CSV_COLUMNS` (empty cells where a value does not exist)."""
    from flexred.output import open_atomic

    with open_atomic(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for r in rows:
            writer.writerow(
                [
                    r.example,
                    r.method,
                    r.order,
                    "" if r.error_short is None else repr(r.error_short),
                    "" if r.error_long is None else repr(r.error_long),
                    "" if r.rhp_poles is None else r.rhp_poles,
                    "" if r.rigid_kept is None else int(r.rigid_kept),
                    "" if r.bound is None else repr(r.bound),
                    "" if r.gap_bound is None else repr(r.gap_bound),
                    "" if r.nu_gap is None else repr(r.nu_gap),
                    "" if r.nu_gap_frequency is None else repr(r.nu_gap_frequency),
                    r.status,
                ]
            )


def plot_comparison(cases: Sequence[CompareCase], rows: Sequence[CompareRow], path) -> None:
    """PNG: long- (top) and short-horizon (bottom) error against order, one line per method, log scale.

    Models with right-half-plane poles are circled; the certified bound of ``structure_bt`` is
    drawn on the long horizon; one legend for all panels, below them.
    """
    # the object-oriented API: no pyplot state, and the caller's backend is left alone
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(5 * len(cases), 8.2))
    axes = fig.subplots(2, len(cases), squeeze=False)
    # rigid_modal and structure_bt often coincide: large open squares around small filled triangles
    styles = {
        "shifted_bt": dict(marker="o", ls="-"),
        "printed": dict(marker="*", ls="none", ms=13),
        "balred": dict(marker="x", ls="none"),
        "rigid_modal": dict(marker="s", ls="-", ms=9, mfc="none", mew=1.5),
        "structure_bt": dict(marker="^", ls="-", ms=5),
        "structure_bt_free": dict(marker="v", ls="--"),
        "rigid_shifted_bt": dict(marker="d", ls=":"),
        CERTIFIED_SHIFT_METHOD: dict(marker="o", ls=":"),
    }
    colors = {m: f"C{i}" for i, m in enumerate(KNOWN_METHODS)}
    shown: dict[str, Line2D] = {}
    for col, case in enumerate(cases):
        for row_index, (attr, horizon, which) in enumerate(
            (("error_long", case.horizons[1], "long"), ("error_short", case.horizons[0], "short"))
        ):
            ax = axes[row_index][col]
            for method in KNOWN_METHODS:
                pts = [
                    (r.order, getattr(r, attr), r.rhp_poles)
                    for r in rows
                    if r.example == case.name and r.method == method and r.ok and getattr(r, attr)
                ]
                if not pts:
                    continue
                x, y, rhp = zip(*sorted(pts))
                style = {"ms": 6, **styles.get(method, dict(marker="o", ls="-"))}
                (line,) = ax.semilogy(x, y, color=colors[method], label=method, **style)
                shown.setdefault(method, line)
                bad = [(xi, yi) for xi, yi, n in zip(x, y, rhp) if n]
                if bad:
                    bx, by = zip(*bad)
                    ax.semilogy(bx, by, "o", ms=14, mfc="none", mec="black", mew=0.8, zorder=0)
            if row_index == 0:
                pts = [
                    (r.order, r.bound)
                    for r in rows
                    if r.example == case.name and r.method == "structure_bt" and r.ok and r.bound
                ]
                if pts:
                    x, y = zip(*sorted(pts))
                    shown.setdefault("bound", ax.semilogy(x, y, "_", ms=16, mew=2, color="gray")[0])
            ax.set_title(f"{case.title or case.name}\n{which} horizon T = {horizon:g}", fontsize=10)
            ax.set_xlabel("reduced order")
            ax.set_ylabel("max |y - y_r| / max |y|  (unit steps)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(True, which="both", alpha=0.3)
    handles = [shown[m] for m in KNOWN_METHODS if m in shown]
    labels = [m for m in KNOWN_METHODS if m in shown]
    if "bound" in shown:
        handles.append(shown["bound"])
        labels.append("certified bound (structure_bt)")
    handles.append(Line2D([], [], ls="none", marker="o", ms=14, mfc="none", mec="black", mew=0.8))
    labels.append("circled: right-half-plane pole(s)")
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), fontsize=9, frameon=False)
    fig.suptitle(
        "flexred compare: step-response error of the reduced models against their order (failed orders omitted)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.08, 1, 0.97))
    from flexred.output import save_figure

    save_figure(fig, path, dpi=110)
