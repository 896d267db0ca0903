"""Reading the TOML files users hand to refgov (``--config``, ``--grid``), with one clear error.

Kept for the modules that import it; the reading itself is :func:`refgov.inputs.read_toml`, the
one input boundary of the command line.
"""

from __future__ import annotations

from refgov.inputs import read_toml

__all__ = ["read_toml"]
