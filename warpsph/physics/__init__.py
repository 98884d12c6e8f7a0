"""Per-pair physics as ``@wp.func``; may import sim and the bottom layer only.

Smoothing function, constitutive laws, continuity and momentum pair terms, Riemann solvers and MUSCL,
the renormalised-gradient algebra.
"""
