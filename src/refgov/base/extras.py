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
import os
import sys
from types import ModuleType

from refgov.base.errors import ConfigError

__all__ = ["EXTRAS", "announce_compiling", "available", "numba_cache_is_cold", "require", "say_once"]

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


_ANNOUNCED: set[str] = set()


def numba_cache_is_cold(*dispatchers: object) -> bool:
    """Whether calling one of ``dispatchers`` would compile it (a first run).

    Parameters
    ----------
    *dispatchers : numba.core.dispatcher.Dispatcher
        ``@njit(cache=True)`` functions.

    Returns
    -------
    bool
        True when one of them has neither a compiled version in this process nor an index in
        numba's on-disk cache (``make demo`` and ``make test`` warm the cache during set-up). A
        cache made stale by an edited source counts as warm: it compiles without a warning.
    """
    for dispatcher in dispatchers:
        if getattr(dispatcher, "signatures", None):
            continue
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        index = getattr(cache_file, "_index_path", None)
        if index is None or not os.path.exists(index):
            return True
    return False


def say_once(what: str, line: str) -> None:
    """Write ``line`` to stderr, once per process and ``what``."""
    if what not in _ANNOUNCED:
        _ANNOUNCED.add(what)
        sys.stderr.write(line + "\n")
        sys.stderr.flush()


def announce_compiling(what: str, *dispatchers: object) -> bool:
    """Say in one line (stderr, once per process and ``what``) that numba is about to compile.

    Parameters
    ----------
    what : str
        What is compiled, for the line (``"the flight loops"``).
    *dispatchers : numba.core.dispatcher.Dispatcher
        The ``@njit(cache=True)`` functions about to be called.

    Returns
    -------
    bool
        :func:`numba_cache_is_cold` of them (the line is written when True).
    """
    cold = numba_cache_is_cold(*dispatchers)
    if cold:
        say_once(what, f"refgov: compiling {what} with numba (first run only, then cached; a few "
                       "seconds)")
    return cold
