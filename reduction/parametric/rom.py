r"""The parametric reduced model: ``M_r(θ) ξ'' + D_r(θ) ξ' + K_r(θ) ξ = B_r u``, ``y = C_r ξ``.

Every matrix is an exact affine combination ``X_r(θ) = Σ_k f_k(θ) X_{r,k}`` of constant
reduced coefficient matrices ``X_{r,k} = Vᵀ X_k V`` with the closed-form coefficient functions
``f_k`` of :class:`flexred.codegen.affine.TrigBasis` (one global basis ``V``, so one set of
coordinates ``ξ`` for the whole box). Since ``Σ_k f_k(θ) X_k`` *is* the full ``M(θ)`` (or
``K(θ)``), ``M_r(θ) = Vᵀ M(θ) V`` is positive definite and ``K_r(θ) = Vᵀ K(θ) V`` positive
semidefinite wherever the full model's are: every pole of the reduced model lies on the
imaginary axis (undamped) or in the closed left half plane (damped).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexred.codegen.affine import TrigBasis
from flexred.models.errors import DimensionError, FlexredValueError
from flexred.reduction.parametric.box import AngleBox
from flexred.reduction.parametric.equilibrium import EquilibriumMap
from flexred.arrays import read_only_copy

__all__ = ["ReducedMatrices", "ParametricROM", "FORMAT", "state_matrices_batch"]

#: Format tag of the coefficient files written by :meth:`ParametricROM.save`.
FORMAT = "flexred.ParametricROM/3"  # /3: full coordinate names, units, velocity outputs
#: The format of a model of deviations from a static equilibrium under gravity (the equilibrium arrays added).
FORMAT_EQUILIBRIUM = "flexred.ParametricROM/4"
_READABLE = (FORMAT, FORMAT_EQUILIBRIUM)
_ARRAYS = ("M", "K", "D", "B", "C", "projection")
_BASIS = ("cos_powers", "sin_powers", "denominator", "den_coef", "den_cos_powers", "den_sin_powers")


@dataclass(frozen=True, eq=False)
class ReducedMatrices:
    """The reduced matrices at N configurations.

    Attributes
    ----------
    theta : ndarray, shape (N, n_a)
        The configurations [rad].
    M, K, D : ndarray, shape (N, r, r)
        Reduced mass (positive definite), stiffness (positive semidefinite, rows and columns of
        the rigid coordinates exactly 0) and damping.
    B : ndarray, shape (N, r, m)
    C : ndarray, shape (N, p, r)
        Position outputs.
    C_velocity : ndarray, shape (N, p_v, r)
        Velocity outputs (``p_v = 0``: none).
    """

    theta: np.ndarray
    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.C_velocity is None:
            object.__setattr__(self, "C_velocity", np.zeros((self.C.shape[0], 0, self.C.shape[2])))
        for name in ("theta", "M", "K", "D", "B", "C", "C_velocity"):
            arr = np.asarray(getattr(self, name), dtype=float).view()  # fresh results: no copy
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)


def state_matrices_batch(M, K, D, B, C, C_velocity=None):
    """First-order ``(A (N,2r,2r), B (N,2r,m), C (N,p+p_v,2r), D (N,p+p_v,m))`` with ``x = [ξ; ξ']``.

    ``C`` (N, p, r) are the position outputs, ``C_velocity`` (N, p_v, r), optional, the velocity
    outputs (rows below the position rows, acting on ``ξ'``).
    """
    N, r, _ = M.shape
    m, p = B.shape[2], C.shape[1]
    pv = 0 if C_velocity is None else C_velocity.shape[1]
    damped = D is not None and bool(np.any(D))
    rhs = np.concatenate([K, D, B] if damped else [K, B], axis=2)
    sol = np.linalg.solve(M, rhs)  # batched LAPACK gesv; M_r is SPD, so LU without trouble
    A = np.zeros((N, 2 * r, 2 * r))
    A[:, :r, r:] = np.eye(r)
    A[:, r:, :r] = -sol[:, :, :r]
    if damped:
        A[:, r:, r:] = -sol[:, :, r : 2 * r]
    Bs = np.zeros((N, 2 * r, m))
    Bs[:, r:] = sol[:, :, -m:]
    Cs = np.zeros((N, p + pv, 2 * r))
    Cs[:, :p, :r] = C
    if pv:
        Cs[:, p:, r:] = C_velocity
    return A, Bs, Cs, np.zeros((N, p + pv, m))


@dataclass(frozen=True, eq=False)
class ParametricROM:
    r"""A reduced model valid on a box of joint angles, in one set of coordinates.

    Attributes
    ----------
    basis : TrigBasis
        The coefficient functions ``f_k(θ)`` (``n_f``) of the angles ``box.names``.
    M, K, D : ndarray, shape (n_f, r, r)
        Reduced coefficient matrices ``Vᵀ X_k V``.
    B : ndarray, shape (r, m)
        ``Vᵀ B`` (constant).
    C : ndarray, shape (n_f, p, r)
        ``C_k V`` (position output matrix ``C_r(θ) = Σ f_k(θ) C_k V``).
    projection : ndarray, shape (n, r)
        The global basis ``V`` (full coordinates ``q ≈ V ξ``); its first ``n_rigid`` columns span
        the null space of ``K(θ)`` at every θ of the box.
    box : AngleBox
        Where the model was built and validated.
    n_rigid : int
        Rigid coordinates (the first ``n_rigid`` of ``ξ``).
    coordinates, inputs, outputs : tuple of str
    shift : float
        Shift ``a`` of the local balanced bases and of the error measure.
    method : str
        How the coordinates were made consistent (``"global"``).
    model : str
        Description of the full model (name, fixed angles, parameters).
    info : str
        JSON text with build details (samples, errors, times).
    C_velocity : ndarray, shape (n_f, p_v, r)
        ``C_{v,k} V`` of the velocity outputs (``p_v = 0``: none); ``outputs`` names the ``p``
        position outputs, then the ``p_v`` velocity outputs.
    full_coordinates : tuple of str
        Names of the full model's coordinates, the rows of ``projection`` (default ``q1..qn``).
    units : mapping or None
        ``{"time", "coordinates" (of the full model), "inputs", "outputs"}``, one unit per name
        (None: not known).
    equilibrium : EquilibriumMap or None
        A gravity-loaded arm's static equilibrium ``e*(θ)``, ``τ*(θ)``, ``q*(θ)``: the model is one of the
        deviations ``δq = q − q*(θ)``, ``δu = u − τ*(θ)`` (:mod:`flexred.reduction.parametric.gravity`).

    Notes
    -----
    The state-space form has state ``x = [ξ; ξ']`` and
    ``A(θ) = [[0, I], [-M_r⁻¹K_r, -M_r⁻¹D_r]]``, ``B(θ) = [0; M_r⁻¹B_r]``,
    ``C = [[C_r, 0], [0, C_{v,r}]]``, ``D = 0`` (no feedthrough). The full coordinates are
    ``q ≈ V ξ`` and, ``V`` being orthonormal, ``ξ = Vᵀ q`` maps a plant state onto the reduced one.
    """

    basis: TrigBasis
    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C: np.ndarray
    projection: np.ndarray
    box: AngleBox
    n_rigid: int
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    shift: float
    method: str = "global"
    model: str = ""
    info: str = field(default="{}")
    C_velocity: np.ndarray | None = None
    full_coordinates: tuple[str, ...] = ()
    units: dict | None = None
    equilibrium: EquilibriumMap | None = None

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, read_only_copy(getattr(self, name)))
        nf, r = self.basis.size, self.B.shape[0]
        Cv = np.zeros((nf, 0, r)) if self.C_velocity is None else np.asarray(self.C_velocity, dtype=float)
        if Cv.ndim != 3 or Cv.shape[0] != nf or Cv.shape[2] != r:
            raise DimensionError(f"ParametricROM: C_velocity has shape {Cv.shape}, expected ({nf}, p_v, {r})")
        object.__setattr__(self, "C_velocity", read_only_copy(Cv))
        n_full = self.projection.shape[0]
        full = tuple(str(x) for x in self.full_coordinates) or tuple(f"q{i + 1}" for i in range(n_full))
        if len(full) != n_full:
            raise DimensionError(f"ParametricROM: {len(full)} full_coordinates for a projection of {n_full} rows")
        object.__setattr__(self, "full_coordinates", full)
        if self.units is not None:
            object.__setattr__(self, "units", json.loads(json.dumps(dict(self.units))))
        for name in ("M", "K", "D"):
            if getattr(self, name).shape != (nf, r, r):
                raise DimensionError(
                    f"ParametricROM: {name} has shape {getattr(self, name).shape}, expected ({nf}, {r}, {r})"
                )
        if self.C.ndim != 3 or self.C.shape[0] != nf or self.C.shape[2] != r or self.projection.shape[1] != r:
            raise DimensionError(
                f"ParametricROM: C {self.C.shape} / projection {self.projection.shape} do not have {r} columns"
            )
        if tuple(self.basis.angle_names) != tuple(self.box.names):
            raise FlexredValueError(
                f"ParametricROM: basis angles {self.basis.angle_names} differ from box {self.box.names}"
            )
        for name in ("coordinates", "inputs", "outputs"):
            object.__setattr__(self, name, tuple(str(x) for x in getattr(self, name)))
        eq = self.equilibrium
        if eq is not None and (tuple(eq.angle_names) != tuple(self.box.names) or eq.offset.shape[0] != n_full):
            raise DimensionError(
                f"ParametricROM: the equilibrium is over the angles {eq.angle_names} and {eq.offset.shape[0]} "
                f"coordinates; the model over {self.box.names} and {n_full}"
            )
        if len(self.outputs) != self.C.shape[1] + Cv.shape[1]:
            raise DimensionError(
                f"ParametricROM: {len(self.outputs)} output names for {self.C.shape[1]} position and "
                f"{Cv.shape[1]} velocity outputs"
            )

    # --- sizes ---------------------------------------------------------------------------------
    @property
    def r(self) -> int:
        """Number of reduced coordinates (the first-order order is ``2 r``)."""
        return self.B.shape[0]

    @property
    def order(self) -> int:
        """First-order state count ``2 r``."""
        return 2 * self.r

    @property
    def angle_names(self) -> tuple[str, ...]:
        return self.box.names

    # --- evaluation ----------------------------------------------------------------------------
    def matrices(self, theta, *, extrapolate: bool = False) -> ReducedMatrices:
        """The reduced matrices at configurations ``theta``.

        Parameters
        ----------
        theta : array_like, shape (N, n_a) or (n_a,)
            Angles [rad] in the order of :attr:`angle_names`.
        extrapolate : bool, optional
            Outside the box: False (default) raises, True evaluates with an
            :class:`~flexred.reduction.parametric.box.ExtrapolationWarning`.

        Returns
        -------
        ReducedMatrices
            Batched over the N configurations.

        Raises
        ------
        DimensionError, NonFiniteError, FlexredTypeError
            Bad ``theta``.
        FlexredValueError
            ``theta`` outside the box and ``extrapolate`` is False.
        """
        theta = self.basis.check_theta(theta)
        self.box.check(theta, extrapolate)
        f = self.basis(theta)
        N, nf = theta.shape[0], self.basis.size
        r = self.r
        affine = lambda X: (f @ X.reshape(X.shape[0], -1)).reshape(N, r, r)  # noqa: E731
        return ReducedMatrices(
            theta=theta, M=affine(self.M), K=affine(self.K), D=affine(self.D),
            B=np.broadcast_to(self.B, (N,) + self.B.shape),
            C=(f @ self.C.reshape(self.C.shape[0], -1)).reshape(N, *self.C.shape[1:]),
            C_velocity=(f @ self.C_velocity.reshape(nf, -1)).reshape(N, *self.C_velocity.shape[1:]),
        )  # fmt: skip

    def state_matrices(self, theta, *, extrapolate: bool = False):
        """First-order ``(A, B, C, D)``, shapes (N, 2r, 2r), (N, 2r, m), (N, p + p_v, 2r), (N, p + p_v, m)."""
        mats = self.matrices(theta, extrapolate=extrapolate)
        return state_matrices_batch(
            mats.M,
            mats.K,
            mats.D if self.D.any() else None,
            mats.B,
            mats.C,
            mats.C_velocity if mats.C_velocity.shape[1] else None,
        )

    def state_names(self) -> list[str]:
        return list(self.coordinates) + [f"d{c}/dt" for c in self.coordinates]

    def signal_units(self) -> dict:
        """Units of the states, inputs and outputs (``""``: not known).

        A reduced coordinate ``ξ_j = V[:, j]ᵀ q`` has the unit of the full coordinates it combines
        (the rows where ``V[:, j]`` is nonzero) when they all have the same unit, else
        ``"mixed"`` (see :attr:`projection` and :attr:`full_coordinates`); its rate that unit per
        time unit.
        """
        if self.units is None:
            return {
                "time": "",
                "states": [""] * self.order,
                "inputs": [""] * len(self.inputs),
                "outputs": [""] * len(self.outputs),
                "coordinates": [""] * len(self.full_coordinates),
            }
        full = list(self.units.get("coordinates", [""] * len(self.full_coordinates)))
        time = str(self.units.get("time", ""))
        scale = np.abs(self.projection).max(initial=0.0)
        xi = []
        for j in range(self.r):
            used = {full[i] for i in np.flatnonzero(np.abs(self.projection[:, j]) > 1e-12 * scale)}
            xi.append(used.pop() if len(used) == 1 else ("mixed" if used else ""))
        rates = [f"{u}/{time}" if u and u != "mixed" and time else ("mixed" if u == "mixed" else "") for u in xi]
        return {
            "time": time,
            "states": xi + rates,
            "inputs": list(self.units.get("inputs", [""] * len(self.inputs))),
            "outputs": list(self.units.get("outputs", [""] * len(self.outputs))),
            "coordinates": full,
        }

    def statespace(self, theta, *, extrapolate: bool = False):
        """The reduced model at one configuration as a named ``control.StateSpace``.

        Parameters
        ----------
        theta : array_like, shape (n_a,)
            Angles [rad].
        extrapolate : bool, optional
            As in :meth:`matrices`.
        """
        import control

        theta = np.asarray(theta, dtype=float)
        if theta.shape != (len(self.angle_names),):
            raise DimensionError(
                f"theta has shape {theta.shape}; statespace takes one configuration "
                f"({len(self.angle_names)},) of {list(self.angle_names)} [rad]"
            )
        A, B, C, D = (x[0] for x in self.state_matrices(theta[None], extrapolate=extrapolate))
        return control.ss(A, B, C, D, states=self.state_names(), inputs=list(self.inputs), outputs=list(self.outputs))

    # --- storage -------------------------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        out = {name: np.ascontiguousarray(getattr(self, name), dtype=float) for name in _ARRAYS}
        if self.C_velocity.shape[1]:  # (absent without velocity outputs: files as before)
            out["C_velocity"] = np.ascontiguousarray(self.C_velocity, dtype=float)
        for name, arr in self.basis.as_arrays().items():
            out["basis_" + name] = np.ascontiguousarray(arr)
        if self.equilibrium is not None:
            out.update(self.equilibrium.to_arrays())
        return out

    @property
    def format(self) -> str:
        """The file format tag (:data:`FORMAT`, or :data:`FORMAT_EQUILIBRIUM` with an equilibrium)."""
        return FORMAT if self.equilibrium is None else FORMAT_EQUILIBRIUM

    def _attrs(self) -> dict:
        return {
            "box": self.box.to_dict(),
            "n_rigid": self.n_rigid,
            "coordinates": list(self.coordinates),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "shift": self.shift,
            "method": self.method,
            "model": self.model,
            "info": self.info,
            "full_coordinates": list(self.full_coordinates),
            "units": self.units,
            "n_velocity_outputs": int(self.C_velocity.shape[1]),
            **({} if self.equilibrium is None else {"equilibrium": self.equilibrium.attrs()}),
        }

    def checksum(self) -> str:
        """sha256 of every array and attribute (detects damaged files)."""
        h = hashlib.sha256()
        for name, arr in sorted(self._arrays().items()):
            h.update(name.encode())
            h.update(str(arr.dtype.str).encode() + str(arr.shape).encode())
            h.update(np.ascontiguousarray(arr).tobytes())
        h.update(json.dumps(self._attrs(), sort_keys=True).encode())
        return h.hexdigest()

    def to_dataset(self):
        """The coefficients as an ``xarray.Dataset`` (what :meth:`save` writes)."""
        import xarray as xr

        dims = {
            "M": ("term", "xi_row", "xi_col"),
            "K": ("term", "xi_row", "xi_col"),
            "D": ("term", "xi_row", "xi_col"),
            "B": ("xi_row", "input"),
            "C": ("term", "position_output", "xi_col"),
            "C_velocity": ("term", "velocity_output", "xi_col"),
            "projection": ("q", "xi_col"),
            "basis_cos_powers": ("term", "angle"),
            "basis_sin_powers": ("term", "angle"),
            "basis_denominator": ("term",),
            "basis_den_coef": ("den", "den_term"),
            "basis_den_cos_powers": ("den", "den_term", "angle"),
            "basis_den_sin_powers": ("den", "den_term", "angle"),
            "equilibrium_deflection": ("equilibrium_term", "deflection"),
            "equilibrium_holding_torque": ("equilibrium_term", "input"),
            "equilibrium_selection": ("q", "angle"),
            "equilibrium_offset": ("q",),
            "equilibrium_placement": ("q", "deflection"),
            "equilibrium_cos_powers": ("equilibrium_term", "angle"),
            "equilibrium_sin_powers": ("equilibrium_term", "angle"),
        }
        data = {name: (dims[name], arr) for name, arr in self._arrays().items()}
        p = self.C.shape[1]
        coords = {
            "angle": list(self.angle_names),
            "input": list(self.inputs),
            "position_output": list(self.outputs[:p]),
            "xi_row": list(self.coordinates),
            "xi_col": list(self.coordinates),
            "q": list(self.full_coordinates),
        }
        if self.C_velocity.shape[1]:
            coords["velocity_output"] = list(self.outputs[p:])
        if self.equilibrium is not None:
            coords["deflection"] = list(self.equilibrium.deflections)
        attrs = {
            "format": self.format,
            "attributes": json.dumps(self._attrs(), sort_keys=True),
            "checksum": self.checksum(),
            "description": (
                "parametric reduced model M_r(θ) = Σ_k f_k(θ) M[k] (same for K, D); "
                "f_k = Π cos^p sin^q / den (basis_* arrays); see flexred docs/lpv.md"
            ),
        }
        ds = xr.Dataset(data, coords=coords, attrs=attrs)
        units = self.signal_units()
        for name, values in (
            ("input", units["inputs"]),
            ("q", units["coordinates"]),
            ("position_output", units["outputs"][:p]),
            ("velocity_output", units["outputs"][p:]),
        ):
            if name in ds.coords:
                ds.coords[name].attrs["units"] = json.dumps(list(values))
        ds["projection"].attrs["description"] = "V: full coordinates q (rows, coordinate q) ≈ V ξ (columns, xi_col)"
        return ds

    def save(self, path, *, record: bool = False) -> Path:
        """Write the coefficients to a NetCDF file (``.nc``, atomically; with ``record``, recorded as
        written by flexred), verified by :meth:`load`."""
        from flexred.output import write_netcdf_atomically

        return write_netcdf_atomically(Path(path), self.to_dataset(), engine="netcdf4", record=record)

    def save_mat(self, path, *, record: bool = False) -> Path:
        """Write the coefficients to a MATLAB ``.mat`` file (scipy.io.savemat, same array names;
        atomically, with ``record`` recorded as written by flexred)."""
        from flexred.output import save_mat

        path = Path(path)
        data = self._arrays()
        data.update(
            {
                "angle_names": np.array(self.angle_names, dtype=object),
                "format": self.format,
                "attributes": json.dumps(self._attrs(), sort_keys=True),
                "checksum": self.checksum(),
            }
        )
        return save_mat(path, data, record=record, do_compression=True)

    @classmethod
    def from_arrays(cls, arrays: dict, attrs: dict) -> "ParametricROM":
        basis = TrigBasis(
            angle_names=tuple(attrs["box"]["names"]), **{name: arrays["basis_" + name] for name in _BASIS}
        )
        return cls(
            basis=basis,
            **{name: arrays[name] for name in _ARRAYS},
            box=AngleBox(**attrs["box"]),
            n_rigid=int(attrs["n_rigid"]),
            coordinates=tuple(attrs["coordinates"]),
            inputs=tuple(attrs["inputs"]),
            outputs=tuple(attrs["outputs"]),
            shift=float(attrs["shift"]),
            method=attrs["method"],
            model=attrs["model"],
            info=attrs["info"],
            C_velocity=arrays.get("C_velocity"),
            full_coordinates=tuple(attrs.get("full_coordinates", ())),
            units=attrs.get("units"),
            equilibrium=None
            if "equilibrium" not in attrs
            else EquilibriumMap.from_arrays(arrays, attrs["equilibrium"], attrs["box"]["names"]),
        )

    @classmethod
    def load(cls, path) -> "ParametricROM":
        """Read a file written by :meth:`save` (NetCDF) or :meth:`save_mat` (``.mat``).

        When a ``manifest.json`` of an lpv export beside the file lists it, the manifest is checked
        too (its own digest, the file's sha256, and that it describes this model).

        Raises
        ------
        FlexredValueError
            The file does not exist, is not readable as NetCDF/MAT (a damaged compressed block
            included), is not a flexred parametric model (foreign), its checksum does not match
            its contents (damaged), or the manifest beside it does not match it.
        """
        path = Path(path)
        if not path.is_file():
            raise FlexredValueError(f"path = {str(path)!r} does not exist")
        manifest = _listing_manifest(path)
        rom = cls._load_checked(path)
        if manifest is not None:
            from flexred.reduction.parametric.manifest import check_rom_against_manifest

            check_rom_against_manifest(rom, manifest, f"path = {str(path)!r}")
        return rom

    @classmethod
    def _load_checked(cls, path: Path) -> "ParametricROM":
        import struct
        import zlib

        try:
            if path.suffix == ".mat":
                import scipy.io

                raw = scipy.io.loadmat(path, squeeze_me=False)
                fmt = str(np.squeeze(raw.get("format", np.array([""])))) if "format" in raw else ""
                attrs_text = str(np.squeeze(raw["attributes"])) if "attributes" in raw else None
                stored = str(np.squeeze(raw["checksum"])) if "checksum" in raw else None
                arrays = {k: np.asarray(v) for k, v in raw.items() if not k.startswith("__")}
            else:
                import xarray as xr

                with xr.open_dataset(path, engine="netcdf4") as ds:
                    ds.load()
                    fmt = ds.attrs.get("format", "")
                    attrs_text = ds.attrs.get("attributes")
                    stored = ds.attrs.get("checksum")
                    arrays = {k: ds[k].values for k in ds.data_vars}
        except (
            OSError,
            ValueError,
            KeyError,
            TypeError,
            zlib.error,
            struct.error,
            OverflowError,
            UnicodeDecodeError,
            EOFError,
            IndexError,
        ) as exc:
            raise FlexredValueError(
                f"path = {str(path)!r} is not a readable NetCDF/MAT coefficient file (damaged or "
                f"foreign): {type(exc).__name__}: {exc}"
            ) from exc
        except Exception as exc:  # scipy.io's MatReadError and the like: a file it cannot read
            if type(exc).__module__.startswith("scipy.io"):
                raise FlexredValueError(
                    f"path = {str(path)!r} is not a readable MAT coefficient file (damaged or foreign): {exc}"
                ) from exc
            raise
        if isinstance(fmt, str) and fmt.startswith("flexred.ParametricROM/") and fmt not in _READABLE:
            raise FlexredValueError(
                f"path = {str(path)!r} was written by another version of flexred (format {fmt!r}; "
                f"this one reads {list(_READABLE)!r}); run flexred lpv again"
            )
        if fmt not in _READABLE or attrs_text is None or stored is None:
            raise FlexredValueError(
                f"path = {str(path)!r} is not a flexred parametric model file (format {fmt!r}; expected {FORMAT!r})"
            )
        try:
            attrs = json.loads(attrs_text)
            shapes_from_attrs(arrays, attrs)
            rom = cls.from_arrays(arrays, attrs)
        except (ValueError, KeyError, TypeError) as exc:
            raise FlexredValueError(f"path = {str(path)!r} is damaged: {exc}") from exc
        if rom.checksum() != stored:
            raise FlexredValueError(
                f"path = {str(path)!r} is damaged: its contents do not match the checksum it carries"
            )
        return rom


def _listing_manifest(path: Path) -> dict | None:
    """The checked manifest of the lpv export that lists ``path`` (None: no manifest lists it)."""
    mpath = path.parent / "manifest.json"
    if not mpath.is_file():
        return None
    from flexred.output import sha256_file
    from flexred.reduction.parametric.manifest import read_manifest

    what = f"path = {str(path)!r}"
    try:
        listed = path.name in json.loads(mpath.read_text(encoding="utf-8")).get("sha256", {})
    except (OSError, ValueError, AttributeError, TypeError):
        listed = False
    if not listed:
        return None
    manifest = read_manifest(path.parent, what)
    if sha256_file(path) != manifest["sha256"][path.name]:
        raise FlexredValueError(
            f"{what} differs from the file flexred lpv wrote: its sha256 differs from manifest.json "
            "(damaged or altered)"
        )
    return manifest


def shapes_from_attrs(arrays: dict, attrs: dict) -> None:
    """Bring arrays read from ``.mat`` (2-d at least, int types lost) back to their shapes/dtypes."""
    na = len(attrs["box"]["names"])
    r = len(attrs["coordinates"])
    for name in list(arrays):
        arr = np.asarray(arrays[name])
        if name in (
            "basis_cos_powers",
            "basis_sin_powers",
            "basis_denominator",
            "basis_den_cos_powers",
            "basis_den_sin_powers",
        ):
            arr = arr.astype(np.int64)
        if name == "basis_denominator":
            arr = arr.reshape(-1)
        if name in ("basis_cos_powers", "basis_sin_powers"):
            arr = arr.reshape(-1, na)
        if name in ("M", "K", "D"):
            arr = arr.reshape(-1, r, r)
        if name == "C":
            arr = arr.reshape(-1, len(attrs["outputs"]) - int(attrs.get("n_velocity_outputs", 0)), r)
        if name == "C_velocity":
            arr = arr.reshape(-1, int(attrs["n_velocity_outputs"]), r)
        if name in ("basis_den_cos_powers", "basis_den_sin_powers"):
            nd = np.asarray(arrays["basis_den_coef"]).shape[0] if np.asarray(arrays["basis_den_coef"]).size else 0
            arr = arr.reshape(0, 0, na) if nd == 0 or arr.size == 0 else arr.reshape(nd, -1, na)
        if name == "basis_den_coef" and arr.size == 0:
            arr = arr.reshape(0, 0)
        arrays[name] = arr
