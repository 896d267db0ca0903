"""The generic core: polynomial lifting, linear systems, intervals, reproducible arithmetic,
polyhedra and admissible sets (:mod:`refgov.core.sets`) and reference governors
(:mod:`refgov.core.governors`). It knows no drone.

May import :mod:`refgov.base` and :mod:`refgov.io`.
"""
