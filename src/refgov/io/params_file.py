"""An autopilot's parameter file: QGroundControl's ``.params`` text (read through :mod:`refgov.io.inputs`).

QGroundControl saves a vehicle's parameters as tab-separated lines
``vehicle-id  component-id  NAME  VALUE  TYPE`` (``TYPE`` is MAVLink's ``MAV_PARAM_TYPE``: 6 for
a 32-bit int, 9 for a float), with ``#`` comment lines and blank lines. This module reads such a
file into names and numbers and nothing more: which names a controller uses, and what they
mean, is the application's (:mod:`refgov.quadrotor.px4_cascade`). Values are parsed as Python
floats, so ``nan`` and ``inf`` are read (and refused by the application, which names the
parameter); a line that is not five fields, a value that is no number or a name given twice
raise one :class:`~refgov.base.errors.ConfigError` naming the file and the line.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from refgov.base.errors import ConfigError
from refgov.io.inputs import read_text

__all__ = ["ParamsFile", "read_params_file"]

#: A parameter name as PX4 writes them (upper case, digits, underscores; at most 16 characters
#: in MAVLink's PARAM_VALUE, longer accepted here).
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class ParamsFile:
    """The parameters of one ``.params`` file.

    Attributes
    ----------
    path : Path
        The file read.
    values : dict of str to float
        Every parameter, by name, in file order.
    lines : dict of str to int
        The line each name was read from (1-based), for messages.
    """

    path: Path
    values: dict[str, float] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)


def read_params_file(path: str | os.PathLike[str], what: str = "params file") -> ParamsFile:
    """Read a QGroundControl ``.params`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str, default "params file"
        How messages name it.

    Returns
    -------
    ParamsFile

    Raises
    ------
    ConfigError
        If the file is missing, unreadable or not text (:func:`refgov.io.inputs.read_text`), a
        line is not ``vehicle component NAME VALUE TYPE``, a value is no number, a name is given
        twice, or the file holds no parameter at all.
    """
    p = Path(path)
    text = read_text(p, what)
    values: dict[str, float] = {}
    lines: dict[str, int] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        parts = [x.strip() for x in parts]
        if len(parts) != 5:
            raise ConfigError(f"The {what} {p}, line {number}: expected 5 tab-separated fields "
                              f"'vehicle component NAME VALUE TYPE', got {len(parts)}.")
        name, value, kind = parts[2], parts[3], parts[4]
        if not _NAME.match(name):
            raise ConfigError(f"The {what} {p}, line {number}: {name!r} is no parameter name.")
        try:
            number_value = float(value)
            int(kind)
        except ValueError:
            raise ConfigError(f"The {what} {p}, line {number}: {name} = {value!r} (type {kind!r}) "
                              "is not a number.") from None
        if name in values:
            raise ConfigError(f"The {what} {p}, line {number}: {name} is given twice (first on "
                              f"line {lines[name]}).")
        values[name] = number_value
        lines[name] = number
    if not values:
        raise ConfigError(f"The {what} {p} holds no parameter lines.")
    return ParamsFile(p, values, lines)
