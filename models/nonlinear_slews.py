r"""Validity of the linear models along a motion: slews of the nonlinear plant (issue 11 item 2).

A joint is slewed from one angle to another along a smooth rigid trajectory (quintic in time:
zero velocity and acceleration at both ends) with the computed torque of the *rigid* arm
(:func:`rigid_slew_torques`), then the torques are switched off and the arm rings out for
``settle`` time units. The same torques, held over each sample (zero-order hold), drive

* the nonlinear plant (:func:`flexred.models.nonlinear.nonlinear_plant`);
* ``frozen``: the full linear (coupled, 7-coordinate) model ``M(θ0) δä + K(θ0) δa = B τ`` at the
  start configuration;
* ``local``: the linear models along the path, ``M(θ_r(t)), K(θ_r(t))`` at the current rigid
  configuration, switched at every sample (each interval integrated exactly);
* any further scheduled linear model given as ``extra_models`` (e.g. a parametric reduced model).

The linear models come from :func:`flexred.codegen.load` (the symbolic linearization and
condensation), not from the plant. The error of a model is the largest difference of the tip
deflection ``v̄_y3`` (in units of ``ℓ3``) over the whole horizon, relative to the largest tip
deflection of the nonlinear plant.

Examples
--------
>>> from flexred.models.nonlinear_slews import slew_validity
>>> v = slew_validity(durations=(20.0,), settle=5.0)                  # doctest: +SKIP
>>> float(v.errors.sel(model="local", duration=20.0)) < 0.05          # doctest: +SKIP
True
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
import scipy.linalg

from flexred.models.angles import finite_angle, finite_angles
from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = [
    "SlewValidity",
    "slew_validity",
    "rigid_slew_torques",
    "quintic",
    "DEFAULT_BOX_DEG",
    "plot_slew_validity",
    "scheduled_from_parametric",
]

#: Default angle box [deg] the slews must stay in: the configuration sweep's default ``θ3`` range
#: (``reduction.sweep``: 0:180), ``θ2`` likewise, ``θ1`` one turn.
DEFAULT_BOX_DEG: Mapping[str, tuple[float, float]] = {
    "theta1": (-180.0, 180.0),
    "theta2": (0.0, 180.0),
    "theta3": (0.0, 180.0),
}


def quintic(s):
    """``10 s³ - 15 s⁴ + 6 s⁵`` and its first two derivatives in ``s`` (clipped to [0, 1])."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3


def _finite_real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FlexredTypeError(f"{name}={value!r} has type {type(value).__name__}; a real number is required")
    v = float(value)
    if not math.isfinite(v):
        raise FlexredValueError(f"{name}={value!r} is not finite; a finite number is required")
    return v


def rigid_trajectory(t, start: np.ndarray, stop: np.ndarray, duration: float):
    """Angles, rates and accelerations of the quintic rigid slew at the times ``t`` (N, 3)."""
    s, ds, dds = quintic(np.asarray(t) / duration)
    delta = stop - start
    return start + s[:, None] * delta, ds[:, None] * delta / duration, dds[:, None] * delta / duration**2


def rigid_slew_torques(plant, t_mid, start, stop, duration: float) -> np.ndarray:
    """Computed torques of the rigid arm along the quintic slew, at the times ``t_mid``.

    The rigid arm is the plant with its deflections held at zero: ``τ = M_θθ(θ) θ̈ + h_θ(θ, θ̇)``
    (the angle rows of the plant's equations with zero deflection and deflection rates).

    Parameters
    ----------
    plant : NonlinearPlant
    t_mid : array_like, shape (K,)
        Times [s] (typically the midpoints of the samples, for a zero-order hold).
    start, stop : array_like, shape (3,)
        Start and end angles ``θ1, θ2, θ3`` [rad].
    duration : float
        Slew time [s]; after it the torques are zero.

    Returns
    -------
    numpy.ndarray, shape (K, m)
    """
    t_mid = np.asarray(t_mid, dtype=float)
    th, dth, ddth = rigid_trajectory(t_mid, start, stop, duration)
    idx = [plant.coordinates.index(n) for n in plant.angles]
    n, m = plant.n, len(plant.inputs)
    out = np.zeros((t_mid.size, m))
    for k in range(t_mid.size):
        if t_mid[k] >= duration:
            continue
        a = np.zeros(n)
        ad = np.zeros(n)
        a[idx], ad[idx] = th[k], dth[k]
        M = np.array(plant.mass_matrix_function(a, plant.parameters))
        h = -np.array(plant.rhs_function(a, ad, np.zeros(m), plant.parameters)).ravel()
        tau_gen = M[np.ix_(idx, idx)] @ ddth[k] + h[idx]
        out[k] = tau_gen  # the generalized forces on θ1, θ2, θ3 are τ1, τ2, τ3
    return out


