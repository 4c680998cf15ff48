"""Independent brute-force references for the ν-gap tests (numpy only, no flexred code).

* :func:`chordal_direct` -- the chordal distance from the plants' own frequency responses,
  :math:`\\bar\\sigma((I + P_2P_2^*)^{-1/2}(P_1 - P_2)(I + P_1^*P_1)^{-1/2})`;
* :func:`winding_number_indented` -- wno det(I + P2~ P1) counted from the unwrapped phase on the
  Nyquist D-contour, indented into the right half plane (radius ``rho``) around the given poles on
  the axis, sampled adaptively until no phase step exceeds 0.3 rad;
* :func:`rhp_poles` -- pole counts from the eigenvalues of ``A``.
"""

from __future__ import annotations

import numpy as np


def arrays(sys):
    import control

    ss = control.ss(sys) if isinstance(sys, control.TransferFunction) else sys
    if isinstance(ss, tuple):
        return tuple(np.asarray(x, float) for x in ss)
    return tuple(np.asarray(getattr(ss, n), float) for n in "ABCD")


def response(sys, s: complex) -> np.ndarray:
    A, B, C, D = sys if isinstance(sys, tuple) else arrays(sys)
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def _responses(sys, omegas) -> np.ndarray:
    A, B, C, D = sys
    s = 1j * np.asarray(omegas, dtype=float)
    lhs = s[:, None, None] * np.eye(A.shape[0]) - A
    return C @ np.linalg.solve(lhs, np.broadcast_to(B, (s.size, *B.shape))) + D


def _inv_sqrt_hermitian(H):
    w, U = np.linalg.eigh(H)
    return (U / np.sqrt(w)[..., None, :]) @ np.conj(np.swapaxes(U, -1, -2))


def chordal_direct(P1, P2, omegas) -> np.ndarray:
    """σ_max((I + P2 P2*)^{-1/2} (P1 - P2) (I + P1* P1)^{-1/2}) at each ω (vectorized over ω)."""
    G1, G2 = _responses(arrays(P1), omegas), _responses(arrays(P2), omegas)
    p, m = G1.shape[1:]
    H = lambda X: np.conj(np.swapaxes(X, -1, -2))  # noqa: E731
    L = _inv_sqrt_hermitian(np.eye(p) + G2 @ H(G2))
    R = _inv_sqrt_hermitian(np.eye(m) + H(G1) @ G1)
    return np.linalg.svd(L @ (G1 - G2) @ R, compute_uv=False)[:, 0]


def rhp_poles(sys, closed: bool, tol: float = 1e-7) -> int:
    poles = np.linalg.eigvals(arrays(sys)[0])
    return int(np.count_nonzero(poles.real >= -tol)) if closed else int(np.count_nonzero(poles.real > tol))


def _axis(a: float, b: float, scale: float = 1e-3):
    """s = j ω(t) from ω = a to b, logarithmically dense away from 0 (ω = scale sinh(u), u linear)."""
    ua, ub = np.arcsinh(a / scale), np.arcsinh(b / scale)
    return lambda t: 1j * scale * np.sinh(ua + (ub - ua) * t)


def winding_number_indented(P1, P2, axis_poles=(), rho: float = 1e-3, radius: float = 1e4) -> int:
    """Zeros minus poles of det(I + P2(-s)^T P1(s)) inside the indented D-contour (clockwise)."""
    P1, P2 = arrays(P1), arrays(P2)

    def f(s):
        return np.linalg.det(np.eye(response(P1, s).shape[1]) + response(P2, -s).T @ response(P1, s))

    centres = sorted({float(w) for w in axis_poles})
    # the path: up the imaginary axis from -j radius to +j radius, half circles to the right of each
    # axis pole, then the big half circle back (clockwise), as pieces t in [0, 1] -> s
    pieces = []
    start = -radius
    for c in centres:
        a, b = start, c - rho
        pieces.append(_axis(a, b))
        pieces.append(lambda t, c=c: 1j * c + rho * np.exp(1j * (-np.pi / 2 + np.pi * t)))
        start = c + rho
    pieces.append(_axis(start, radius))
    pieces.append(lambda t: radius * np.exp(1j * (np.pi / 2 - np.pi * t)))
    total = 0.0
    for piece in pieces:
        t = list(np.linspace(0.0, 1.0, 801))
        values = {x: f(piece(x)) for x in t}
        i = 0
        while i < len(t) - 1:
            a, b = t[i], t[i + 1]
            step = np.angle(values[b] / values[a])
            if abs(step) > 0.3 and b - a > 1e-15:
                mid = 0.5 * (a + b)
                values[mid] = f(piece(mid))
                t.insert(i + 1, mid)
                continue
            total += step
            i += 1
    return int(round(-total / (2 * np.pi)))
