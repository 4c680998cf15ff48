r"""Export a :class:`~flexred.reduction.parametric.rom.ParametricROM` as casadi Functions for MPC.

Written files (each a ``casadi.Function.save`` file that loads with casadi alone):

``rom_matrices.casadi``
    ``rom_matrices(theta[n_a]) -> (A[2r,2r], B[2r,m], C[p,2r], D[p,m])``, continuous time.
``rom_dynamics.casadi``
    ``rom_dynamics(x[2r], u[m], theta[n_a]) -> (xdot[2r], y[p])``.
``rom_discrete.casadi`` (with a sample time ``h``)
    ``rom_discrete(theta[n_a]) -> (Ad, Bd, C, D)``: zero-order hold of ``A(θ)``, ``B(θ)``.
``rom_projection.casadi``
    ``rom_projection(q[n], qdot[n]) -> x[2r]`` (``x = [Vᵀq; Vᵀq̇]``: a plant state onto the
    reduced one) and ``rom_lift.casadi``: ``rom_lift(x[2r]) -> (q[n], qdot[n])`` (``q = V ξ``).
    ``V`` is orthonormal and the projection Galerkin (test basis ``W = V``).
``rom_equilibrium.casadi``, ``rom_deviation.casadi`` (a gravity-loaded arm: the model is one of the
    deviations from the static equilibrium)
    ``rom_equilibrium(theta) -> (q_star[n], e_star[n_e], tau_star[m])``: the equilibrium's full
    coordinates, static deflections and holding torques (the input offset: ``u = τ*(θ) + δu``);
    ``rom_deviation(q[n], qdot[n], theta) -> x[2r]``: ``x = [Vᵀ(q − q*(θ)); Vᵀq̇]``, a plant state onto
    the reduced deviation state.

All are SX Functions in closed form: ``cos``/``sin`` of the angles, the coefficient functions
``f_k(θ)``, ``M_r(θ) = Σ f_k M_k`` (and ``K_r``, ``D_r``), and ``M_r⁻¹ [K_r, D_r, B_r]`` by casadi's
symbolic QR solve, so they expand to SX and generate C (acados style) without a lookup table.

Discretization: the exact ZOH ``exp(h [[A, B], [0, 0]])`` has no closed form in SX; it is
approximated by its Taylor polynomial of degree ``taylor_degree`` at ``h / 2^s`` followed by ``s``
squarings (scaling and squaring with a fixed ``s`` chosen so that ``‖h Z(θ)‖₁ / 2^s <= 1/2`` at
every grid point and at random points of the box, times a safety factor 1.5). The error
against ``scipy.linalg.expm`` is measured by :func:`discrete_error`.

A ``manifest.json`` records the sha256 of every file, the angle names, the box, the sample
time, the states, inputs and outputs with their units, the projection ``V`` with the full
model's coordinate names (which row is which coordinate), how the damping was made, the format
tag and a digest over itself (``manifest_sha256``);
:func:`load_export` checks all of it, and the manifest against ``coefficients.nc`` when it lists
that file. What this protects and what it does not: docs/lpv.md.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexred.output import sha256_file
from flexred.models.errors import FlexredValueError
from flexred.reduction.parametric.manifest import (
    COEFFICIENT_FILES,
    DIGEST_KEY,
    EXPORT_FORMAT,
    MANIFEST,
    check_listed_file,
    check_rom_against_manifest,
    manifest_digest,
    read_manifest,
)
from flexred.reduction.parametric.rom import ParametricROM

__all__ = [
    "EXPORT_FORMAT",
    "casadi_functions",
    "discrete_function",
    "export_casadi",
    "load_export",
    "discrete_error",
    "squarings_for",
    "Export",
]

_IO = {
    "rom_matrices": (["theta"], ["A", "B", "C", "D"]),
    "rom_dynamics": (["x", "u", "theta"], ["xdot", "y"]),
    "rom_discrete": (["theta"], ["Ad", "Bd", "C", "D"]),
    "rom_projection": (["q", "qdot"], ["x"]),
    "rom_lift": (["x"], ["q", "qdot"]),
    "rom_equilibrium": (["theta"], ["q_star", "e_star", "tau_star"]),
    "rom_deviation": (["q", "qdot", "theta"], ["x"]),
}


def _symbolic_matrices(rom: ParametricROM, theta):
    import casadi as ca

    f = rom.basis.casadi(theta)
    r, m, p = rom.r, rom.B.shape[1], rom.C.shape[1]

    def affine(X):
        # column-major flattening: casadi reshape is column-major
        stack = ca.DM(np.ascontiguousarray(X.transpose(0, 2, 1).reshape(X.shape[0], -1).T))
        return ca.reshape(ca.mtimes(stack, f), X.shape[1], X.shape[2])

    M, K, Dm = affine(rom.M), affine(rom.K), affine(rom.D)
    rhs = ca.horzcat(K, Dm, ca.DM(rom.B)) if rom.D.any() else ca.horzcat(K, ca.DM(rom.B))
    sol = ca.solve(M, rhs)
    MK = sol[:, :r]
    MD = sol[:, r : 2 * r] if rom.D.any() else ca.SX.zeros(r, r)
    MB = sol[:, -m:]
    A = ca.vertcat(ca.horzcat(ca.SX.zeros(r, r), ca.SX.eye(r)), ca.horzcat(-MK, -MD))
    B = ca.vertcat(ca.SX.zeros(r, m), MB)
    C = ca.horzcat(affine(rom.C), ca.SX.zeros(p, r))
    pv = rom.C_velocity.shape[1]
    if pv:  # velocity outputs act on ξ'
        C = ca.vertcat(C, ca.horzcat(ca.SX.zeros(pv, r), affine(rom.C_velocity)))
    return A, B, C, ca.SX.zeros(p + pv, m)


def casadi_functions(rom: ParametricROM) -> dict:
    """``{"rom_matrices": Function, "rom_dynamics": Function}`` (SX, closed form)."""
    import casadi as ca

    na = len(rom.angle_names)
    theta = ca.SX.sym("theta", na)
    A, B, C, D = _symbolic_matrices(rom, theta)
    x = ca.SX.sym("x", 2 * rom.r)
    u = ca.SX.sym("u", rom.B.shape[1])
    fm = ca.Function("rom_matrices", [theta], [A, B, C, D], *_IO["rom_matrices"])
    fd = ca.Function(
        "rom_dynamics",
        [x, u, theta],
        [ca.mtimes(A, x) + ca.mtimes(B, u), ca.mtimes(C, x) + ca.mtimes(D, u)],
        *_IO["rom_dynamics"],
    )
    return {"rom_matrices": fm, "rom_dynamics": fd}


def projection_functions(rom: ParametricROM) -> dict:
    """``{"rom_projection": (q, qdot) -> x, "rom_lift": x -> (q, qdot)}`` with the constant ``V``.

    ``x = [Vᵀ q; Vᵀ q̇]`` is the orthogonal projection of a full state (``V`` orthonormal), and
    ``q = V ξ``, ``q̇ = V ξ'`` the full coordinates of a reduced state; the rows of ``V`` are the
    full model's coordinates :attr:`ParametricROM.full_coordinates` (named in the manifest).
    """
    import casadi as ca

    n, r = rom.projection.shape
    V = ca.DM(rom.projection)
    q, qdot, x = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("x", 2 * r)
    fp = ca.Function(
        "rom_projection", [q, qdot], [ca.vertcat(ca.mtimes(V.T, q), ca.mtimes(V.T, qdot))], *_IO["rom_projection"]
    )
    fl = ca.Function("rom_lift", [x], [ca.mtimes(V, x[:r]), ca.mtimes(V, x[r:])], *_IO["rom_lift"])
    return {"rom_projection": fp, "rom_lift": fl}


def equilibrium_functions(rom: ParametricROM) -> dict:
    """``{"rom_equilibrium": theta -> (q*, e*, τ*), "rom_deviation": (q, qdot, theta) -> x}`` (empty without gravity).

    ``q*(θ)`` [full coordinate units], ``e*(θ)`` [deflection units], ``τ*(θ)`` [input units] of
    :class:`~flexred.reduction.parametric.equilibrium.EquilibriumMap`; ``x = [Vᵀ(q − q*(θ)); Vᵀ q̇]``.
    """
    import casadi as ca

    eq = rom.equilibrium
    if eq is None:
        return {}
    n, r = rom.projection.shape
    theta = ca.SX.sym("theta", len(rom.angle_names))
    q, qdot = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    q_star, e_star, tau_star = eq.casadi(theta)
    V = ca.DM(rom.projection)
    fe = ca.Function("rom_equilibrium", [theta], [q_star, e_star, tau_star], *_IO["rom_equilibrium"])
    x = ca.vertcat(ca.mtimes(V.T, q - q_star), ca.mtimes(V.T, qdot))
    fd = ca.Function("rom_deviation", [q, qdot, theta], [x], *_IO["rom_deviation"])
    return {"rom_equilibrium": fe, "rom_deviation": fd}


def signal_description(rom: ParametricROM) -> dict:
    """What the manifest says about the signals and coordinates of ``rom`` (JSON-ready).

    ``states``, ``inputs``, ``outputs``: lists of ``{"name", "unit"}`` (``""``: unit not known;
    ``"mixed"``: a reduced coordinate combining full coordinates of different units), outputs
    with their ``kind`` (``"position"`` or ``"velocity"``); ``projection``: ``V`` as a list of
    rows, each row named by its full coordinate (``rows``) with that coordinate's unit, the
    columns by the reduced coordinates; ``time_unit``.
    """
    units = rom.signal_units()
    p = rom.C.shape[1]
    kinds = ["position"] * p + ["velocity"] * rom.C_velocity.shape[1]
    return {
        "time_unit": units["time"],
        "states": [{"name": n, "unit": u} for n, u in zip(rom.state_names(), units["states"])],
        "inputs": [{"name": n, "unit": u} for n, u in zip(rom.inputs, units["inputs"])],
        "outputs": [{"name": n, "unit": u, "kind": k} for n, u, k in zip(rom.outputs, units["outputs"], kinds)],
        "projection": {
            "description": "full coordinates q = V xi; xi = V^T q (V orthonormal, Galerkin: W = V)",
            "rows": [{"name": n, "unit": u} for n, u in zip(rom.full_coordinates, units["coordinates"])],
            "columns": list(rom.coordinates),
            "V": rom.projection.tolist(),
            "W": "V",
        },
    }


def squarings_for(rom: ParametricROM, sample_time: float, *, n_random: int = 256, seed: int = 0) -> int:
    """Number ``s`` of squarings with ``1.5 max ‖h [[A, B], [0, 0]]‖₁ / 2^s <= 1/2`` over the box."""
    theta = np.vstack([rom.box.grid(), rom.box.random(n_random, seed)])
    A, B, _, _ = rom.state_matrices(theta)
    Z = np.concatenate([A, B], axis=2)
    norm = 1.5 * sample_time * np.abs(Z).sum(axis=1).max()
    return max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0


def discrete_function(rom: ParametricROM, sample_time: float, *, taylor_degree: int = 10, squarings: int | None = None):
    """``rom_discrete(theta) -> (Ad, Bd, C, D)`` (see module docstring); returns ``(Function, s)``."""
    import casadi as ca

    if not (np.isfinite(sample_time) and sample_time > 0):
        raise FlexredValueError(f"sample_time = {sample_time!r}; a positive finite time is required")
    if squarings is None:
        squarings = squarings_for(rom, sample_time)
    na, n, m = len(rom.angle_names), rom.order, rom.B.shape[1]
    theta = ca.SX.sym("theta", na)
    A, B, C, D = _symbolic_matrices(rom, theta)
    Z = ca.vertcat(ca.horzcat(A, B), ca.SX.zeros(m, n + m)) * (sample_time / 2.0**squarings)
    E = ca.SX.eye(n + m)
    term = ca.SX.eye(n + m)
    for i in range(1, taylor_degree + 1):
        term = ca.mtimes(term, Z) / i
        E = E + term
    for _ in range(squarings):
        E = ca.mtimes(E, E)
    f = ca.Function("rom_discrete", [theta], [E[:n, :n], E[:n, n:], C, D], *_IO["rom_discrete"])
    return f, squarings


def discrete_error(rom: ParametricROM, function, sample_time: float, theta: np.ndarray) -> float:
    """Largest ``‖[Ad, Bd] - expm-ZOH‖_max / ‖expm-ZOH‖_max`` at configurations ``theta``."""
    import scipy.linalg as sla

    A, B, _, _ = rom.state_matrices(theta)
    n, m = A.shape[1], B.shape[2]
    worst = 0.0
    for i, t in enumerate(theta):
        Z = np.zeros((n + m, n + m))
        Z[:n, :n], Z[:n, n:] = A[i], B[i]
        E = sla.expm(Z * sample_time)
        Ad, Bd = (np.array(x) for x in function(t)[:2])
        exact = E[:n, :]
        worst = max(worst, float(np.abs(np.hstack([Ad, Bd]) - exact).max() / np.abs(exact).max()))
    return worst


@dataclass(frozen=True)
class Export:
    """Paths written by :func:`export_casadi` and the discretization used."""

    directory: Path
    files: dict
    manifest: Path
    sample_time: float | None
    squarings: int | None
    taylor_degree: int | None


def export_casadi(
    rom: ParametricROM,
    directory,
    *,
    sample_time: float | None = None,
    taylor_degree: int = 10,
    overwrite_ok=lambda path: True,
    record: bool = False,
    coefficients: bool = True,
) -> Export:
    """Write the casadi Functions (and ``manifest.json``, last) into ``directory``.

    Every file is written atomically (:mod:`flexred.output`): an interrupt leaves each file either
    complete or absent. An existing ``manifest.json`` is removed before the first new file is
    written, and the new one is written after all of them, so a directory never holds a manifest
    that does not describe its files.

    Parameters
    ----------
    rom : ParametricROM
    directory : path-like
        Created if missing.
    sample_time : float, optional
        Also write ``rom_discrete.casadi`` for this sample time (time unit of the model).
    taylor_degree : int
        Degree of the Taylor polynomial of the discretization.
    overwrite_ok : callable
        ``overwrite_ok(path) -> bool`` for an existing file; False raises (the CLI uses it to
        refuse overwriting files it did not write).
    record : bool
        Record every file as written by flexred (``.flexred-written.json``) as soon as it is in place.
    coefficients : bool
        Write ``coefficients.nc`` (:meth:`ParametricROM.save`) and ``coefficients.mat``
        (:meth:`ParametricROM.save_mat`), listed in the manifest (default True).
    """
    from flexred.output import atomic_write_text, forget_written, save_casadi

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    funcs = casadi_functions(rom)
    squarings = None
    if sample_time is not None:
        funcs["rom_discrete"], squarings = discrete_function(rom, sample_time, taylor_degree=taylor_degree)
    funcs.update(projection_functions(rom))
    funcs.update(equilibrium_functions(rom))
    targets = [directory / f"{name}.casadi" for name in funcs] + [directory / MANIFEST]
    if coefficients:
        targets += [directory / name for name in COEFFICIENT_FILES]
    for path in targets:
        if path.exists() and not overwrite_ok(path):
            raise FlexredValueError(f"{path} exists and was not written by flexred lpv; refusing to overwrite it")
    mpath = directory / MANIFEST
    if mpath.exists():  # the old export is being replaced: no manifest until the new one is complete
        mpath.unlink()
        if record:
            forget_written(mpath)
    written = []
    if coefficients:
        written.append(rom.save(directory / COEFFICIENT_FILES[0], record=record))
        written.append(rom.save_mat(directory / COEFFICIENT_FILES[1], record=record))
    files = {}
    for name, f in funcs.items():
        files[name] = save_casadi(f, directory / f"{name}.casadi", record=record)
        written.append(files[name])
    manifest = {
        "format": EXPORT_FORMAT,
        "angle_names": list(rom.angle_names),
        "box": rom.box.to_dict(),
        "order": rom.order,
        "states": rom.state_names(),
        "inputs": list(rom.inputs),
        "outputs": list(rom.outputs),
        "sample_time": sample_time,
        "taylor_degree": taylor_degree if sample_time is not None else None,
        "squarings": squarings,
        "rom_checksum": rom.checksum(),
        "model": rom.model,
        "damping": json.loads(rom.info).get("damping"),
        "signals": signal_description(rom),
        **(
            {}
            if rom.equilibrium is None
            else {"linearized_about": rom.equilibrium.description(), "equilibrium": rom.equilibrium.as_json()}
        ),
        "sha256": {p.name: sha256_file(p) for p in written},
    }
    manifest[DIGEST_KEY] = manifest_digest(manifest)
    atomic_write_text(mpath, json.dumps(manifest, indent=2) + "\n", record=record)
    return Export(
        directory=directory,
        files=files,
        manifest=mpath,
        sample_time=sample_time,
        squarings=squarings,
        taylor_degree=taylor_degree if sample_time is not None else None,
    )


def load_export(path):
    """Load one exported ``.casadi`` file, checked against the ``manifest.json`` beside it.

    The manifest is checked against its own digest; when it lists ``coefficients.nc`` (as
    ``flexred lpv`` writes it), that file is loaded and the manifest's ``rom_checksum``, box,
    order and angles are checked against it.

    Raises
    ------
    FlexredValueError
        Missing file or manifest, a manifest changed since it was written, a file whose sha256
        differs from the manifest (damaged), a manifest that does not describe the coefficients
        beside it, a file casadi cannot load, or one that is not a flexred export (foreign:
        unknown name, other inputs/outputs).
    """
    import casadi as ca

    path = Path(path)
    if not path.is_file():
        raise FlexredValueError(f"path = {str(path)!r} does not exist")
    what = f"path = {str(path)!r}"
    manifest = read_manifest(path.parent, what)
    check_listed_file(path, manifest, what)
    if COEFFICIENT_FILES[0] in manifest["sha256"]:
        coefficients = path.parent / COEFFICIENT_FILES[0]
        if not coefficients.is_file():
            raise FlexredValueError(f"{what}: coefficients.nc, listed in manifest.json, is missing")
        check_rom_against_manifest(ParametricROM.load(coefficients), manifest, what)
    try:
        f = ca.Function.load(str(path))
    except RuntimeError as exc:
        raise FlexredValueError(f"path = {str(path)!r} is not a loadable casadi Function: {exc}") from exc
    expected = _IO.get(f.name())
    if (
        expected is None
        or [f.name_in(i) for i in range(f.n_in())] != expected[0]
        or [f.name_out(i) for i in range(f.n_out())] != expected[1]
    ):
        raise FlexredValueError(f"path = {str(path)!r} holds casadi Function {f.name()!r}, not a flexred lpv export")
    return f