def _zoh_step(M, K, B, dt):
    """Exact zero-order-hold transition of ``M q'' + K q = B u`` over ``dt``: ``(Φ, Γ)``."""
    n, m = B.shape
    Minv = np.linalg.solve(M, np.c_[K, B])
    A = np.zeros((2 * n + m, 2 * n + m))
    A[:n, n : 2 * n] = np.eye(n)
    A[n : 2 * n, :n] = -Minv[:, :n]
    A[n : 2 * n, 2 * n :] = Minv[:, n:]
    E = scipy.linalg.expm(A * dt)
    return E[: 2 * n, : 2 * n], E[: 2 * n, 2 * n :]


def _simulate_scheduled(matrices: Callable, t: np.ndarray, U: np.ndarray, n: int, frozen: bool) -> np.ndarray:
    """States ``[δq; δq']`` (N, 2n) of a linear model scheduled per interval (exact ZOH per interval)."""
    x = np.zeros(2 * n)
    X = np.zeros((t.size, 2 * n))
    dt = np.diff(t)
    cache = None
    for k in range(t.size - 1):
        if frozen and cache is not None and abs(dt[k] - cache[0]) <= 1e-12 * dt[k]:
            Phi, Gam = cache[1]
        else:
            Phi, Gam = _zoh_step(*matrices(k), dt[k])
            if frozen:
                cache = (dt[k], (Phi, Gam))
        x = Phi @ x + Gam @ U[k]
        X[k + 1] = x
    return X


@dataclass(frozen=True)
class SlewValidity:
    """Tip-deflection errors of linear models along slews of the nonlinear plant.

    Attributes
    ----------
    joint : str
        The slewed joint.
    start_deg, stop_deg : float
        Its start and end angles [deg].
    base_deg : tuple of float
        ``θ1, θ2, θ3`` at the start [deg].
    output : str
        The compared tip deflection (a coordinate of the coupled model, e.g. ``vbar_y3``).
    dataset : xarray.Dataset
        Dimensions ``duration`` [s], ``model`` and ``time`` (per duration, as ``time_<k>``); variables
        ``error`` (duration, model): max |Δ output| / max |output of the nonlinear plant|;
        ``peak_rate`` (duration) [rad/s]; ``max_deflection`` (duration) of the nonlinear plant
        [ℓ3]; ``residual_deflection`` (duration): its largest value after the slew [ℓ3];
        and the trajectories ``response_<k>`` (model incl. ``nonlinear``, time).
    """

    joint: str
    start_deg: float
    stop_deg: float
    base_deg: tuple[float, ...]
    output: str
    dataset: object

    @property
    def errors(self):
        """``error`` (duration, model)."""
        return self.dataset["error"]

    def table(self) -> str:
        """A markdown table of the errors against slew time and peak joint rate."""
        ds = self.dataset
        models = list(ds.model.values)
        head = (
            "| slew time | peak rate [rad/time] | max tip defl. [ℓ3] | residual [ℓ3] | "
            + " | ".join(f"error {m}" for m in models)
            + " |"
        )
        lines = [head, "|" + "---|" * (4 + len(models))]
        for i, d in enumerate(ds.duration.values):
            errs = " | ".join(f"{float(ds.error[i, j]):.3g}" for j in range(len(models)))
            lines.append(
                f"| {d:g} | {float(ds.peak_rate[i]):.3g} | {float(ds.max_deflection[i]):.3g} | "
                f"{float(ds.residual_deflection[i]):.3g} | {errs} |"
            )
        return "\n".join(lines)


def _check_box(angles_deg: Mapping[str, float], box: Mapping[str, tuple[float, float]]) -> None:
    for name, value in angles_deg.items():
        if name in box:
            lo, hi = box[name]
            if not lo <= value <= hi:
                raise FlexredValueError(
                    f"{name} = {value:g} deg is outside the model's angle box [{lo:g}, {hi:g}] deg; "
                    f"slews must stay in the box {dict(box)}"
                )


