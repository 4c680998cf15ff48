r"""Per-configuration ν-gap certificates of controllers designed on reduced models (issue 17, item 3).

Vinnicombe's theorem (1993; *Uncertainty and Feedback*, 2001, ch. 3): if a controller ``K``
stabilizes the reduced model :math:`G_r` with :math:`b(G_r, K) > \delta_\nu(G, G_r)`, it stabilizes
the full model :math:`G`, and

.. math::

    \arcsin b(G, K) \ge \arcsin b(G_r, K) - \arcsin \delta_\nu(G, G_r) .

Here the theorem is applied at each configuration of a grid separately: the statement is for each
*frozen* θ of the grid (not between grid points, not for a time-varying θ(t)). Positive feedback
``u = K y`` as in :mod:`flexred.reduction.algorithms.gap`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from flexred.errors import DimensionError, FlexredTypeError
from flexred.reduction.algorithms.gap import nu_gap, stability_margin
from flexred.reduction.result import read_only

__all__ = ["ConfigurationCertificate", "GridCertificate", "certify_configuration", "certify_grid"]


@dataclass(frozen=True)
class ConfigurationCertificate:
    """The ν-gap certificate of one controller at one configuration.

    Attributes
    ----------
    stability_margin : float
        :math:`b(G_r, K)` on the reduced model (0 if ``K`` does not stabilize it).
    nu_gap : float
        :math:`\\delta_\\nu(G, G_r)`.
    nu_gap_frequency : float
        Frequency [rad/s] of the worst chordal distance.
    certified : bool
        ``stability_margin > nu_gap``: ``K`` stabilizes the full model ``G`` at this configuration.
    guaranteed_margin : float
        :math:`\\sin(\\arcsin b - \\arcsin \\delta_\\nu)`, a lower bound of :math:`b(G, K)` when
        certified, else 0.
    reason : str
        Which theorem certifies what, or why nothing is certified.
    """

    stability_margin: float
    nu_gap: float
    nu_gap_frequency: float
    certified: bool
    guaranteed_margin: float
    reason: str


def certify_configuration(full: Any, reduced: Any, controller: Any) -> ConfigurationCertificate:
    """Certificate ``b(G_r, K) > δν(G, G_r)`` at one configuration.

    Parameters
    ----------
    full : SecondOrderModel, control.StateSpace or tuple (A, B, C, D)
        The full model ``G`` (at a frozen configuration).
    reduced : control.StateSpace, ReductionResult or tuple (A, B, C, D)
        The reduced model ``G_r`` the controller was designed on; same signals as ``full``.
    controller : Controller, control.StateSpace, tuple or ndarray
        Continuous-time, positive feedback ``u = K y`` (plant outputs in, plant inputs out).

    Returns
    -------
    ConfigurationCertificate

    Raises
    ------
    DimensionError, StabilityError, FlexredValueError
        As :func:`flexred.reduction.algorithms.gap.nu_gap` and :func:`flexred.reduction.algorithms.gap.stability_margin`.
    """
    margin = stability_margin(reduced, controller)
    gap = nu_gap(full, reduced)
    b, d = margin.value, gap.value
    if not margin.internally_stable:
        return ConfigurationCertificate(
            0.0,
            d,
            gap.frequency,
            False,
            0.0,
            f"not certified: K does not stabilize the reduced model ({margin.reason})",
        )
    if b > d:
        guaranteed = float(np.sin(np.arcsin(b) - np.arcsin(d)))
        return ConfigurationCertificate(
            b,
            d,
            gap.frequency,
            True,
            guaranteed,
            f"certified by the nu-gap theorem (Vinnicombe 1993): b(G_r, K) = {b:.4g} > delta_nu(G, G_r) = {d:.4g}, "
            f"so K stabilizes G with b(G, K) >= sin(arcsin b - arcsin delta_nu) = {guaranteed:.4g}",
        )
    return ConfigurationCertificate(
        b,
        d,
        gap.frequency,
        False,
        0.0,
        f"not certified: b(G_r, K) = {b:.4g} <= delta_nu(G, G_r) = {d:.4g} (worst chordal distance at "
        f"ω = {gap.frequency:.4g} rad/s; {gap.reason})",
    )


@dataclass(frozen=True, eq=False)
class GridCertificate:
    """Certificates over a grid of configurations (each for its frozen configuration only).

    Attributes
    ----------
    stability_margin, nu_gap, guaranteed_margin : numpy.ndarray, shape (N,)
        Per configuration, as in :class:`ConfigurationCertificate`.
    certified : numpy.ndarray of bool, shape (N,)
    configurations : tuple of ConfigurationCertificate
    """

    stability_margin: np.ndarray
    nu_gap: np.ndarray
    guaranteed_margin: np.ndarray
    certified: np.ndarray
    configurations: tuple

    def __post_init__(self) -> None:
        for name in ("stability_margin", "nu_gap", "guaranteed_margin"):
            object.__setattr__(self, name, read_only(getattr(self, name)))
        certified = np.array(self.certified, dtype=bool)
        certified.flags.writeable = False
        object.__setattr__(self, "certified", certified)

    @property
    def certified_fraction(self) -> float:
        """Share of the grid points that are certified (points, not measure of a box)."""
        return float(self.certified.mean()) if self.certified.size else 0.0

    @property
    def min_stability_margin(self) -> float:
        return float(self.stability_margin.min())

    @property
    def max_nu_gap(self) -> float:
        return float(self.nu_gap.max())


def certify_grid(full_models: Sequence[Any], reduced_models: Sequence[Any], controllers: Any) -> GridCertificate:
    """:func:`certify_configuration` at every configuration of a grid.

    Parameters
    ----------
    full_models : sequence of SecondOrderModel (or state-space models), length N
        The full model at each configuration.
    reduced_models : sequence, length N
        The reduced model at each configuration (e.g. ``get_method("ncf_bt")(model, r, 0).reduced``).
    controllers : one controller, or a list of N controllers
        One controller for the whole grid (a tuple ``(A, B, C, D)`` is one controller), or a ``list``
        with the controller designed at each configuration.

    Returns
    -------
    GridCertificate

    Raises
    ------
    DimensionError
        Sequences of different lengths.
    FlexredTypeError
        ``full_models`` or ``reduced_models`` not a sequence.
    """
    if isinstance(full_models, (str, bytes)) or not isinstance(full_models, Sequence):
        raise FlexredTypeError(f"full_models must be a sequence of models, got {type(full_models).__name__}")
    if isinstance(reduced_models, (str, bytes)) or not isinstance(reduced_models, Sequence):
        raise FlexredTypeError(f"reduced_models must be a sequence of models, got {type(reduced_models).__name__}")
    n = len(full_models)
    if len(reduced_models) != n:
        raise DimensionError(f"reduced_models must have one model per configuration ({n}), got {len(reduced_models)}")
    if isinstance(controllers, list):  # a tuple is one controller (A, B, C, D)
        if len(controllers) != n:
            raise DimensionError(
                f"controllers must be one controller or one per configuration ({n}), got {len(controllers)}"
            )
        per_point = list(controllers)
    else:
        per_point = [controllers] * n
    results = tuple(certify_configuration(g, gr, k) for g, gr, k in zip(full_models, reduced_models, per_point))
    return GridCertificate(
        stability_margin=np.array([c.stability_margin for c in results], dtype=float),
        nu_gap=np.array([c.nu_gap for c in results], dtype=float),
        guaranteed_margin=np.array([c.guaranteed_margin for c in results], dtype=float),
        certified=np.array([c.certified for c in results], dtype=bool),
        configurations=results,
    )
