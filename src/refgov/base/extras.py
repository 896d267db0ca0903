"""Optional parts of refgov and the extra that installs each (``pip install 'refgov[extra]'``).

``refgov`` alone is the generic core and the quadrotor: numpy, scipy, HiGHS and daqp. The rest
is optional and imported only when used: ``cli`` (typer, rich), ``plots`` (matplotlib), ``sweep``
(dask.distributed, rich, matplotlib), ``rotorpy``, ``crazyflow`` (JAX, run in a child process),
``fast`` (numba), ``mavlink`` (pymavlink, for the offboard example). :func:`require` turns a
missing one into a :class:`~refgov.base.errors.ConfigError` naming the extra, which the command line
reports as one line.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from refgov.base.errors import ConfigError

__all__ = ["EXTRAS", "available", "require"]

#: The module that stands for each extra.
EXTRAS: dict[str, tuple[str, ...]] = {
    "cli": ("typer", "rich"),
    "plots": ("matplotlib",),
    "sweep": ("distributed", "rich", "matplotlib"),
    "rotorpy": ("rotorpy",),
    "crazyflow": ("crazyflow",),
    "fast": ("numba",),
    "mavlink": ("pymavlink",),
}


def available(module: str) -> bool:
    """Whether ``module`` can be imported (checked without importing it)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str, extra: str, what: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise ConfigError naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ConfigError(f"{what} needs {module}, which is not installed: pip install 'refgov[{extra}]'.") from None
