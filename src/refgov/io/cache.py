"""The on-disk cache of computed sets, keyed so that it cannot go stale.

A cached set is reused only when everything that could change it is unchanged: the inputs
(parameters, lifting, tolerances: the caller's part of the key), refgov's version, and the
source code of every module that takes part in a design (:data:`DESIGN_SOURCES`). Editing any of
those files -- a fix in the thrust equations, a change of the MOAS loop -- changes the key, so the
old entry is simply never found again.

Library calls do not write under ``$HOME`` unless asked: :func:`resolve_cache_dir` maps the
``cache=`` argument of the design functions to a folder, and only ``cache=True`` (what the
command line passes) means the per-user default folder. ``$REFGOV_CACHE_DIR``, when set, is the
user's explicit choice and is honoured by library calls too.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:
    import numpy as np

from refgov.base.errors import CacheError

__all__ = [
    "CacheSetting",
    "array_checksum",
    "cache_problem",
    "DESIGN_SOURCES",
    "cache_key",
    "default_cache_dir",
    "design_source_digest",
    "read_entry",
    "resolve_cache_dir",
    "write_entry",
]

#: Modules (paths inside the package; a folder means every ``*.py`` in it) whose code determines a
#: design. Everything the set computation runs is here: the lifting, the LPs and polyhedra, the
#: MOAS loops, the quadrotor's equations and the design itself.
DESIGN_SOURCES: tuple[str, ...] = (
    "base/constants.py",
    "base/options.py",
    "core/lifting.py",
    "core/monomials.py",
    "core/polynomials.py",
    "core/systems.py",
    "core/intervals.py",
    "core/interval_jets.py",
    "core/reproducible.py",
    "core/sets",
    "quadrotor/parameters.py",
    "quadrotor/model.py",
    "quadrotor/control.py",
    "quadrotor/closed_loop.py",
    "quadrotor/thrust.py",
    "quadrotor/design.py",
    "quadrotor/loop.py",
    "quadrotor/px4_cascade.py",
    "quadrotor/robust.py",
    "quadrotor/robust_model.py",
    "quadrotor/disturbance.py",
    "quadrotor/wind_spec.py",
    "quadrotor/mismatch.py",
    "quadrotor/tilt_loop.py",
    "quadrotor/tilt_mismatch.py",
    "quadrotor/robust_tilt.py",
    "quadrotor/sampled_loop.py",
    "quadrotor/motor_lag.py",
    "quadrotor/crazyflow_rotors.py",
    "quadrotor/design_3d.py",
    "quadrotor/design_3d_sets.py",
    "quadrotor/robust_3d.py",
    "quadrotor/mismatch_3d.py",
    "quadrotor/robust_rigid_3d.py",
    "quadrotor/inner_loop_3d.py",
    "quadrotor/linear_design.py",
)

#: What the ``cache=`` argument of the design functions accepts.
CacheSetting = Union[bool, str, "os.PathLike[str]", None]


def default_cache_dir() -> Path:
    """``$REFGOV_CACHE_DIR``, else ``$XDG_CACHE_HOME/refgov``, else ``~/.cache/refgov``."""
    env = os.environ.get("REFGOV_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "refgov"


def cache_problem(folder: str | os.PathLike[str]) -> str | None:
    """Why the cache ``folder`` cannot be used (one phrase), or None when it can be written.

    Creates the folder if missing and writes (and removes) one empty file in it.
    """
    import tempfile

    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as exc:
        return f"the set cache folder {path} cannot be written ({exc.strerror or type(exc).__name__})"
    return None


def resolve_cache_dir(cache: CacheSetting) -> Path | None:
    """The folder a ``cache=`` setting means, or None for no disk cache.

    - ``None`` (the library's default): ``$REFGOV_CACHE_DIR`` if set, else no disk cache;
    - ``False``: no disk cache;
    - ``True``: :func:`default_cache_dir` (the command line's default);
    - a path: that folder.
    """
    if cache is None:
        env = os.environ.get("REFGOV_CACHE_DIR")
        return Path(env) if env else None
    if cache is False:
        return None
    if cache is True:
        return default_cache_dir()
    return Path(cache)


def _source_files(root: Path) -> list[Path]:
    files: list[Path] = []
    for entry in DESIGN_SOURCES:
        path = root / entry
        if not path.exists():  # a moved module must not drop out of the key unnoticed
            raise CacheError(f"the design source {entry} is missing from {root}")
        files.extend(sorted(path.glob("*.py")) if path.is_dir() else [path])
    return files


def design_source_digest(root: str | os.PathLike[str] | None = None) -> str:
    """sha256 hex digest of the source files of :data:`DESIGN_SOURCES` (names and contents).

    Parameters
    ----------
    root : path, optional
        The package folder to read (default: this installed ``refgov``); a missing file enters
        the digest as missing.
    """
    if root is None:
        return _installed_digest()
    return _digest(Path(root))


def _digest(root: Path) -> str:
    digest = hashlib.sha256()
    for path in _source_files(root):
        digest.update(str(path.relative_to(root)).encode())
        try:
            digest.update(path.read_bytes())
        except OSError:
            digest.update(b"<missing>")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def _installed_digest() -> str:
    return _digest(Path(__file__).resolve().parent.parent)


def cache_key(parts: Iterable[str], *, root: str | os.PathLike[str] | None = None) -> str:
    """A 32-hex-digit key from refgov's version, the design sources' digest and ``parts``."""
    from refgov.base.version import __version__

    text = "|".join([__version__, design_source_digest(root), *[str(p) for p in parts]])
    return hashlib.sha256(text.encode()).hexdigest()[:32]


# ---------------------------------------------------------------------------- cache entries
def array_checksum(arrays: dict[str, np.ndarray]) -> str:
    """sha256 hex digest of named arrays: names in sorted order, each with its dtype, shape and
    bytes (what a cache entry's ``checksum`` holds)."""
    import numpy as np

    digest = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def read_entry(path: Path, key: str) -> dict[str, np.ndarray]:
    """The arrays of the cache entry at ``path`` for ``key``, its ``checksum`` and ``key`` taken
    out and checked; :class:`CacheError` if it is unreadable, for other inputs or corrupt."""
    from refgov.base.errors import ConfigError
    from refgov.io.inputs import read_npz

    try:  # the one input boundary: size, no pickles, every zip and .npy failure one error
        arrays = read_npz(path, "cached set file")
    except ConfigError as exc:
        raise CacheError(str(exc)) from exc
    checksum = str(arrays.pop("checksum", ""))
    if str(arrays.pop("key", "")) != key:
        raise CacheError(f"{path} was computed for other inputs")
    if array_checksum(arrays) != checksum:
        raise CacheError(f"{path} fails its checksum")
    return arrays


def write_entry(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    """Store ``arrays`` at ``path`` with their checksum and ``key`` (:func:`read_entry` reads
    them back); a cache that cannot be written is not an error, so nothing is raised then."""
    import numpy as np

    from refgov.io.results import save_npz

    entry = {**arrays, "checksum": np.array(array_checksum(arrays)), "key": np.array(key)}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_npz(path, entry)
    except OSError:
        pass  # an unwritable cache is not an error: the caller has its result all the same
