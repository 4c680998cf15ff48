"""The two-link Self-Mobile Space Manipulator of CMU-RI-TR-92-08, section 2.2.

Submodules import sympy; import them explicitly (``from models.manipulator import symbolic``).
"""
