"""Reading the TOML files users hand to refgov (``--config``, ``--grid``), with one clear error."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from refgov.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib


def read_toml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """Parse a TOML file into a dict.

    Parameters
    ----------
    path
        The file.
    what
        How the error message names the file (e.g. ``"sweep grid file"``).

    Raises
    ------
    ConfigError
        If the file cannot be read or is not valid TOML (the parser's message is included).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"Cannot read {what} {p}: {exc.strerror or exc}.") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"Malformed TOML in {what} {p}: {exc}.") from None
