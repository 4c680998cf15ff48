"""Numerical algorithms shared by the reductors, the sweep, the certificates and compare.

``metrics`` (sampled step / impulse responses and their errors, the per-channel relative step error,
the shifted H∞ error), ``modal`` (the first-order form and closed-form shifted Gramians of a modal
model), ``gap`` (Vinnicombe's ν-gap, chordal distance, stability margin b(P, K)).
"""
