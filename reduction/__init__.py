"""flexred reduction: balanced truncation of (marginally stable) linear models.

This package works on numeric models only; it never imports sympy.
"""