def slew_validity(
    plant=None,
    *,
    joint: str = "theta3",
    start_deg: float = 30.0,
    stop_deg: float = 120.0,
    base_deg: Sequence[float] = (0.0, 60.0, 30.0),
    durations: Sequence[float] = (160.0, 80.0, 40.0, 20.0, 10.0, 5.0),
    settle: float = 20.0,
    dt: float = 0.1,
    output: str = "vbar_y3",
    box_deg: Mapping[str, tuple[float, float]] | None = None,
    extra_models: Mapping[str, Callable] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> SlewValidity:
    """Slew one joint at increasing speeds; compare the tip deflection of linear models with the plant.

    Parameters
    ----------
    plant : NonlinearPlant, optional
        Default :func:`~flexred.models.nonlinear.nonlinear_plant` (``m3 = ℓ3 = Kb3 = 1``: time is
        normalized time).
    joint : {"theta1", "theta2", "theta3"}
        The slewed joint; the other two angles stay at ``base_deg`` along the rigid trajectory.
    start_deg, stop_deg : float
        Start and end of the slew [deg]; the start replaces the joint's entry of ``base_deg``.
    base_deg : sequence of 3 floats
        ``θ1, θ2, θ3`` at the start [deg].
    durations : sequence of float
        Slew times [s] (> 0), slow to fast.
    settle : float
        Time [s] after the slew, with zero torque, included in the comparison (>= 0).
    dt : float
        Zero-order-hold sample time [s] (> 0); a slew gets at least 50 samples.
    output : str
        Compared coordinate of the coupled model (``vbar_y3``: in-plane tip deflection [ℓ3]).
    box_deg : mapping name -> (low, high), optional
        The angle box [deg] every angle of the slew must lie in (default :data:`DEFAULT_BOX_DEG`).
    extra_models : mapping name -> callable, optional
        Further scheduled linear models: ``f(theta (3,) [rad]) -> (M, K, B, c)`` with ``M q'' + K q
        = B τ`` in the plant's units and ``c @ q`` the compared output; evaluated at the current
        rigid configuration of every sample, like ``local``.
    rtol, atol : float
        Tolerances of the nonlinear plant's integrator.

    Returns
    -------
    SlewValidity

    Raises
    ------
    FlexredValueError
        A slew angle outside the box, ``dt <= 0`` or not finite, a duration <= 0, an unknown
        joint or output.
    FlexredTypeError
        Non-numeric arguments.
    """
    import xarray as xr

    from flexred import codegen
    from flexred.models.manipulator.parameters import PhysicalParameters, normalize
    from flexred.models.nonlinear import nonlinear_plant

    plant = nonlinear_plant() if plant is None else plant
    start_deg, stop_deg, dt, settle, base, durations, j, start, stop = _slew_arguments(
        joint, start_deg, stop_deg, base_deg, durations, settle, dt, box_deg
    )

    coupled = codegen.load("coupled", "casadi", compile=False)
    if output not in coupled.coordinates:
        raise FlexredValueError(f"output={output!r} is not a coordinate of the coupled model {coupled.coordinates}")
    if tuple(coupled.coordinates) != plant.coordinates:
        raise FlexredValueError(
            f"the plant's coordinates {plant.coordinates} are not the coupled model's {coupled.coordinates}"
        )
    phys = PhysicalParameters.from_mapping(dict(zip(plant.parameter_names, plant.parameters)))
    norm = normalize(phys)
    mscale, kscale = phys["m3"] * phys["l3"] ** 2, phys["Kb3"] * phys["l3"] ** 2
    B = np.array(coupled.B)  # normalized torques per normalized force = physical per physical
    n = plant.n
    io = plant.coordinates.index(output)
    c_out = np.zeros(n)
    c_out[io] = 1.0
    models = ["frozen", "local", *(extra_models or {})]

    errors = np.zeros((len(durations), len(models)))
    peak = np.zeros(len(durations))
    maxdef = np.zeros(len(durations))
    resid = np.zeros(len(durations))
    data = {}
    for i, T in enumerate(durations):
        t, responses = _slew_responses(
            plant, coupled, norm, (mscale, kscale), B, io, output, T, dt, settle, start, stop, extra_models, rtol, atol
        )
        y_nl = responses["nonlinear"]
        scale = np.abs(y_nl).max()
        for jm, name in enumerate(models):
            errors[i, jm] = np.abs(responses[name] - y_nl).max() / scale
        peak[i] = 1.875 * abs(stop[j] - start[j]) / T
        maxdef[i] = scale
        resid[i] = np.abs(y_nl[t > T]).max() if (t > T).any() else 0.0
        data[f"response_{i}"] = (("model_all", f"time_{i}"), np.array([responses[m] for m in ["nonlinear", *models]]))
        data[f"time_{i}"] = (f"time_{i}", t, {"units": "s"})
    dataset = xr.Dataset(
        {
            "error": (
                ("duration", "model"),
                errors,
                {"units": "1", "long_name": f"max |Δ{output}| / max |{output}| (nonlinear)"},
            ),
            "peak_rate": ("duration", peak, {"units": "rad/s"}),
            "max_deflection": ("duration", maxdef, {"units": "l3"}),
            "residual_deflection": ("duration", resid, {"units": "l3"}),
            **{k: v for k, v in data.items() if k.startswith("response_")},
        },
        coords={
            "duration": ("duration", np.array(durations), {"units": "s"}),
            "model": models,
            "model_all": ["nonlinear", *models],
            **{k: v for k, v in data.items() if k.startswith("time_")},
        },
        attrs={
            "joint": joint,
            "start_deg": start_deg,
            "stop_deg": stop_deg,
            "base_deg": str(tuple(base)),
            "output": output,
            "dt": dt,
            "settle": settle,
            "rtol": rtol,
            "atol": atol,
            "torques": "rigid computed torque of a quintic slew, zero-order hold at the sample midpoints",
        },
    )
    return SlewValidity(
        joint=joint, start_deg=start_deg, stop_deg=stop_deg, base_deg=tuple(base), output=output, dataset=dataset
    )


def _slew_arguments(joint, start_deg, stop_deg, base_deg, durations, settle, dt, box_deg):
    """The checked arguments of :func:`slew_validity`; the slew's start and stop angles (3,) [rad]."""
    names = ("theta1", "theta2", "theta3")
    if joint not in names:
        raise FlexredValueError(f"joint={joint!r} is not allowed; use one of {names}")
    start_deg, stop_deg = finite_angle(start_deg, "start_deg", "deg"), finite_angle(stop_deg, "stop_deg", "deg")
    dt = _finite_real(dt, "dt")
    if dt <= 0:
        raise FlexredValueError(f"dt={dt!r} is not allowed; a sample time > 0 is required")
    settle = _finite_real(settle, "settle")
    if settle < 0:
        raise FlexredValueError(f"settle={settle!r} is not allowed; a time >= 0 is required")
    base = finite_angles(base_deg, "base_deg", "deg").reshape(-1).tolist()
    if len(base) != 3:
        raise FlexredValueError(f"base_deg={base_deg!r} must have 3 entries (θ1, θ2, θ3 [deg])")
    durations = [_finite_real(d, "durations[]") for d in durations]
    if not durations or min(durations) <= 0:
        raise FlexredValueError(f"durations={durations!r}: at least one slew time, all > 0, is required")
    j = names.index(joint)
    base[j] = start_deg
    box = dict(DEFAULT_BOX_DEG if box_deg is None else box_deg)
    _check_box(dict(zip(names, base)), box)
    _check_box({joint: stop_deg}, box)
    start = np.radians(base)
    stop = start.copy()
    stop[j] = math.radians(stop_deg)
    return start_deg, stop_deg, dt, settle, base, durations, j, start, stop


def _slew_responses(plant, coupled, norm, scales, B, io, output, T, dt, settle, start, stop, extra_models, rtol, atol):
    """The sample times and the compared output of the plant and of every linear model for the slew of duration ``T``."""
    steps = max(50, int(math.ceil(T / dt)))
    t_slew = np.linspace(0.0, T, steps + 1)
    extra_steps = int(math.ceil(settle / dt))
    t = np.r_[t_slew, T + dt * np.arange(1, extra_steps + 1)] if extra_steps else t_slew
    t_mid = 0.5 * (t[1:] + t[:-1])
    U = rigid_slew_torques(plant, t_mid, start, stop, T)
    ds = plant.simulate(t, U, start, rtol=rtol, atol=atol)
    y_nl = ds[output].values
    th_mid = rigid_trajectory(t_mid, start, stop, T)[0]
    M0, K0 = coupled.M_K(start, norm)
    Ms, Ks = coupled.M_K_batch(th_mid, norm)
    responses = {"nonlinear": y_nl}
    mscale, kscale = scales
    n = plant.n
    X = _simulate_scheduled(lambda k: (mscale * M0, kscale * K0, B), t, U, n, frozen=True)
    responses["frozen"] = X[:, io]
    X = _simulate_scheduled(lambda k: (mscale * Ms[k], kscale * Ks[k], B), t, U, n, frozen=False)
    responses["local"] = X[:, io]
    for name, f in (extra_models or {}).items():
        mats = [f(th) for th in th_mid]
        r = mats[0][0].shape[0]
        Xe = _simulate_scheduled(lambda k: mats[k][:3], t, U, r, frozen=False)
        rows = np.array([np.asarray(mats[0][3])] + [np.asarray(mk[3]) for mk in mats])  # c at each sample
        responses[name] = np.einsum("kr,kr->k", Xe[:, :r], rows)
    return t, responses


def scheduled_from_parametric(rom, plant, output: str = "vbar_y3") -> Callable:
    """A parametric reduced model (:class:`flexred.reduction.parametric.ParametricROM`) as an
    ``extra_models`` entry of :func:`slew_validity`.

    Its matrices are normalized (eqs. 11-12); they are scaled to the plant's units (``M`` by
    ``m3 ℓ3²``, ``K`` by ``Kb3 ℓ3²``; ``B`` is unchanged) and its inputs ``taubar<j>`` are mapped
    to the plant's ``tau<j>`` (zero columns for the plant's other inputs). Outside its box it
    raises (``rom.matrices``).

    Parameters
    ----------
    rom : ParametricROM
        Anything with ``matrices(theta) -> (M, K, B, C)`` batched, ``inputs``, ``outputs`` and
        ``box.names``.
    plant : NonlinearPlant
        The plant the torques belong to (for the parameters and input names).
    output : str
        One of ``rom.outputs``.

    Returns
    -------
    callable
        ``f(theta (3,) [rad]) -> (M, K, B, c)``.

    Raises
    ------
    FlexredValueError
        ``output`` is not an output of ``rom`` or an input of ``rom`` is not one of the plant's.
    """
    if output not in tuple(rom.outputs):
        raise FlexredValueError(f"output={output!r} is not an output of the parametric model {tuple(rom.outputs)}")
    p = dict(zip(plant.parameter_names, plant.parameters))
    mscale, kscale = p["m3"] * p["l3"] ** 2, p["Kb3"] * p["l3"] ** 2
    cols = []
    for name in rom.inputs:
        physical = name.replace("taubar", "tau")
        if physical not in plant.inputs:
            raise FlexredValueError(
                f"input {name!r} of the parametric model is not an input of the plant {plant.inputs}"
            )
        cols.append(plant.inputs.index(physical))
    angle_index = [("theta1", "theta2", "theta3").index(n) for n in rom.box.names]
    io = tuple(rom.outputs).index(output)

    def matrices(theta):
        mats = rom.matrices(np.asarray(theta, dtype=float)[angle_index][None, :])
        r = mats.M.shape[1]
        B = np.zeros((r, len(plant.inputs)))
        B[:, cols] = mats.B[0]
        return mscale * mats.M[0], kscale * mats.K[0], B, mats.C[0][io]

    return matrices


def plot_slew_validity(validity: SlewValidity, path=None, *, example: int | None = None):
    """Figure: error against peak joint rate (left) and the responses of one slew (right).

    Parameters
    ----------
    validity : SlewValidity
    path : path-like, optional
        Where to write the PNG.
    example : int, optional
        Index of the slew whose responses are shown (default: the fastest).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    ds = validity.dataset
    k = int(np.argmax(ds.peak_rate.values)) if example is None else int(example)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for jm, name in enumerate(ds.model.values):
        ax1.loglog(ds.peak_rate.values, ds.error.values[:, jm], "o-", label=str(name))
    ax1.set_xlabel(f"peak rate of {validity.joint} [rad / time unit]")
    ax1.set_ylabel(f"max |Δ {validity.output}| / max |{validity.output}|")
    ax1.set_title(
        f"{validity.joint}: {validity.start_deg:g}° → {validity.stop_deg:g}°, "
        f"base {tuple(round(b) for b in validity.base_deg)}°"
    )
    from matplotlib.ticker import NullFormatter

    ax1.xaxis.set_minor_formatter(NullFormatter())
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend()
    t = ds[f"time_{k}"].values
    for jm, name in enumerate(ds.model_all.values):
        ax2.plot(t, ds[f"response_{k}"].values[jm], "-" if jm == 0 else "--", label=str(name), lw=1.2)
    ax2.axvline(float(ds.duration.values[k]), color="0.5", lw=0.8)
    ax2.set_xlabel("time [normalized: ω t]")
    ax2.set_ylabel(f"{validity.output} [ℓ3]")
    ax2.set_title(f"slew time {float(ds.duration.values[k]):g} (end of slew: grey line)")
    ax2.grid(True, alpha=0.3)
    ax2.legend()
    if path is not None:
        from flexred.output import save_figure

        save_figure(fig, path, dpi=120)
    return fig
