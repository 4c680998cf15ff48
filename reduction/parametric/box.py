"""The box of joint angles a parametric reduced model is built for and valid on."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from flexred.models.angles import finite_angles
from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = ["AngleBox", "ExtrapolationWarning", "parse_angle_spec", "BOX_ATOL"]

#: Angles within this distance [rad] outside the box still count as inside (rounding of degrees).
BOX_ATOL = 1e-9


class ExtrapolationWarning(UserWarning):
    """A parametric model was evaluated outside the box it was built and validated for."""


@dataclass(frozen=True)
class AngleBox:
    """A box ``lower <= θ <= upper`` of joint angles with a tensor grid of candidate samples.

    Attributes
    ----------
    names : tuple of str
        Angle names (e.g. ``("theta2", "theta3")``), the columns of every ``theta`` array.
    lower, upper : tuple of float
        Bounds [rad], ``lower < upper`` (or equal for a single configuration with ``count 1``).
    counts : tuple of int
        Grid points per angle (``>= 1``) of the candidate samples and of the independent
        per-configuration models of the element-wise baseline.
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    counts: tuple[int, ...]

    def __post_init__(self) -> None:
        names = tuple(self.names)
        if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
            raise FlexredValueError(f"angle box names = {names!r}: expected at least one distinct, non-empty name")
        k = len(names)
        try:
            lower = tuple(float(x) for x in self.lower)
            upper = tuple(float(x) for x in self.upper)
            counts = tuple(int(c) for c in self.counts)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(f"angle box bounds/counts must be numbers: {exc}") from exc
        if not (len(lower) == len(upper) == len(counts) == k):
            raise DimensionError(
                f"angle box: {k} names but {len(lower)} lower, {len(upper)} upper, {len(counts)} counts"
            )
        for n, lo, hi, c in zip(names, lower, upper, counts):
            try:
                finite_angles([lo, hi], f"angle {n}", "rad")
            except NonFiniteError:
                raise NonFiniteError(f"angle {n}: bounds {lo}, {hi} must be finite [rad]") from None
            if c < 1:
                raise FlexredValueError(f"angle {n}: COUNT = {c}; at least 1 grid point is needed")
            if hi < lo or (hi == lo and c != 1) or (hi > lo and c < 2):
                raise FlexredValueError(
                    f"angle {n}: empty or degenerate box [{np.degrees(lo):g}, {np.degrees(hi):g}] deg with COUNT {c}; "
                    "need START < STOP with COUNT >= 2 (or START = STOP with COUNT 1)"
                )
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "counts", counts)

    @property
    def ndim(self) -> int:
        return len(self.names)

    def axes(self) -> list[np.ndarray]:
        """Grid values per angle [rad]."""
        return [np.linspace(lo, hi, c) for lo, hi, c in zip(self.lower, self.upper, self.counts)]

    def grid(self) -> np.ndarray:
        """All grid points, shape (Π counts, n_a), C order (last angle fastest)."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def random(self, count: int, seed: int) -> np.ndarray:
        """``count`` uniformly random configurations in the box, shape (count, n_a)."""
        rng = np.random.default_rng(seed)
        lo, hi = np.array(self.lower), np.array(self.upper)
        return lo + (hi - lo) * rng.random((count, self.ndim))

    def center(self) -> np.ndarray:
        return (np.array(self.lower) + np.array(self.upper)) / 2

    def check(self, theta: np.ndarray, extrapolate: bool) -> None:
        """Refuse (``FlexredValueError``) or warn (:class:`ExtrapolationWarning`) for θ outside the box."""
        theta = finite_angles(theta, "theta", "rad")  # NaN compares False: it would pass as inside
        lo, hi = np.array(self.lower), np.array(self.upper)
        outside = (theta < lo - BOX_ATOL) | (theta > hi + BOX_ATOL)
        if outside.any():
            i, a = (int(x) for x in np.argwhere(outside)[0])
            msg = (
                f"theta[{i}, {a}] = {theta[i, a]:.6g} rad ({np.degrees(theta[i, a]):.4g} deg) of {self.names[a]} "
                f"lies outside the box [{np.degrees(lo[a]):g}, {np.degrees(hi[a]):g}] deg "
                f"({int(outside.any(axis=1).sum())} of {theta.shape[0]} configurations outside)"
            )
            if not extrapolate:
                raise FlexredValueError(msg + "; pass extrapolate=True to evaluate there anyway (unvalidated)")
            warnings.warn(msg + ": extrapolating, the error there is not validated", ExtrapolationWarning, stacklevel=3)

    def to_dict(self) -> dict:
        return {
            "names": list(self.names),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "counts": list(self.counts),
        }

    @classmethod
    def from_degrees(cls, spec: dict[str, tuple[float, float, int]]) -> "AngleBox":
        """From ``{name: (start_deg, stop_deg, count)}``."""
        names = tuple(spec)
        return cls(
            names=names,
            lower=tuple(np.radians(spec[n][0]) for n in names),
            upper=tuple(np.radians(spec[n][1]) for n in names),
            counts=tuple(spec[n][2] for n in names),
        )


def parse_angle_spec(items) -> dict[str, tuple[float, float, int]]:
    """Parse ``["theta3=0:180:19", ...]`` (degrees) into ``{name: (start, stop, count)}``.

    Raises
    ------
    FlexredValueError
        Not of the form ``NAME=START:STOP:COUNT``, non-numeric parts, a repeated name.
    NonFiniteError
        NaN or infinite START or STOP.
    """
    out: dict[str, tuple[float, float, int]] = {}
    for item in items or []:
        name, sep, rest = str(item).partition("=")
        parts = rest.split(":")
        if not sep or not name.strip() or len(parts) != 3:
            raise FlexredValueError(f"--angle {item!r} must have the form NAME=START:STOP:COUNT (degrees)")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise FlexredValueError(f"--angle {item!r}: START, STOP must be numbers and COUNT an integer") from None
        name = name.strip()
        try:
            finite_angles([start, stop], "--angle", "deg")
        except NonFiniteError:
            raise NonFiniteError(
                f"--angle {item!r}: START and STOP must be finite angles [deg], got {start} and {stop}"
            ) from None
        if name in out:
            raise FlexredValueError(f"--angle {item!r}: angle {name!r} given twice")
        out[name] = (start, stop, count)
    if not out:
        raise FlexredValueError("at least one --angle NAME=START:STOP:COUNT is required")
    return out
