"""Numerical algorithms shared by the reductors, the sweep, the certificates and compare.

``gramians`` (every Gramian and Gramian factor: SLICOT SB03OD, Bartels--Stewart, the closed forms of
modal models), ``projection`` (the second-order (Petrov--)Galerkin projection), ``metrics`` (sampled
step / impulse responses and their errors, the per-channel relative step error, the shifted H∞ error),
``modal`` (the first-order form of a modal model), ``gap`` (Vinnicombe's ν-gap, chordal distance,
stability margin b(P, K)).
"""
