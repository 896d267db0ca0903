"""The one input boundary: every file the command line reads comes in through this module.

Config files (``--config``), sweep grids (``--grid``), trajectory CSVs (``[trajectory] kind =
"samples"``), set files (``--sets`` and the design cache) and sweep journals are read here, and
nowhere else. Whatever a file holds -- random bytes, another program's binary, a truncated zip, a
FIFO, a folder, a 10 GB log -- the caller gets either the parsed content or one
:class:`~refgov.base.errors.ConfigError` whose single sentence names the file and what is wrong with
it (docs/input-limits.md, section 1). Nothing here trusts the file's own claims about its size:

- only regular files are read (a FIFO or ``/dev/zero`` would block or never end), and only up to
  a size cap per kind (:data:`MAX_TEXT_BYTES`, :data:`MAX_NPZ_BYTES`), checked before reading;
- text must be UTF-8 (a byte-order mark is dropped) without NUL bytes (the mark of a binary file);
- TOML is parsed by :mod:`tomllib`; integers outside the 64-bit range that the TOML
  specification allows are refused, and so is nesting deeper than the parser can recurse;
- ``.npz`` archives are read member by member, each ``.npy`` header checked (no object arrays,
  no pickles, declared sizes within the cap) before its data is allocated, so a crafted header
  cannot ask for terabytes.
"""

from __future__ import annotations

import io
import os
import stat
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

__all__ = [
    "MAX_NPZ_BYTES",
    "MAX_TEXT_BYTES",
    "TOML_INT_RANGE",
    "read_bytes",
    "read_npz",
    "read_text",
    "read_toml",
]

#: Largest text file (config, grid, trajectory CSV, journal) read, bytes: 256 MiB, some
#: 8 million samples of a trajectory CSV; a config file is a few hundred bytes.
MAX_TEXT_BYTES: int = 256 * 2**20
#: Largest ``.npz`` set file read, bytes, on disk and decompressed (the full lifting's sets take
#: about 0.6 MB; a robust design a few MB).
MAX_NPZ_BYTES: int = 512 * 2**20
#: Integers a TOML document may hold: the specification's 64-bit signed range.
TOML_INT_RANGE: tuple[int, int] = (-(2**63), 2**63 - 1)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def read_bytes(path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_BYTES) -> bytes:
    """The content of a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path
        The file.
    what
        How the message names it (``"config file"``, ``"sweep grid file"``, ...).
    limit
        Largest size accepted, bytes.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not a regular file (a folder, a FIFO, a device)
        or is larger than ``limit``.
    """
    p = Path(path)
    try:
        info = p.stat()
    except OSError as exc:
        raise ConfigError(f"Cannot read {what} {p}: {_reason(exc)}.") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"The {what} {p} is a folder, not a file.")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"The {what} {p} is not a regular file (a pipe or a device?).")
    if info.st_size > limit:
        raise ConfigError(f"The {what} {p} holds {info.st_size:,} bytes, more than the "
                          f"{limit:,} refgov reads.")
    try:
        with open(p, "rb") as f:
            data = f.read(limit + 1)  # a file that grew since stat() is caught here
    except OSError as exc:
        raise ConfigError(f"Cannot read {what} {p}: {_reason(exc)}.") from None
    if len(data) > limit:
        raise ConfigError(f"The {what} {p} holds more than the {limit:,} bytes refgov reads.")
    return data


def read_text(path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_BYTES) -> str:
    """The content of a UTF-8 text file (a leading byte-order mark dropped).

    Raises
    ------
    ConfigError
        As :func:`read_bytes`, and when the file holds a NUL byte (a binary file) or is not
        valid UTF-8; the message gives the offset of the first bad byte.
    """
    data = read_bytes(path, what, limit)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ConfigError(f"The {what} {path} is a binary file, not text (a NUL byte at offset {nul}).")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"The {what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                          f"offset {exc.start}).") from None


def _check_toml_values(value: Any, where: str, path: Path, what: str) -> None:
    """Refuse integers outside the TOML specification's 64-bit range, anywhere in the document."""
    stack = [(value, where)]
    while stack:
        item, key = stack.pop()
        if isinstance(item, dict):
            stack.extend((v, f"{key}.{k}" if key else str(k)) for k, v in item.items())
        elif isinstance(item, list):
            stack.extend((v, f"{key}[{i}]") for i, v in enumerate(item))
        elif isinstance(item, int) and not isinstance(item, bool):
            lo, hi = TOML_INT_RANGE
            if not lo <= item <= hi:
                raise ConfigError(f"The {what} {path}: '{key}' is an integer outside TOML's 64-bit "
                                  "range (write it as a float, e.g. 1e30).")


def read_toml(path: str | os.PathLike[str], what: str = "config file") -> dict[str, Any]:
    """Parse a UTF-8 TOML file into a dict.

    Parameters
    ----------
    path
        The file.
    what
        How the error message names the file (e.g. ``"sweep grid file"``).

    Raises
    ------
    ConfigError
        If the file cannot be read (:func:`read_text`), is not valid TOML (the parser's message
        is included), nests deeper than the parser can follow, or holds an integer beyond 64 bits.
    """
    p = Path(path)
    text = read_text(p, what)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"Malformed TOML in {what} {p}: {exc}.") from None
    except RecursionError:
        raise ConfigError(f"Malformed TOML in {what} {p}: arrays or tables nested too deeply.") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError(f"Malformed TOML in {what} {p}: {exc}.") from None
    _check_toml_values(doc, "", p, what)
    return doc


def _npz_member(zf: zipfile.ZipFile, name: str, budget: int) -> tuple[np.ndarray, int]:
    """One ``.npy`` member of an archive, its header checked before its data is read."""
    with zf.open(name) as f:
        major, minor = np.lib.format.read_magic(f)
        if (major, minor) == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif (major, minor) == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"unsupported .npy format version {major}.{minor}")
        if dtype.hasobject:
            raise ValueError(f"'{name}' holds Python objects (refgov never reads pickles)")
        nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if nbytes > budget:
            raise ValueError(f"'{name}' declares {nbytes:,} bytes of data, beyond the cap")
        del fortran
    with zf.open(name) as f:  # the header is read again by numpy's own reader
        array = np.lib.format.read_array(f, allow_pickle=False)
    return array, nbytes


def read_npz(path: str | os.PathLike[str], what: str, limit: int = MAX_NPZ_BYTES) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file (no pickles), by name.

    Parameters
    ----------
    path
        The file.
    what
        How the message names it (``"--sets file"``, ``"cached set file"``).
    limit
        Largest size accepted, bytes, both for the file and for its arrays decompressed.

    Raises
    ------
    ConfigError
        If the file cannot be read (:func:`read_bytes`), is not a zip archive of ``.npy`` arrays,
        holds object arrays, or declares more data than ``limit``.
    """
    data = read_bytes(path, what, limit)
    arrays: dict[str, np.ndarray] = {}
    budget = limit
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            for name in zf.namelist():
                key = name[:-4] if name.endswith(".npy") else name
                arrays[key], used = _npz_member(zf, name, budget)
                budget -= used
    # A hostile archive fails in the zip layer (BadZipFile, zlib.error, NotImplementedError for
    # an unknown compression, EOFError, struct.error) or in numpy's reader (ValueError, OSError):
    # every one of them means "not a readable .npz", which is all the caller needs to know.
    except Exception as exc:  # noqa: BLE001 - see above
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(f"The {what} {path} is not a readable .npz file ({reason}).") from None
    return arrays
