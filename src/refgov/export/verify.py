"""Check an export where it will run: Cortex-M7 builds on QEMU, host builds under valgrind.

- :func:`build_cortex_m7` cross-compiles the export with ``replay.c`` (semihosting file I/O),
  the startup code and the linker script of ``refgov/export/c/`` into a bare-metal ELF for
  QEMU's ``mps2-an500`` board; :func:`run_cortex_m7` replays recorded inputs on it and, with
  the instruction-counting plugin (``c/insn_count.c``, built by :func:`build_plugin`), returns
  the exact number of instructions of every ``refgov_step`` call.
- :func:`build_host_replay` / :func:`run_host_replay` build and run the same replay on the host;
  :func:`callgrind_instructions` counts the host instructions inside ``refgov_step``.
- :func:`exactly_admissible` decides ``H lift(z) <= h`` in exact arithmetic (float64 with a
  rigorous error bound, rationals where that cannot decide), to test the float32 claim.

Records: inputs ``[x, v_prev, v_nom]`` and outputs ``[v, kappa, admissible]`` in the export's
precision, native byte order (see ``c/replay.c``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path

import numpy as np

from refgov.base.errors import RefgovError
from refgov.export.build import HOST_FLAGS, compile_host, host_compiler
from refgov.export.c import HEADER_NAME, SOURCE_NAME, CExport

__all__ = [
    "CROSS_FLAGS",
    "CROSS_TOOLS",
    "CortexM7Build",
    "ToolError",
    "build_cortex_m7",
    "build_host_replay",
    "build_plugin",
    "callgrind_instructions",
    "exactly_admissible",
    "missing_cross_tools",
    "run_cortex_m7",
    "run_host_replay",
]

#: The Cortex-M7 flags (STM32F7/H7 class: double-precision FPv5, hard-float ABI).
CROSS_FLAGS: tuple[str, ...] = (
    "-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb", "-O2", "-std=c99",
    "-ffreestanding", "-ffp-contract=off", "-fno-math-errno",
)

#: Warnings for the generated code (the support files get -Wall -Wextra -Werror).
STRICT_FLAGS: tuple[str, ...] = ("-Wall", "-Wextra", "-Werror", "-pedantic")

#: Programs the Cortex-M7 checks need (Debian: gcc-arm-none-eabi, qemu-system-arm).
CROSS_TOOLS: tuple[str, ...] = (
    "arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm",
)

QEMU_MACHINE = ("-M", "mps2-an500", "-nographic", "-monitor", "none", "-serial", "none",
                "-semihosting-config", "enable=on,target=native")


class ToolError(RefgovError):
    """A build or emulator step failed (the message holds the tool's output)."""


def _support_file(name: str) -> Path:
    return Path(str(resources.files("refgov.export") / "c" / name))


def missing_cross_tools() -> list[str]:
    """The programs of :data:`CROSS_TOOLS` that are not on the PATH."""
    return [tool for tool in CROSS_TOOLS if shutil.which(tool) is None]


def _run(command: list[str], cwd: Path | None = None, timeout: float = 600.0) -> str:
    try:
        result = subprocess.run(command, cwd=cwd, capture_output=True, text=True,
                                timeout=timeout, check=False, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ToolError(f"{command[0]}: {exc}") from exc
    if result.returncode != 0:
        raise ToolError(f"{' '.join(command)} exited with {result.returncode}: "
                        f"{(result.stdout + result.stderr).strip()[:4000]}")
    return result.stdout


def _write_sources(export: CExport, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / HEADER_NAME).write_text(export.header, encoding="utf-8")
    (folder / SOURCE_NAME).write_text(export.source, encoding="utf-8")


@dataclass(frozen=True)
class CortexM7Build:
    """A bare-metal replay ELF and what its symbols say.

    Attributes
    ----------
    elf
        The program.
    code_range
        ``[start, end)`` of the governor's code (``refgov_governor.o``'s ``.text``).
    entry
        Address of ``refgov_step``.
    sections
        Section name -> size in bytes (``arm-none-eabi-size -A``).
    symbols
        Name -> (nm type letter, size in bytes) of the governor's tables and functions.
    stack_bytes
        Upper bound of ``refgov_step``'s stack (``-fstack-usage`` over its call chains).
    """

    elf: Path
    code_range: tuple[int, int]
    entry: int
    sections: dict[str, int]
    symbols: dict[str, tuple[str, int]]
    stack_bytes: int

    @property
    def code_bytes(self) -> int:
        """Size of the governor's code."""
        return self.code_range[1] - self.code_range[0]


def _stack_bound(su_file: Path) -> int:
    """An upper bound of ``refgov_step``'s stack from ``-fstack-usage`` output.

    The generated code calls at most four deep: refgov_step -> refgov_point / refgov_final /
    refgov_scan_* / refgov_fallback -> refgov_check_* / refgov_recheck_* / refgov_root /
    refgov_slack_code / refgov_in_box -> refgov_max / refgov_min / refgov_reach_code (from a
    recheck). The bound adds the largest frame of each level (functions the compiler inlined
    are absent and cost nothing).
    """
    usage: dict[str, int] = {}
    for line in su_file.read_text().splitlines():
        parts = line.split("\t")
        if len(parts) >= 3:
            name = parts[0].rsplit(":", 1)[-1].split(".")[0]
            if parts[2].strip() not in ("static", "bounded"):
                raise ToolError(f"{name} has {parts[2].strip()} stack usage")
            usage[name] = max(usage.get(name, 0), int(parts[1]))

    def largest(*prefixes: str) -> int:
        return max((b for n, b in usage.items() if n.startswith(prefixes)), default=0)

    levels = [
        ("refgov_point", "refgov_final", "refgov_scan_", "refgov_fallback", "refgov_finite",
         "refgov_radius_",
         "refgov_max", "refgov_min"),
        ("refgov_check_", "refgov_recheck_", "refgov_root", "refgov_slack_code", "refgov_in_box",
         "refgov_radius_",
         "refgov_max", "refgov_min"),
        ("refgov_max", "refgov_min", "refgov_reach_code", "refgov_radius_"),
    ]
    unknown = [n for n in usage if not n.startswith(("refgov_step", "refgov_is_admissible",
                                                     *levels[0], *levels[1], *levels[2]))]
    if unknown:
        raise ToolError(f"the stack bound does not know the functions {unknown}")
    return usage.get("refgov_step", 0) + sum(largest(*level) for level in levels)


def build_cortex_m7(export: CExport, folder: str | os.PathLike[str]) -> CortexM7Build:
    """Cross-compile the replay program for QEMU's mps2-an500 (Cortex-M7).

    Parameters
    ----------
    export : CExport
        The generated governor (:func:`refgov.export.c.generate_c`).
    folder : str or os.PathLike
        Where the sources, the object files and the ELF are written.

    Raises
    ------
    ToolError
        If a tool is missing or fails.
    """
    missing = missing_cross_tools()
    if missing:
        raise ToolError(f"missing {', '.join(missing)} (make test installs them on Debian)")
    work = Path(folder)
    _write_sources(export, work)
    support = {name: _support_file(name) for name in
               ("startup.c", "semihost.c", "semihost.h", "replay.c", "cortex_m7.ld")}
    include = [f"-I{work}", f"-I{support['semihost.h'].parent}"]
    gcc = "arm-none-eabi-gcc"
    _run([gcc, *CROSS_FLAGS, *STRICT_FLAGS, "-fstack-usage", *include, "-c",
          str(work / SOURCE_NAME), "-o", str(work / "refgov_governor.o")], cwd=work)
    objects = [work / "refgov_governor.o"]
    for name in ("startup.c", "semihost.c", "replay.c"):
        target = work / (Path(name).stem + ".o")
        _run([gcc, *CROSS_FLAGS, "-Wall", "-Wextra", "-Werror", "-DREFGOV_SEMIHOSTING", *include,
              "-c", str(support[name]), "-o", str(target)], cwd=work)
        objects.append(target)
    elf = work / "replay.elf"
    _run([gcc, *CROSS_FLAGS, "-nostdlib", "-T", str(support["cortex_m7.ld"]),
          *map(str, objects), "-lgcc", "-o", str(elf)], cwd=work)

    symbols: dict[str, tuple[str, int]] = {}
    addresses: dict[str, int] = {}
    for line in _run(["arm-none-eabi-nm", "-S", "--defined-only", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) == 4:
            address, size, kind, name = parts
            symbols[name] = (kind, int(size, 16))
            addresses[name] = int(address, 16)
        elif len(parts) == 3:
            addresses[parts[2]] = int(parts[0], 16)
    sections: dict[str, int] = {}
    for line in _run(["arm-none-eabi-size", "-A", str(elf)]).splitlines():
        match = re.match(r"^(\.\S+)\s+(\d+)\s+\d+", line)
        if match:
            sections[match.group(1)] = int(match.group(2))
    try:
        code_range = (addresses["__refgov_text_start"], addresses["__refgov_text_end"])
        entry = addresses["refgov_step"] & ~1
    except KeyError as exc:
        raise ToolError(f"{elf} lacks the symbol {exc}") from exc
    stack = _stack_bound(work / "refgov_governor.su")
    governor_symbols = {n: v for n, v in symbols.items() if n.startswith("refgov_")}
    return CortexM7Build(elf, code_range, entry, sections, governor_symbols, stack)


def build_plugin(folder: str | os.PathLike[str]) -> Path:
    """The QEMU instruction-counting plugin, built with the host compiler.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the plugin's source and shared library are written.

    Raises
    ------
    refgov.export.build.CompileError
        If it does not compile.
    """
    work = Path(folder)
    work.mkdir(parents=True, exist_ok=True)
    library = work / "libinsn_count.so"
    compile_host([_support_file("insn_count.c")], library,
                 ("-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror"))
    return library


def _record_width(export: CExport) -> tuple[int, int, type]:
    n = export.fields.exponents.shape[1]
    r = len(export.fields.reference_index)
    dtype = np.float32 if export.precision == "float32" else np.float64
    return n + r, r + 2, dtype


def _inputs_bytes(export: CExport, inputs: np.ndarray) -> bytes:
    width, _, dtype = _record_width(export)
    array = np.ascontiguousarray(np.asarray(inputs, dtype=float).astype(dtype))
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"inputs must be (k, {width}): [x, v_prev, v_nom] per record")
    return array.tobytes()


def _outputs(export: CExport, path: Path, records: int) -> np.ndarray:
    _, width, dtype = _record_width(export)
    data = np.frombuffer(path.read_bytes(), dtype=dtype)
    if data.size != records * width:
        raise ToolError(f"{path}: {data.size // width} records written, {records} expected")
    return data.reshape(records, width).copy()


def run_cortex_m7(
    build: CortexM7Build, export: CExport, inputs: np.ndarray, folder: str | os.PathLike[str],
    plugin: Path | None = None, timeout: float = 600.0,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Replay ``inputs`` (k, n + r) on QEMU; outputs (k, r + 2) and, with ``plugin``, counts.

    Parameters
    ----------
    build : CortexM7Build
        The ELF of :func:`build_cortex_m7`.
    export : CExport
        The governor it was built from (its precision and sizes).
    inputs : numpy.ndarray, shape (k, n + r)
        One step per row, the record ``[x, v_prev, v_nom]``.
    folder : str or os.PathLike
        Where the input and output files are written.
    plugin : pathlib.Path, optional
        The counting plugin of :func:`build_plugin` (None: no instruction counts).
    timeout : float, default 600.0
        Seconds QEMU may run.

    Returns
    -------
    outputs : numpy.ndarray
        ``[v, kappa, admissible]`` per record, in the export's precision.
    counts : numpy.ndarray of int or None
        Instructions executed in the governor's code per ``refgov_step`` call.
    """
    work = Path(folder)
    work.mkdir(parents=True, exist_ok=True)
    (work / "in.bin").write_bytes(_inputs_bytes(export, inputs))
    (work / "out.bin").unlink(missing_ok=True)
    command = ["qemu-system-arm", *QEMU_MACHINE, "-kernel", str(build.elf)]
    counts_file = work / "counts.txt"
    if plugin is not None:
        counts_file.unlink(missing_ok=True)
        lo, hi = build.code_range
        command += ["-plugin", f"{plugin},lo={lo:#x},hi={hi:#x},entry={build.entry:#x},"
                               f"out={counts_file}", "-d", "plugin"]
    _run(command, cwd=work, timeout=timeout)
    outputs = _outputs(export, work / "out.bin", len(inputs))
    counts = None
    if plugin is not None:
        counts = np.array([int(v) for v in counts_file.read_text().split()], dtype=np.int64)
        if counts.size != len(inputs):
            raise ToolError(f"the plugin saw {counts.size} calls of refgov_step, not {len(inputs)}")
    return outputs, counts


def build_host_replay(export: CExport, folder: str | os.PathLike[str],
                      extra_flags: tuple[str, ...] = ()) -> Path:
    """The replay program built with the host compiler (the flags of the host backend).

    Parameters
    ----------
    export : CExport
        The generated governor.
    folder : str or os.PathLike
        Where the sources and the program are written.
    extra_flags : tuple of str, default ()
        Compiler flags after the host backend's (e.g. ``-g`` for callgrind).

    Raises
    ------
    refgov.export.build.CompileError
        If it does not compile.
    """
    work = Path(folder)
    _write_sources(export, work)
    program = work / "replay"
    flags = HOST_FLAGS + ("-g",) + extra_flags
    if export.precision == "float32":
        flags += ("-Wdouble-promotion",)
    compile_host([work / SOURCE_NAME, _support_file("replay.c")], program, flags,
                 include=[work], compiler=host_compiler())
    return program


def run_host_replay(program: Path, export: CExport, inputs: np.ndarray,
                    folder: str | os.PathLike[str], wrapper: tuple[str, ...] = ()) -> np.ndarray:
    """Run the host replay on ``inputs``; returns its outputs (as :func:`run_cortex_m7`).

    Parameters
    ----------
    program : pathlib.Path
        The program of :func:`build_host_replay`.
    export : CExport
        The governor it was built from.
    inputs : numpy.ndarray, shape (k, n + r)
        One step per row, the record ``[x, v_prev, v_nom]``.
    folder : str or os.PathLike
        Where the input and output files are written.
    wrapper : tuple of str, default ()
        A command the program runs under (e.g. ``("valgrind", "--tool=callgrind")``).
    """
    work = Path(folder)
    work.mkdir(parents=True, exist_ok=True)
    (work / "in.bin").write_bytes(_inputs_bytes(export, inputs))
    (work / "out.bin").unlink(missing_ok=True)
    _run([*wrapper, str(program)], cwd=work)
    return _outputs(export, work / "out.bin", len(inputs))


def callgrind_instructions(program: Path, export: CExport, inputs: np.ndarray,
                           folder: str | os.PathLike[str]) -> int:
    """Host instructions executed inside ``refgov_step`` (and its callees) over ``inputs``.

    ``valgrind --tool=callgrind --toggle-collect=refgov_step`` counts only while the step runs;
    the count is deterministic.

    Parameters
    ----------
    program : pathlib.Path
        The program of :func:`build_host_replay`.
    export : CExport
        The governor it was built from.
    inputs : numpy.ndarray, shape (k, n + r)
        The steps to replay.
    folder : str or os.PathLike
        Where the files and callgrind's output are written.

    Raises
    ------
    ToolError
        Without valgrind, or if its output has no total.
    """
    if shutil.which("valgrind") is None:
        raise ToolError("valgrind is not on the PATH")
    work = Path(folder)
    out = work / "callgrind.out"
    run_host_replay(program, export, inputs, work, wrapper=(
        "valgrind", "--tool=callgrind", "--toggle-collect=refgov_step",
        f"--callgrind-out-file={out}", "--quiet"))
    for line in out.read_text().splitlines():
        if line.startswith(("totals:", "summary:")):
            return int(line.split()[1])
    raise ToolError(f"{out} has no totals line")


def exactly_admissible(H: np.ndarray, h: np.ndarray, exponents: np.ndarray,
                       z: np.ndarray) -> np.ndarray:
    """Whether ``H lift(z) <= h`` holds in exact arithmetic, for each row of ``z`` (k, n).

    Every row value is computed in float64 with the standard bound on its error (the lift's
    products and the dot product: ``gamma_{N+1} sum |H_ij| |Z_j|`` in double); entries the bound
    cannot decide are recomputed with :class:`fractions.Fraction`.

    Parameters
    ----------
    H : numpy.ndarray, shape (m, N)
        The rows.
    h : numpy.ndarray, shape (m,)
        Their bounds.
    exponents : numpy.ndarray, shape (N, n)
        The lift's exponents.
    z : numpy.ndarray, shape (k, n)
        The points, one per row.
    """
    points = np.atleast_2d(np.asarray(z, dtype=float))
    H = np.asarray(H, dtype=float)
    h = np.asarray(h, dtype=float)
    lifted = np.prod(points[:, None, :] ** exponents[None, :, :], axis=2)
    values = lifted @ H.T
    unit = 2.0**-53
    terms = H.shape[1] + 2
    gamma = terms * unit / (1 - terms * unit)
    bound = gamma * (np.abs(lifted) @ np.abs(H).T) * 2.0 + 1e-300
    result = values + bound <= h
    undecided = np.argwhere(~result & (values - bound <= h))
    for k, i in undecided:
        zf = [Fraction(float(c)) for c in points[k]]
        total = Fraction(0)
        for j in np.flatnonzero(H[i]):
            monomial = Fraction(1)
            for variable, power in enumerate(exponents[j]):
                monomial *= zf[variable] ** int(power)
            total += Fraction(float(H[i, j])) * monomial
        result[k, i] = total <= Fraction(float(h[i]))
    return np.all(result, axis=1)


@dataclass
class ModelStep:
    """The exported algorithm run in float64 on the export's own tables (:func:`model_step`).

    Attributes
    ----------
    v, kappa, admissible
        What ``refgov_step`` should return (up to its own rounding).
    margin
        ``min_i (h_check_i - H_i Z0)`` over every row at ``kappa = 0`` (``-inf`` outside the
        box): how far the decision on ``admissible`` is from flipping.
    checks
        How many times the final check ran (1 when kappa needed no shrinking).
    """

    v: np.ndarray
    kappa: float
    admissible: bool
    margin: float
    checks: int = 0


def model_step(export: CExport, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray) -> ModelStep:
    """``refgov_step`` as plain NumPy float64 on the export's tables, every row evaluated.

    The same bounds (``h_check``; the search bounds of float32), box, level rule, roots and
    shrinking final check as the C code, without its slack cache (which only skips rows that
    cannot matter): the reference the C code is compared with.
    """
    from refgov.core.governors._quadratic import first_crossing

    fields = export.fields
    n = fields.exponents.shape[1]
    refs = list(fields.reference_index)
    state = [i for i in range(n) if i not in refs]
    settings = export.settings
    tol, slack = settings["tolerance"], settings["slack"]
    H = export.H.astype(np.float32).astype(float) if export.precision == "float32" else export.H
    E = fields.exponents
    v_base = fields.decay * np.asarray(v_prev, dtype=float)
    direction = np.asarray(v_nom, dtype=float) - v_base

    def compose(v: np.ndarray) -> np.ndarray:
        z = np.empty(n)
        z[state], z[refs] = x, v
        return z

    def lift(z: np.ndarray) -> np.ndarray:
        return np.prod(z[None, :] ** E, axis=1)

    def in_box(z: np.ndarray) -> bool:
        if export.box_lower is None or export.box_upper is None:
            return True
        return bool(np.all(z >= export.box_lower) and np.all(z <= export.box_upper))

    z0 = compose(v_base)
    if not in_box(z0):
        return ModelStep(v_base.copy(), 0.0, False, -np.inf)
    Z0 = lift(z0)
    values0 = H @ Z0
    offset = values0 - export.h_check
    margin = float(-offset.max())
    if offset.max() > tol:
        return ModelStep(v_base.copy(), 0.0, False, margin)
    if not direction.any():
        return ModelStep(v_base + direction, 1.0, True, margin)
    # Z(k) = Z0 + k B1 + k^2 B2: exact from three lifts for a degree-2 basis
    Zp, Zm = lift(compose(v_base + direction)), lift(compose(v_base - direction))
    B1, B2 = (Zp - Zm) / 2.0, (Zp + Zm) / 2.0 - Z0
    a = np.minimum(values0 - export.h_search, 0.0)
    kappa = first_crossing(a, H @ B1, H @ B2)
    allowance = np.minimum(np.maximum(offset, 0.0) + slack, tol)
    shrink = settings["shrink_start"]
    v = v_base.copy()
    checks = 0
    while kappa > 0.0:
        checks += 1
        v = v_base + direction if kappa == 1.0 else v_base + kappa * direction
        point = compose(v)
        if in_box(point) and np.all(H @ lift(point) - export.h_check - allowance <= 0.0):
            break
        kappa = kappa * (1.0 - shrink) if shrink < 0.5 else 0.0
        shrink *= 2.0
    if kappa <= 0.0:
        kappa, v = 0.0, v_base.copy()
    return ModelStep(v, float(kappa), True, margin, checks)
