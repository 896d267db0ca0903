"""Compile an export with the host C compiler and call it through ctypes (the ``c`` backend).

:func:`build_library` compiles ``refgov_governor.c`` into a shared library with the flags of
:data:`HOST_FLAGS` (the project's warning set, ``-ffp-contract=off`` so that products and sums
round as written, ``-fno-math-errno`` so that ``sqrt`` is one instruction). Libraries are cached
under ``default_cache_dir() / "c-backend"``, keyed by a hash of the generated source, the flags
and the compiler's version, and written atomically (built in a temporary folder, then renamed).
:class:`CGovernor` has the ``step_trusted(x, v_prev, v_nom) -> (v, kappa, admissible)`` contract
of :class:`refgov.core.governors.PolynomialReferenceGovernor`.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError, RefgovError
from refgov.export.c import HEADER_NAME, SOURCE_NAME, CExport, generate_c

__all__ = [
    "BACKENDS",
    "HOST_FLAGS",
    "CGovernor",
    "CompileError",
    "backend_precision",
    "build_library",
    "c_governor",
    "compile_host",
    "host_compiler",
]

#: The C choices of ``--backend`` (:class:`refgov.base.options.Backend`): the export compiled with the
#: host compiler in double ("c") or single precision ("c-float32").
BACKENDS = ("c", "c-float32")

#: Flags of every host build (the issue's warning set; rounding as written).
HOST_FLAGS: tuple[str, ...] = (
    "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
    "-ffp-contract=off", "-fno-math-errno",
)

#: Added for float32 exports: any silent promotion to double is an error.
FLOAT32_FLAGS: tuple[str, ...] = ("-Wdouble-promotion",)


class CompileError(RefgovError):
    """The C compiler rejected the generated code or could not run."""


def backend_precision(backend: str) -> str | None:
    """The export precision of a ``--backend`` choice (None for the Python governor's).

    Parameters
    ----------
    backend : str
        A ``--backend`` choice: ``"auto"``, ``"numpy"``, ``"numba"``, ``"c"`` or ``"c-float32"``.

    Raises
    ------
    ConfigError
        For an unknown backend.
    """
    from refgov.base.options import Backend, choose

    chosen = choose(Backend, backend, "backend")
    return {Backend.c: "float64", Backend.c_float32: "float32"}.get(chosen)


def host_compiler() -> str:
    """``$CC`` if set, else ``cc`` on the PATH.

    Raises
    ------
    ConfigError
        If there is no C compiler.
    """
    name = os.environ.get("CC") or "cc"
    path = shutil.which(name)
    if path is None:
        raise ConfigError(f"the C backend needs a C compiler: {name!r} is not on the PATH")
    return path


def _compiler_identity(compiler: str) -> str:
    try:
        result = subprocess.run([compiler, "--version"], capture_output=True, text=True,
                                timeout=60, check=False)
    except OSError as exc:
        raise CompileError(f"cannot run {compiler}: {exc}") from exc
    return result.stdout.strip()


def compile_host(
    sources: list[Path], output: Path, flags: tuple[str, ...], include: list[Path] | None = None,
    compiler: str | None = None, link: tuple[str, ...] = (),
) -> None:
    """Compile and link ``sources`` into ``output`` with the host compiler.

    Parameters
    ----------
    sources : list of pathlib.Path
        The C files.
    output : pathlib.Path
        The program or shared library to write.
    flags : tuple of str
        Compiler flags (e.g. ``HOST_FLAGS`` and ``-shared -fPIC`` for a library).
    include : list of pathlib.Path, optional
        Folders passed as ``-I``.
    compiler : str, optional
        The compiler to run (default: :func:`host_compiler`).
    link : tuple of str, default ()
        Flags after the sources and the output (libraries, e.g. ``-lm``).

    Raises
    ------
    CompileError
        With the compiler's diagnostics when it fails.
    """
    cc = compiler or host_compiler()
    command = [cc, *flags, *[f"-I{p}" for p in include or []], *map(str, sources), "-o",
               str(output), *link]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)
    if result.returncode != 0:
        raise CompileError(f"{' '.join(command)} failed: {result.stderr.strip()[:4000]}")


def _flags_for(precision: str) -> tuple[str, ...]:
    return HOST_FLAGS + (FLOAT32_FLAGS if precision == "float32" else ())


_SCRATCH: list[Path] = []


def _scratch_root() -> Path:
    """A private folder for this process's builds when the cache cannot be written, removed at
    exit (a loaded library stays mapped after its file is gone)."""
    if not _SCRATCH:
        import atexit

        folder = Path(tempfile.mkdtemp(prefix="refgov-c-"))
        atexit.register(shutil.rmtree, folder, True)
        _SCRATCH.append(folder)
    return _SCRATCH[0]


def build_library(export: CExport, cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The export compiled as a shared library (cached by source, flags and compiler).

    Parameters
    ----------
    export
        The generated code.
    cache_dir
        Cache root; ``refgov.quadrotor.design.default_cache_dir()`` when omitted. When it cannot
        be written, the library is built in a private temporary folder instead (uncached).

    Returns
    -------
    pathlib.Path
        The library file.

    Raises
    ------
    ConfigError
        Without a C compiler.
    CompileError
        If the code does not compile.
    """
    from refgov.quadrotor.design import default_cache_dir

    compiler = host_compiler()
    flags = _flags_for(export.precision) + ("-fPIC", "-shared")
    digest = hashlib.sha256()
    for part in (export.header, export.source, " ".join(flags), _compiler_identity(compiler)):
        digest.update(part.encode())
        digest.update(b"\0")
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder = root / "c-backend" / digest.hexdigest()[:32]
    library = folder / "librefgov_governor.so"
    if library.exists():
        return library
    try:
        (root / "c-backend").mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".build-", dir=root / "c-backend"))
    except OSError:  # a cache that cannot be written (the command line says so once): build
        root = _scratch_root()  # where this process can, uncached
        folder = root / "c-backend" / digest.hexdigest()[:32]
        library = folder / "librefgov_governor.so"
        if library.exists():
            return library
        (root / "c-backend").mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".build-", dir=root / "c-backend"))
    try:
        for name, text in ((HEADER_NAME, export.header), (SOURCE_NAME, export.source)):
            (staging / name).write_text(text, encoding="utf-8")
        compile_host([staging / SOURCE_NAME], staging / library.name, flags, compiler=compiler)
        try:
            os.replace(staging, folder)
        except OSError:
            if not library.exists():  # not a concurrent build that won the rename
                raise
    finally:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(staging)
    return library


