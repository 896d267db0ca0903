"""Files in and out: the one input boundary (:mod:`refgov.io.inputs`), atomic outputs
(:mod:`refgov.io.results`) and the disk cache of computed sets (:mod:`refgov.io.cache`).

May import :mod:`refgov.base` only.
"""
