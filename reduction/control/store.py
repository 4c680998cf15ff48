"""The controllers of a closed-loop grid as NetCDF, self-contained: anyone can close them again.

Layout (xarray): dimension ``configuration`` (with one coordinate per angle of the model,
``theta1``, ``theta2``, ``theta3`` for the built-in ones, named in the attribute ``angles`` [deg]); controller ``controller_A (configuration, xk, xk_)``, ``controller_B (configuration, xk,
sensor)``, ``controller_C (configuration, torque, xk)``, ``controller_D (configuration, torque,
sensor)``; the design model ``reduced_A/B/C/D`` over ``xr``, ``torque``, ``output``; coordinates
``sensor`` (measured signal names), ``torque`` (input names), ``output`` (design-model outputs).
Attributes: ``dt`` (sample time [s]; 0 = continuous, ``x' = A x + B y``; else ``x[t+1] = A x[t] + B y[t]``,
``u = C x + D y``, the plant sampled with a zero-order hold), ``design``, ``method``, ``order``,
``shift``, ``model``, ``weights`` (JSON), ``cost_definition``, and ``servo_kp``, ``servo_kd`` (the
inner joint loop ``u = v - kp B_s^T q - kd B_s^T q'`` closed on the full model first; 0, 0 = none;
``servo_joints``: the servoed joints when not all inputs are; ``servo_rate_noise``: the intensity of
the noise on the servo's rate measurement that the cost assumes).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flexred.models.errors import FlexredValueError
from flexred.reduction.control.closedloop import __doc__ as _COST_DOC
from flexred.reduction.control.design import Controller, LQGWeights

__all__ = ["controllers_dataset", "write_controllers", "read_controllers"]


def controllers_dataset(grid):
    """The :class:`GridResult` ``grid``'s controllers and design models as an ``xarray.Dataset``."""
    import xarray as xr

    cfgs = grid.configurations
    first = cfgs[0].controller
    stack = lambda f: np.stack([f(c) for c in cfgs])  # noqa: E731
    angles = grid.angles_deg
    ds = xr.Dataset(
        {
            "controller_A": (("configuration", "xk", "xk_"), stack(lambda c: c.controller.A)),
            "controller_B": (("configuration", "xk", "sensor"), stack(lambda c: c.controller.B)),
            "controller_C": (("configuration", "torque", "xk"), stack(lambda c: c.controller.C)),
            "controller_D": (("configuration", "torque", "sensor"), stack(lambda c: c.controller.D)),
            "reduced_A": (("configuration", "xr", "xr_"), stack(lambda c: np.asarray(c.reduced.A))),
            "reduced_B": (("configuration", "xr", "torque"), stack(lambda c: np.asarray(c.reduced.B))),
            "reduced_C": (("configuration", "output", "xr"), stack(lambda c: np.asarray(c.reduced.C))),
            "reduced_D": (("configuration", "output", "torque"), stack(lambda c: np.asarray(c.reduced.D))),
            "stable": (("configuration",), np.array([c.loop.stable for c in cfgs])),
            "max_real_part": (("configuration",), np.array([c.loop.max_real_part for c in cfgs])),
            "cost": (("configuration",), np.array([c.loop.cost for c in cfgs])),
            "cost_full_design": (("configuration",), np.array([c.full_loop.cost for c in cfgs])),
        },
        coords={
            **{name: (("configuration",), angles[:, i]) for i, name in enumerate(grid.angle_names)},
            "sensor": list(first.inputs),
            "torque": list(first.outputs),
            "output": [str(s) for s in cfgs[0].reduced.output_labels],
        },
        attrs={
            "dt": 0.0 if grid.dt is None else float(grid.dt),
            "design": grid.design,
            "method": grid.method,
            "order": int(grid.order),
            "shift": float(grid.shift),
            "model": grid.model,
            "weights": json.dumps(grid.weights.as_dict()),
            "margin": grid.margin,
            "servo_kp": float(grid.servo.kp) if grid.servo else 0.0,
            "servo_kd": float(grid.servo.kd) if grid.servo else 0.0,
            "servo": "none"
            if grid.servo is None
            else (
                "the controllers command v; the plant they were closed around is the full model with the "
                "collocated joint servo u = v - servo_kp B_s^T q - servo_kd B_s^T q' closed first (B_s: the "
                "columns of B of the inputs that move servo_joints; all of them when that attribute is absent)"
            ),
            "cost_definition": _COST_DOC.strip(),
        },
    )
    if grid.dt is not None:
        ds["spectral_radius"] = (("configuration",), np.array([c.loop.spectral_radius for c in cfgs]))
    if grid.servo is not None:
        ds.attrs["servo_rate_noise"] = grid.servo.noise_intensity(grid.weights)
        if grid.servo.joints is not None:
            ds.attrs["servo_joints"] = ",".join(grid.servo.joints)
    ds.attrs["angles"] = ",".join(grid.angle_names)
    for name in grid.angle_names:
        ds[name].attrs["units"] = "deg"
    if getattr(grid, "equilibrium", None) is not None:  # issue 18: a gravity-loaded arm's equilibria
        from flexred.reduction.control.gravity_loop import add_equilibrium_variables

        add_equilibrium_variables(ds, grid.equilibrium)
    return ds


def write_controllers(
    grid, path, *, overwrite: bool = False, written_by: str | None = None, record: bool = False, amend=None
) -> Path:
    """Write :func:`controllers_dataset` to ``path`` (refuses to replace a file unless ``overwrite``).

    ``written_by`` is stored as the attribute of that name; ``record`` notes the file in the directory's
    record of what flexred wrote (:func:`flexred.output.write_netcdf_atomically`); ``amend(dataset)``,
    if given, adds variables and attributes (``flexred closedloop``: the certificates) before the write.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FlexredValueError(f"{path} exists; refusing to overwrite a file this run did not write")
    ds = controllers_dataset(grid)
    if written_by is not None:
        ds.attrs["written_by"] = written_by
    if amend is not None:
        amend(ds)
    ds["stable"] = ds["stable"].astype("i1")
    from flexred.output import write_netcdf_atomically

    return write_netcdf_atomically(path, ds, record=record)


def read_controllers(path) -> list[Controller]:
    """The controllers of a file written by :func:`write_controllers`, one per configuration."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        dt = float(ds.attrs["dt"])
        weights = LQGWeights(
            **{k: (tuple(v) if k == "sensors" else v) for k, v in json.loads(ds.attrs["weights"]).items()}
        )
        out = []
        for i in range(ds.sizes["configuration"]):
            out.append(
                Controller(
                    ds.controller_A.values[i],
                    ds.controller_B.values[i],
                    ds.controller_C.values[i],
                    ds.controller_D.values[i],
                    None if dt == 0 else dt,
                    tuple(str(s) for s in ds.sensor.values),
                    tuple(str(s) for s in ds.torque.values),
                    str(ds.attrs["design"]),
                    weights,
                )
            )
    return out