class CGovernor:
    """A compiled export behind the governor's step contract.

    Parameters
    ----------
    export
        The generated code (its precision sets the ctypes types).
    library
        The shared library built from it (:func:`build_library`).

    Notes
    -----
    Inputs are converted to the export's precision (float32 rounds them) and the answers back to
    float64. The C code keeps no state, so :meth:`reset_cache` does nothing.
    """

    def __init__(self, export: CExport, library: str | os.PathLike[str]) -> None:
        self.export = export
        self.precision = export.precision
        self.library_path = Path(library)
        self._dtype = np.float32 if export.precision == "float32" else np.float64
        ctype = ctypes.c_float if export.precision == "float32" else ctypes.c_double
        self._lib = ctypes.CDLL(str(self.library_path))
        pointer = ctypes.POINTER(ctype)
        self._lib.refgov_step.argtypes = [pointer] * 5
        self._lib.refgov_step.restype = ctypes.c_int
        self._lib.refgov_is_admissible.argtypes = [pointer] * 2
        self._lib.refgov_is_admissible.restype = ctypes.c_int
        self.nx = len(export.fields.exponents[0]) - len(export.fields.reference_index)
        self.nv = len(export.fields.reference_index)
        self._x = np.zeros(self.nx, dtype=self._dtype)
        self._v_prev = np.zeros(self.nv, dtype=self._dtype)
        self._v_nom = np.zeros(self.nv, dtype=self._dtype)
        self._v = np.zeros(self.nv, dtype=self._dtype)
        self._kappa = np.zeros(1, dtype=self._dtype)
        self._pointers = [a.ctypes.data_as(pointer) for a in
                          (self._x, self._v_prev, self._v_nom, self._v, self._kappa)]

    def step_trusted(
        self, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray
    ) -> tuple[np.ndarray, float, bool]:
        """One ``refgov_step``: returns ``(v, kappa, admissible)`` as float64 values.

        Parameters
        ----------
        x : numpy.ndarray, shape (nx,)
            Plant state, float64 (converted to the export's precision).
        v_prev : numpy.ndarray, shape (nv,)
            Reference applied at the previous sample.
        v_nom : numpy.ndarray, shape (nv,)
            Nominal reference now.
        """
        self._x[:] = x
        self._v_prev[:] = v_prev
        self._v_nom[:] = v_nom
        admissible = self._lib.refgov_step(*self._pointers)
        return self._v.astype(float), float(self._kappa[0]), bool(admissible)

    def step(self, x: Any, v_prev: Any, v_nom: Any) -> tuple[np.ndarray, float, bool]:
        """:meth:`step_trusted` with shape checks.

        Parameters
        ----------
        x : array_like, shape (nx,)
            Plant state.
        v_prev : array_like, shape (nv,)
            Reference applied at the previous sample.
        v_nom : array_like, shape (nv,)
            Nominal reference now.

        Raises
        ------
        ConfigError
            On inputs of the wrong size.
        """
        arrays = [np.asarray(a, dtype=float).reshape(-1) for a in (x, v_prev, v_nom)]
        for name, array, size in zip(("x", "v_prev", "v_nom"), arrays, (self.nx, self.nv, self.nv)):
            if array.shape != (size,):
                raise ConfigError(f"{name} must have {size} entries, got {array.shape}")
        return self.step_trusted(*arrays)

    def is_admissible(self, x: Any, v: Any) -> bool:
        """``refgov_is_admissible(x, v)``: the test the C step applies to its answers.

        Parameters
        ----------
        x : array_like, shape (nx,)
            Plant state.
        v : array_like, shape (nv,)
            Reference.
        """
        xs = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1), dtype=self._dtype)
        vs = np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1), dtype=self._dtype)
        if xs.shape != (self.nx,) or vs.shape != (self.nv,):
            raise ConfigError(f"x must have {self.nx} entries and v {self.nv}")
        ctype = ctypes.c_float if self.precision == "float32" else ctypes.c_double
        pointer = ctypes.POINTER(ctype)
        return bool(self._lib.refgov_is_admissible(xs.ctypes.data_as(pointer),
                                                   vs.ctypes.data_as(pointer)))

    @property
    def step_function(self) -> Any:
        """``refgov_step`` itself, a ctypes function of five pointers (``x``, ``v_prev``,
        ``v_nom``, ``v``, ``kappa``, in the export's precision) returning ``admissible``: what
        compiled code calls directly (:mod:`refgov.flight.compiled` passes it to its numba loops)."""
        return self._lib.refgov_step

    def reset_cache(self) -> None:
        """Nothing to forget: the C code keeps no state between calls."""

    def admissible_start(self, x: Any, v0: Any, anchors: tuple[Any, ...] = ()) -> np.ndarray:
        """A start-up reference the C test admits, as close to ``v0`` as a bisection finds.

        ``v0`` is returned when :meth:`is_admissible` accepts it (always in float64, where the
        test is Python's). Otherwise (float32: ``v0`` from the float64 start-up lies on the
        exact set's boundary, outside the tightened rows) the segment from the first admissible
        anchor (then 0) to ``v0`` is bisected for its last admissible point; when no anchor is
        admissible, ``v0`` is returned and the first steps fall back.

        Parameters
        ----------
        x : array_like, shape (nx,)
            Plant state at start-up.
        v0 : array_like, shape (nv,)
            The float64 start-up reference (e.g. the Python governor's ``initialise``).
        anchors : tuple of array_like, default ()
            References to bisect from, tried in order before 0.
        """
        target = np.asarray(v0, dtype=float)
        if self.is_admissible(x, target):
            return target.copy()
        candidates = [np.asarray(a, dtype=float) for a in anchors] + [np.zeros(self.nv)]
        for anchor in candidates:
            if not self.is_admissible(x, anchor):
                continue
            low, high = 0.0, 1.0
            for _ in range(60):
                middle = 0.5 * (low + high)
                if self.is_admissible(x, anchor + middle * (target - anchor)):
                    low = middle
                else:
                    high = middle
            point = anchor + low * (target - anchor)
            # what the C code will read: the float32 rounding of the point
            return np.asarray(point.astype(self._dtype), dtype=float)
        return target.copy()

    def attach(self, governor: Any) -> None:
        """Make a Python governor step with this C code (``step_trusted``) and start where the
        C test admits (``initialise`` followed by :meth:`admissible_start`).

        Parameters
        ----------
        governor : PolynomialReferenceGovernor or CommandGovernor
            The Python governor whose ``step_trusted`` and ``initialise`` are replaced (in place).
        """
        python_initialise = governor.initialise

        def initialise(x: Any, v_nom: Any, v_guess: Any | None = None) -> np.ndarray:
            v0 = python_initialise(x, v_nom, v_guess)
            return self.admissible_start(x, v0, anchors=(v_nom,))

        governor.step_trusted = self.step_trusted
        governor.initialise = initialise


def c_governor(design_or_set: Any, backend: str = "c", kappa_method: str = "exact",
               cache_dir: str | os.PathLike[str] | None = None) -> CGovernor:
    """The C export of a set, compiled with the host compiler (cached) and loaded.

    Parameters
    ----------
    design_or_set
        What :func:`refgov.export.generate_c` accepts.
    backend
        ``"c"`` or ``"c-float32"``.
    kappa_method
        Must be ``"exact"``: the C code implements the closed-form kappa only.
    cache_dir : str or os.PathLike, optional
        Folder of the compiled libraries, keyed by the code's digest (default: the user cache).

    Raises
    ------
    ConfigError
        For another backend or kappa method, or without a C compiler.
    CompileError
        If the code does not compile.
    """
    precision = backend_precision(backend)
    if precision is None:
        raise ConfigError(f"backend {backend!r} is not a C backend")
    if kappa_method != "exact":
        raise ConfigError("the C backend implements the exact kappa only (use --kappa exact)")
    export = generate_c(design_or_set, precision)
    return CGovernor(export, build_library(export, cache_dir))
