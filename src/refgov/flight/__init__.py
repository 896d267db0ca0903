"""Flying the governed vehicle: wind, the sample-and-hold simulation, plants (design, nonlinear,
RotorPy), flight metrics and the compiled loops.

May import :mod:`refgov.base`, :mod:`refgov.io`, :mod:`refgov.core`, :mod:`refgov.quadrotor`
and :mod:`refgov.export` (the compiled loops step the exported C).
"""
