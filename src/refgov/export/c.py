"""The online governor as dependency-free C99: ``refgov_governor.h``, ``.c`` and ``manifest.json``.

The generated ``refgov_step`` is the algorithm of :mod:`refgov.core.governors._numba_kernels` (exact
kappa, rows held at ``max(offset_i, 0)``, the same root formulas, the final check of the real
lifted point with the same geometric shrink) with a **static** slack cache, since the C has no
state that changes between calls:

- the rows are grouped by the lifted coordinates ``P`` they use (a few dozen patterns on the
  quadrotor's sets), each group stored densely over its own columns, so a row costs exactly its
  nonzeros and the group's coordinates sit in registers;
- inside a group the rows are sorted by their threshold ``t_i = h_i / ||H_i||``; with reference
  point ``Zref = 0``, Cauchy-Schwarz gives ``H_i Z(k) - h_i <= ||Z_P(k)|| - t_i`` (unit rows), and
  ``||Z_P(k)|| <= r0 + k r1 + k^2 r2`` (norms of ``Z0, B1, B2`` on ``P``), so only the rows with
  ``t_i <= r0 + k (r1 + k r2) + margin`` are evaluated. Worst case: every row, once at ``k = 0``,
  once more for the crossing search, and once per final check; the final check runs at most
  ``2 + log2(1 / (8 eps))`` times (the shrink doubles each time), 22 in float32, 52 in float64.

``float64`` reproduces the Python governor (``constants.MEMBERSHIP_TOL``, the level rule, the
round-off allowance). ``float32`` is sound in exact arithmetic: rows are compared with bounds
tightened by the rigorous error bound of :mod:`refgov.export.rounding`, the box of the design
coordinates is checked first, and the thresholds and radii are rounded so that a skipped row
provably holds.
"""

from __future__ import annotations

import hashlib
import json
import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.version import __version__

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.export import rounding
from refgov.export.fields import ExportSet, _set_fields
from refgov.core.governors import _quadratic
from refgov.core.governors.polynomial import unit_rows

__all__ = [
    "HEADER_NAME",
    "MANIFEST_NAME",
    "PRECISIONS",
    "SOURCE_NAME",
    "CExport",
    "RowGroup",
    "generate_c",
    "write_c_export",
]

PRECISIONS = ("float32", "float64")
HEADER_NAME = "refgov_governor.h"
SOURCE_NAME = "refgov_governor.c"
MANIFEST_NAME = "manifest.json"

#: More sparsity patterns than this are merged into one dense group (code size stays bounded).
MAX_GROUPS = 64


@dataclass(frozen=True)
class RowGroup:
    """Rows sharing one set of lifted coordinates, stored densely over them.

    Attributes
    ----------
    columns
        The lifted coordinates the rows use (ascending).
    start, stop
        The group's rows in the stored (sorted) order: ``start <= p < stop``.
    offset
        Index of the group's first coefficient in the weight table (row-major, ``len(columns)``
        per row).
    linear, quadratic
        Positions in ``columns`` of the coordinates that move linearly / quadratically along the
        segment (monomials with one / two reference factors).
    """

    columns: tuple[int, ...]
    start: int
    stop: int
    offset: int
    linear: tuple[int, ...]
    quadratic: tuple[int, ...]

    @property
    def rows(self) -> int:
        """Number of rows."""
        return self.stop - self.start


@dataclass(frozen=True)
class CExport:
    """A generated export: the two C files, the manifest, and the tables behind them.

    Attributes
    ----------
    header, source
        Text of ``refgov_governor.h`` and ``refgov_governor.c``.
    manifest
        The ``manifest.json`` mapping.
    precision
        ``"float32"`` or ``"float64"``.
    fields
        The set that was exported.
    order
        Original row index of each stored row.
    groups
        The row groups.
    H, h
        The normalised float64 rows and bounds in stored order (what the C represents).
    h_check
        Bounds the C compares the rows with (float32: tightened by ``err``; float64: ``h``).
    h_search
        Bounds of the crossing search (float32: tightened further; float64: ``h``).
    thresholds
        The skip threshold ``t_i`` of each stored row.
    errors
        float32: the rounding bound ``err_i`` of each stored row (float64: zeros).
    settings
        The code's constants: ``tolerance``, ``slack``, ``skip_margin``, ``radius_factor``,
        ``shrink_start``.
    box_lower, box_upper
        float32: the box the C checks (float32 values); float64: None.
    """

    header: str
    source: str
    manifest: dict[str, Any]
    precision: str
    fields: ExportSet
    order: np.ndarray
    groups: tuple[RowGroup, ...]
    H: np.ndarray
    h: np.ndarray
    h_check: np.ndarray
    h_search: np.ndarray
    thresholds: np.ndarray
    errors: np.ndarray
    settings: dict[str, float]
    box_lower: np.ndarray | None = field(default=None, repr=False)
    box_upper: np.ndarray | None = field(default=None, repr=False)

    def files(self) -> dict[str, str]:
        """File name -> text of the three files."""
        return {
            HEADER_NAME: self.header,
            SOURCE_NAME: self.source,
            MANIFEST_NAME: json.dumps(self.manifest, indent=2) + "\n",
        }


# -- tables -------------------------------------------------------------------------------------


def _group_rows(H: np.ndarray) -> list[tuple[tuple[int, ...], list[int]]]:
    """Rows by sparsity pattern, largest groups first; excess patterns merged into one."""
    patterns: dict[tuple[int, ...], list[int]] = {}
    for i, row in enumerate(H):
        patterns.setdefault(tuple(int(j) for j in np.flatnonzero(row)), []).append(i)
    groups = sorted(patterns.items(), key=lambda item: (-len(item[1]), item[0]))
    if len(groups) > MAX_GROUPS:
        kept, rest = groups[: MAX_GROUPS - 1], groups[MAX_GROUPS - 1 :]
        union = tuple(sorted({j for columns, _ in rest for j in columns}))
        groups = kept + [(union, sorted(i for _, rows in rest for i in rows))]
    return groups


def _round_f32_down_array(values: Sequence[Fraction]) -> np.ndarray:
    return np.array([rounding.round_down_f32(v) for v in values], dtype=np.float32)


def _literal(value: float, precision: str) -> str:
    """A C literal that converts exactly to ``value`` in the export's precision."""
    if precision == "float32":
        number = np.float32(value)
        if not math.isfinite(float(number)):
            raise ConfigError(f"a table value {value!r} is not a finite float32")
        text = str(number)  # the shortest decimal that reads back as this float32
    else:
        number = float(value)
        if not math.isfinite(number):
            raise ConfigError(f"a table value {value!r} is not finite")
        text = repr(number)  # the shortest decimal that reads back as this double
    if "." not in text and "e" not in text:
        text += ".0"
    text = text.replace("e+", "e")
    return f"{text}f" if precision == "float32" else text


def _array(name: str, ctype: str, values: Sequence[Any], formatter: Any, per_line: int = 6) -> str:
    items = [formatter(v) for v in values]
    lines = [", ".join(items[k : k + per_line]) for k in range(0, len(items), per_line)]
    body = ",\n    ".join(lines) if lines else "0"
    return f"static const {ctype} {name}[{max(len(items), 1)}] = {{\n    {body}\n}};\n"


def _check_precision(precision: str) -> None:
    if precision not in PRECISIONS:
        raise ConfigError(f"precision must be one of {', '.join(PRECISIONS)}, not {precision!r}")


def generate_c(design_or_set: Any, precision: str = "float32") -> CExport:
    """Generate the C export of a set.

    Parameters
    ----------
    design_or_set
        An :class:`refgov.quadrotor.design.EnvelopeDesign`, an :class:`ExportSet`, or a set
        object with the fields :func:`refgov.export.fields._set_fields` reads.
    precision : {"float32", "float64"}
        ``refgov_real``. float32 is sound in exact arithmetic (the module docstring); float64
        reproduces the Python governor.

    Returns
    -------
    CExport

    Raises
    ------
    ConfigError
        For an unknown precision or a set the export cannot represent.
    """
    _check_precision(precision)
    fields = _set_fields(design_or_set)
    H, h = unit_rows(fields.H, fields.h, fields.exponents.shape[0])
    m, size = H.shape
    if m == 0:
        raise ConfigError("set: no rows to export")
    exponents = fields.exponents
    n = exponents.shape[1]
    degrees = exponents.sum(axis=1)
    references = set(fields.reference_index)
    reference_degree = exponents[:, sorted(references)].sum(axis=1)
    linear_columns = [j for j in range(size) if reference_degree[j] >= 1]
    quadratic_columns = [j for j in range(size) if reference_degree[j] == 2]

    float32 = precision == "float32"
    if float32:
        thresholds_all = rounding.skip_thresholds(H, h)
    else:
        thresholds_all = h.copy()  # unit rows, reference point 0: the slack is h

    order: list[int] = []
    groups: list[RowGroup] = []
    offset = 0
    for columns, rows in _group_rows(H):
        rows_sorted = sorted(rows, key=lambda i: (float(thresholds_all[i]), i))
        start = len(order)
        order.extend(rows_sorted)
        groups.append(RowGroup(
            columns=columns, start=start, stop=len(order), offset=offset,
            linear=tuple(q for q, j in enumerate(columns) if j in linear_columns),
            quadratic=tuple(q for q, j in enumerate(columns) if j in quadratic_columns),
        ))
        offset += len(columns) * len(rows)
    order_array = np.array(order, dtype=int)
    H_stored, h_stored = H[order_array], h[order_array]
    thresholds = thresholds_all[order_array]
    coded = [g.columns for g in groups for _ in range(g.rows)]

    dtype = np.float32 if float32 else np.float64
    weights = np.concatenate([H_stored[g.start : g.stop][:, list(g.columns)].reshape(-1)
                              for g in groups]).astype(dtype)
    box_lower = box_upper = None
    errors = np.zeros(m)
    if float32:
        try:
            box_lower, box_upper = rounding.outward_box_f32(fields.box_lower, fields.box_upper)
        except ValueError as exc:  # a box beyond float32's range (a hostile --sets file)
            raise ConfigError(f"set: its box holds {exc}; export it with --precision float64") from None
        magnitudes = rounding.monomial_magnitudes(exponents, box_lower, box_upper)
        H32 = H_stored.astype(np.float32)
        exact_errors = rounding.row_error_bounds(H_stored, H32, coded, list(degrees), magnitudes)
        errors = np.array([float(e) for e in exact_errors])
        h_check = _round_f32_down_array(
            [Fraction(float(b)) - e for b, e in zip(h_stored, exact_errors)])
        search_margin = Fraction(constants.EXPORT_FLOAT32_SEARCH_MARGIN)
        h_search = _round_f32_down_array(
            [Fraction(float(b)) - (1 + search_margin) * e for b, e in zip(h_stored, exact_errors)])
        radius_factor = float(rounding.radius_factor(max(len(g.columns) for g in groups)))
        norm_bound = rounding.row_norm_bound(H_stored)
        distance_factor = float(rounding.distance_constants(
            max(len(g.linear) for g in groups), [], norm_bound)[0])
        distance_offsets = tuple(
            float(rounding.distance_constants(
                len(g.linear), [magnitudes[g.columns[q]] for q in g.linear], norm_bound)[1])
            for g in groups)
        tolerance = slack = skip_margin = 0.0
        shrink_start = 4.0 * float(np.finfo(np.float32).eps)
    else:
        h_check = h_stored.copy()
        h_search = None
        radius_factor = distance_factor = 1.0
        distance_offsets = tuple(0.0 for _ in groups)
        tolerance = constants.MEMBERSHIP_TOL
        slack = _quadratic.ROUNDOFF_SLACK
        skip_margin = constants.MEMBERSHIP_TOL
        shrink_start = _quadratic.ROOT_SHRINK_START

    settings = _Settings(
        precision=precision, n=n, size=size, rows=m, exponents=exponents,
        reference_index=tuple(fields.reference_index),
        state_index=tuple(i for i in range(n) if i not in references),
        linear_columns=tuple(linear_columns), quadratic_columns=tuple(quadratic_columns),
        groups=tuple(groups), tolerance=tolerance, slack=slack, skip_margin=skip_margin,
        radius_factor=radius_factor, distance_factor=distance_factor,
        distance_offsets=distance_offsets, shrink_start=shrink_start,
        decay=tuple(float(b) for b in fields.decay),
    )
    real = "float" if float32 else "double"
    tables = {
        "refgov_w": weights,
        "refgov_h_check": np.asarray(h_check, dtype=dtype),
        "refgov_t": np.asarray(thresholds, dtype=dtype),
    }
    if h_search is not None:
        tables["refgov_h_search"] = np.asarray(h_search, dtype=dtype)
    if box_lower is not None and box_upper is not None:
        tables["refgov_box_lower"] = box_lower
        tables["refgov_box_upper"] = box_upper
    table_text = "".join(
        _array(name, "refgov_real", values, lambda v: _literal(v, precision))
        for name, values in tables.items()
    )
    table_bytes = int(sum(np.asarray(v).size for v in tables.values())) * np.dtype(dtype).itemsize

    header = _header(fields, settings, real)
    source = _source(settings, table_text, h_search is not None, box_lower is not None)
    nnz = int(weights.size)
    manifest: dict[str, Any] = {
        "generator": f"refgov {__version__}",
        "rows": m,
        "dim": size,
        "precision": precision,
        "lifting": fields.lifting,
        "table_bytes": table_bytes,
        "fingerprint": fields.fingerprint,
        "set_digest": fields.digest(),
        "coefficients": nnz,
        "groups": len(groups),
        "state": [fields.state_names[i] for i in settings.state_index],
        "references": [fields.state_names[i] for i in settings.reference_index],
        "decay": list(settings.decay),
        "sample_time_s": fields.sample_time,
        "tables": {name: int(np.asarray(v).size) * np.dtype(dtype).itemsize
                   for name, v in tables.items()},
        "sound_in_exact_arithmetic": float32,
        "max_rounding_bound": float(errors.max()) if float32 else 0.0,
        "box_lower": None if box_lower is None else [float(v) for v in box_lower],
        "box_upper": None if box_upper is None else [float(v) for v in box_upper],
        "sha256": {
            HEADER_NAME: hashlib.sha256(header.encode()).hexdigest(),
            SOURCE_NAME: hashlib.sha256(source.encode()).hexdigest(),
        },
    }
    return CExport(
        header=header, source=source, manifest=manifest, precision=precision, fields=fields,
        order=order_array, groups=tuple(groups), H=H_stored, h=h_stored,
        h_check=np.asarray(h_check, dtype=float),
        h_search=np.asarray(h_check if h_search is None else h_search, dtype=float),
        thresholds=np.asarray(thresholds, dtype=float), errors=errors,
        settings={"tolerance": tolerance, "slack": slack, "skip_margin": skip_margin,
                  "radius_factor": radius_factor, "distance_factor": distance_factor,
                  "shrink_start": shrink_start},
        box_lower=box_lower, box_upper=box_upper,
    )


def write_c_export(export: CExport, out_dir: str | Path) -> dict[str, Path]:
    """Write the three files into ``out_dir`` (created if missing), all or none.

    Each file is first written to a temporary name in ``out_dir``
    (:func:`refgov.io.results.atomic_path`); only when all three are written are they renamed
    over their targets, so a failure leaves no partial export.

    Raises
    ------
    OSError
        If ``out_dir`` cannot be created or written.
    """
    import contextlib

    from refgov.io.results import atomic_path

    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    targets = {name: folder / name for name in export.files()}
    # every temporary file is written inside the stack; the renames happen only on its clean exit
    with contextlib.ExitStack() as stack:
        for name, text in export.files().items():
            stack.enter_context(atomic_path(targets[name])).write_text(text, encoding="utf-8")
    return targets


# -- C text -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Settings:
    precision: str
    n: int
    size: int
    rows: int
    exponents: np.ndarray
    reference_index: tuple[int, ...]
    state_index: tuple[int, ...]
    linear_columns: tuple[int, ...]
    quadratic_columns: tuple[int, ...]
    groups: tuple[RowGroup, ...]
    tolerance: float
    slack: float
    skip_margin: float
    radius_factor: float
    distance_factor: float
    distance_offsets: tuple[float, ...]
    shrink_start: float
    decay: tuple[float, ...]

    def lit(self, value: float) -> str:
        return _literal(value, self.precision)

    @property
    def float32(self) -> bool:
        return self.precision == "float32"


def _header(fields: ExportSet, s: _Settings, real: str) -> str:
    nx, nv = len(s.state_index), len(s.reference_index)
    state = ", ".join(fields.state_names[i] for i in s.state_index)
    refs = ", ".join(fields.state_names[i] for i in s.reference_index)
    period = (f"{fields.sample_time * 1e3:g} ms" if fields.sample_time else "the design's sample period")
    sound = (
        "float32: a reference called admissible is admissible in exact arithmetic (the\n"
        " * rows are tightened by a rigorous bound of the rounding error, and the state is first\n"
        " * checked against the set's box: outside it nothing is called admissible). Compile\n"
        " * with -ffp-contract=off and without -ffast-math: the bound assumes no fused or\n"
        " * reordered arithmetic (docs/embedded.md)."
        if s.float32 else
        "float64: the same answers as refgov's Python governor (rows admissible within\n"
        f" * {constants.MEMBERSHIP_TOL:g} on unit-norm rows)."
    )
    return f"""\
/* {HEADER_NAME}: refgov's reference governor, exported as C99 (generated; do not edit).
 *
 * Set: lifting "{fields.lifting}", {s.rows} rows over {s.size} lifted coordinates, parameters
 * with fingerprint {fields.fingerprint},
 * content digest {fields.digest()}.
 *
 * Precision {sound}
 *
 * The code allocates nothing, uses no library beyond sqrt from <math.h>, and has no state
 * that changes between calls: every table is static const (flash), the work arrays are on the
 * stack, and any number of governors may run at once.
 *
 * Units: SI, angles in rad.
 *   x      measured state [{state}]
 *          (m/s, rad, rad/s, m/s, rad, rad/s for the quadrotor)
 *   v      references [{refs}], m/s (the quadrotor: the longitudinal and lateral velocity
 *          references of the outer loops; nominally v_nom = (r2, r1) / k1, Eqs. 22, 30).
 *
 * Call it once per control period ({period}), before the inner loop uses v:
 *
 *     static refgov_real v_applied[{nv}];          // the reference applied last period
 *     void control_loop_100hz(void) {{
 *         refgov_real x[{nx}], v_nom[{nv}], v[{nv}], kappa;
 *         read_state(x); nominal_reference(v_nom);
 *         if (!refgov_step(x, v_applied, v_nom, v, &kappa)) {{
 *             // not even kappa = 0 was admissible: v is the fallback beta * v_applied.
 *             // Fly it (it is the invariant choice when the model is right) and report.
 *         }}
 *         v_applied[0] = v[0]; v_applied[1] = v[1];
 *         apply_reference(v);
 *     }}
 *
 * At start-up use a v_applied from which kappa = 0 is admissible (0 when at rest), or an
 * admissible reference found offline; refgov's Python initialise() solves that problem.
 */
#ifndef REFGOV_GOVERNOR_H
#define REFGOV_GOVERNOR_H

#ifdef __cplusplus
extern "C" {{
#endif

typedef {real} refgov_real;   /* {fields.lifting} lifting, --precision {s.precision} */

#define REFGOV_PRECISION "{s.precision}"
#define REFGOV_LIFTING "{fields.lifting}"
#define REFGOV_FINGERPRINT "{fields.fingerprint}"  /* the inputs */
#define REFGOV_SET_DIGEST "{fields.digest()}"  /* the set's rows */
#define REFGOV_NX {nx}     /* entries of x */
#define REFGOV_NV {nv}     /* entries of v */
#define REFGOV_ROWS {s.rows}
#define REFGOV_DIM {s.size}

/* One governor update: v = beta v_prev + kappa (v_nom - beta v_prev), kappa in [0, 1] as large
 * as the set allows on the whole segment. Returns
 *   1: v is admissible (kappa in [0, 1]);
 *   0: not even kappa = 0 was (v is then the fallback beta * v_prev and kappa = 0). Non-finite
 *      inputs also return 0 with kappa = 0 (v = 0 in a component where v_prev is not finite).
 * x, v_prev, v_nom are read only; v and kappa are written; v may not alias the inputs. */
int refgov_step(const refgov_real x[{nx}], const refgov_real v_prev[{nv}],
                const refgov_real v_nom[{nv}], refgov_real v[{nv}], refgov_real *kappa);

/* 1 when the pair (x, v) is admissible: the very test refgov_step applies to its answers. */
int refgov_is_admissible(const refgov_real x[{nx}], const refgov_real v[{nv}]);

#ifdef __cplusplus
}}
#endif

#endif /* REFGOV_GOVERNOR_H */
"""


def _lift_lines(s: _Settings, z: str, Z: str) -> list[str]:
    lines = []
    for j, row in enumerate(s.exponents):
        factors = [i for i, e in enumerate(row) for _ in range(int(e))]
        if not factors:
            lines.append(f"{Z}[{j}] = {s.lit(1.0)};")
        elif len(factors) == 1:
            lines.append(f"{Z}[{j}] = {z}[{factors[0]}];")
        else:
            lines.append(f"{Z}[{j}] = {z}[{factors[0]}] * {z}[{factors[1]}];")
    return lines


def _segment_lines(s: _Settings) -> list[str]:
    """B1 (linear) and B2 (quadratic) coefficients of Z(k) on their columns, as the kernel."""
    refs = set(s.reference_index)
    lines = []
    for q, j in enumerate(s.linear_columns):
        factors = [i for i, e in enumerate(s.exponents[j]) for _ in range(int(e))]
        if len(factors) == 1:
            lines.append(f"B1[{q}] = d[{factors[0]}];")
        else:
            a, b = factors
            terms = []
            if b in refs:
                terms.append(f"z[{a}] * d[{b}]")
            if a in refs:
                terms.append(f"d[{a}] * z[{b}]")
            lines.append(f"B1[{q}] = {' + '.join(terms)};")
    for q, j in enumerate(s.quadratic_columns):
        a, b = [i for i, e in enumerate(s.exponents[j]) for _ in range(int(e))]
        lines.append(f"B2[{q}] = d[{a}] * d[{b}];")
    return lines


def _dot(weights: str, values: Sequence[str]) -> str:
    return " + ".join(f"{weights}[{q}] * {v}" for q, v in enumerate(values))


def _norm(values: Sequence[str]) -> str:
    if not values:
        return "0"
    return "REFGOV_SQRT(" + " + ".join(f"{v} * {v}" for v in values) + ")"


def _moving(g: RowGroup) -> bool:
    return bool(g.linear or g.quadratic)


def _row_test(s: _Settings, width: int, values: str, indent: str) -> str:
    """C that fails (returns 0) when the stored row p is outside at the point ``values``."""
    lit = s.lit
    names = [f"{values}{q}" for q in range(width)]
    if s.tolerance > 0.0:
        # float64: the row may stay at its level (its value at kappa = 0 when positive)
        return (
            f"{indent}{{\n"
            f"{indent}    const refgov_real value = ({_dot('w', names)}) - refgov_h_check[p];\n"
            f"{indent}    if (!(value - REFGOV_MIN_ALLOWANCE <= {lit(0.0)})) {{\n"
            f"{indent}        const refgov_real level = refgov_max(({_dot('w', [f'y{q}' for q in range(width)])})"
            f" - refgov_h_check[p], {lit(0.0)});\n"
            f"{indent}        if (!(value - refgov_min(level + REFGOV_SLACK, REFGOV_TOL) <= {lit(0.0)}))\n"
            f"{indent}            return 0;\n"
            f"{indent}    }}\n"
            f"{indent}}}\n"
        )
    return (f"{indent}if (!(({_dot('w', names)}) - refgov_h_check[p] <= {lit(0.0)}))\n"
            f"{indent}    return 0;\n")


def _loads(prefix: str, array: str, columns: Sequence[int]) -> str:
    return " ".join(f"const refgov_real {prefix}{q} = {array}[{j}];" for q, j in enumerate(columns))


def _group_functions(s: _Settings, g: RowGroup, k: int) -> str:
    """The point test, the search and the final re-check of one group, as C functions."""
    width = len(g.columns)
    lit = s.lit
    levels = s.tolerance > 0.0
    z0_param = ", const refgov_real *Z0" if levels else ""
    y_loads = ("\n    " + _loads("y", "Z0", g.columns)) if levels else ""
    out = [f"""\
/* group {k}: rows [{g.start}, {g.stop}) on Z[{', '.join(map(str, g.columns))}] */
static int refgov_check_{k}(const refgov_real *Z{z0_param}, refgov_real bound)
{{
    {_loads('z', 'Z', g.columns)}{y_loads}
    const refgov_real *w = refgov_w + {g.offset};
    int p;
    for (p = {g.start}; p < {g.stop} && !(refgov_t[p] > bound); ++p, w += {width})
{_row_test(s, width, 'z', '        ')}    return 1;
}}
"""]
    z_names = [f"z{q}" for q in range(width)]
    r0 = _norm(z_names)
    if not _moving(g):
        out.append(f"""\
static int refgov_scan_{k}(const refgov_real *Z, unsigned char *slack)
{{
    {_loads('z', 'Z', g.columns)}
    const refgov_real bound = REFGOV_F * {r0} + REFGOV_SKIP_MARGIN;
    const refgov_real *w = refgov_w + {g.offset};
    int p;
    for (p = {g.start}; p < {g.stop} && !(refgov_t[p] > bound); ++p, w += {width}) {{
        const refgov_real s = {_dot('w', z_names)};
        if (!(s - refgov_h_check[p] <= REFGOV_TOL))
            return -1;
        slack[p] = refgov_slack_code(refgov_h_check[p] - s);
    }}
    return p;
}}
""")
        return "".join(out)
    l_index = [s.linear_columns.index(g.columns[q]) for q in g.linear]
    q_index = [s.quadratic_columns.index(g.columns[q]) for q in g.quadratic]
    l_loads = " ".join(f"const refgov_real l{q} = B1[{i}];" for q, i in zip(g.linear, l_index))
    q_loads = " ".join(f"const refgov_real q{q} = B2[{i}];" for q, i in zip(g.quadratic, q_index))
    r1 = _norm([f"l{q}" for q in g.linear])
    r2 = _norm([f"q{q}" for q in g.quadratic])
    b_expr = " + ".join(f"w[{q}] * l{q}" for q in g.linear) or lit(0.0)
    c_expr = " + ".join(f"w[{q}] * q{q}" for q in g.quadratic) or lit(0.0)
    a_expr = "s - refgov_h_search[p]" if s.float32 else "offset"
    search_bound = "REFGOV_F * (r0 + k * (r1 + k * r2)) + REFGOV_SKIP_MARGIN"
    out.append(f"""\
static int refgov_scan_{k}(int p, const refgov_real *Z, const refgov_real *B1, const refgov_real *B2,
                          unsigned char *slack, int check, refgov_real *kappa)
{{
    {_loads('z', 'Z', g.columns)}
    {l_loads}
    {q_loads}
    const refgov_real r0 = {r0}, r1 = {r1}, r2 = {r2};
    const refgov_real *w = refgov_w + {g.offset} + (p - {g.start}) * {width};
    (void)B1;
    (void)B2;
    refgov_real k = *kappa;
    refgov_real reach = REFGOV_REACH_FACTOR * k * (r1 + k * r2);
    refgov_real bound = check ? REFGOV_F * r0 + REFGOV_SKIP_MARGIN : {search_bound};
    for (; p < {g.stop} && !(refgov_t[p] > bound); ++p, w += {width}) {{
        const refgov_real s = {_dot('w', z_names)};
        const refgov_real offset = s - refgov_h_check[p];
        refgov_real a, root;
        if (check && !(offset <= REFGOV_TOL))
            return -1;
        slack[p] = refgov_slack_code(refgov_h_check[p] - s);
        a = refgov_min({a_expr}, {lit(0.0)});
        /* |b| <= r1, |c| <= r2 (unit rows): a row with -a > k (r1 + k r2) cannot cross before k */
        if (a + reach < {lit(0.0)})
            continue;
        root = refgov_root(a, {b_expr}, {c_expr});
        if (root < k) {{
            k = refgov_max(root, {lit(0.0)});
            reach = REFGOV_REACH_FACTOR * k * (r1 + k * r2);
            if (!check)
                bound = {search_bound};
        }}
    }}
    *kappa = k;
    return p;
}}
""")
    moving_columns = [g.columns[q] for q in g.linear]
    delta_loads = " ".join(f"const refgov_real e{q} = Z[{j}] - Z0[{j}];"
                           for q, j in enumerate(moving_columns))
    distance = _norm([f"e{q}" for q in range(len(moving_columns))])
    offset_literal = lit(s.distance_offsets[k])
    y_loads_recheck = ("\n    " + _loads("y", "Z0", g.columns)) if levels else ""
    out.append(f"""\
/* The final point: rows evaluated at kappa = 0 only when their stored slack is within reach. */
static int refgov_recheck_{k}(const refgov_real *Z, const refgov_real *Z0,
                             const unsigned char *slack, int next)
{{
    {_loads('z', 'Z', g.columns)}{y_loads_recheck}
    {delta_loads}
    const refgov_real bound = REFGOV_F * {r0} + REFGOV_SKIP_MARGIN;
    const int reach = refgov_reach_code(REFGOV_F2 * {distance} + {offset_literal} + REFGOV_SKIP_MARGIN);
    const refgov_real *w = refgov_w + {g.offset};
    int p;
    for (p = {g.start}; p < next; ++p, w += {width}) {{
        if (slack[p] > reach) /* the slack's code above the distance's: it holds */
            continue;
{_row_test(s, width, 'z', '        ')}    }}
    for (; p < {g.stop} && !(refgov_t[p] > bound); ++p, w += {width})
{_row_test(s, width, 'z', '        ')}    return 1;
}}
""")
    return "".join(out)


def _indent(lines: Sequence[str], spaces: int = 4) -> str:
    pad = " " * spaces
    return "\n".join(pad + line.replace("\n", "\n" + pad) for line in lines)


def _source(s: _Settings, table_text: str, has_search: bool, has_box: bool) -> str:
    lit = s.lit
    nx, nv = len(s.state_index), len(s.reference_index)
    sqrt = "__builtin_sqrtf" if s.float32 else "__builtin_sqrt"
    libm_sqrt = "sqrtf" if s.float32 else "sqrt"
    c1, c2 = max(len(s.linear_columns), 1), max(len(s.quadratic_columns), 1)
    G = len(s.groups)
    levels = s.tolerance > 0.0
    z0_arg = ", Z0" if levels else ""
    group_text = "".join(_group_functions(s, g, k) for k, g in enumerate(s.groups))
    phase1, phase2, recheck = [], [], []
    for k, g in enumerate(s.groups):
        if _moving(g):
            phase1.append(f"if ((next[{k}] = refgov_scan_{k}({g.start}, Z0, B1, B2, slack, 1, &k)) < 0)\n"
                          "    return refgov_fallback(v_base, v, kappa);")
            phase2.append(f"next[{k}] = refgov_scan_{k}(next[{k}], Z0, B1, B2, slack, 0, &k);")
            recheck.append(f"if (!refgov_recheck_{k}(Z, Z0, slack, next[{k}]))\n    return 0;")
        else:
            phase1.append(f"if (refgov_scan_{k}(Z0, slack) < 0)\n"
                          "    return refgov_fallback(v_base, v, kappa);")
    point_checks = [
        f"if (!refgov_check_{k}(Z{z0_arg}, REFGOV_F * {_norm([f'Z[{j}]' for j in g.columns])}"
        " + REFGOV_SKIP_MARGIN))\n    return 0;"
        for k, g in enumerate(s.groups)]
    box = ""
    if has_box:
        box = f"""\
static int refgov_in_box(const refgov_real z[{s.n}])
{{
    int i;
    for (i = 0; i < {s.n}; ++i)
        if (!(z[i] >= refgov_box_lower[i] && z[i] <= refgov_box_upper[i]))
            return 0;
    return 1;
}}

"""
    box_test = "    if (!refgov_in_box(z))\n        return 0;\n" if has_box else ""
    step_box_test = ("    if (!refgov_in_box(z))\n        return refgov_fallback(v_base, v, kappa);\n"
                     if has_box else "")
    search_alias = "" if has_search else "#define refgov_h_search refgov_h_check\n"
    compose = [f"z[{i}] = x[{q}];" for q, i in enumerate(s.state_index)] + [
        f"z[{i}] = v_base[{q}];" for q, i in enumerate(s.reference_index)] + [
        f"d[{i}] = {lit(0.0)};" for i in s.state_index] + [
        f"d[{i}] = direction[{q}];" for q, i in enumerate(s.reference_index)]
    compose_point = [f"z[{i}] = x[{q}];" for q, i in enumerate(s.state_index)] + [
        f"z[{i}] = v[{q}];" for q, i in enumerate(s.reference_index)]
    final_references = [f"z[{i}] = v[{q}];" for q, i in enumerate(s.reference_index)]
    decay = ", ".join(lit(b) for b in s.decay)
    admissible_levels = f"    refgov_real Z0[{s.size}];\n" if levels else ""
    admissible_lift = (_indent(_lift_lines(s, "z", "Z0")) + "\n") if levels else ""
    doc = textwrap.dedent(f"""\
    /* {SOURCE_NAME}: refgov's reference governor as C99 (generated; see {HEADER_NAME}).
     *
     * Each step (refgov.core.governors._numba_kernels, with a static slack cache):
     *   1. v_base = beta v_prev, d = v_nom - v_base; Z(k) = lift(z(x, v_base + k d))
     *      = Z0 + k B1 + k^2 B2 (only the reference coordinates move).
     *   2. kappa = 0: every row the cache cannot rule out must hold (else: the fallback).
     *   3. kappa = the first crossing over the rows that may cross before it (each row a
     *      quadratic in k, held at max(its value at k = 0, 0)); closed-form roots.
     *   4. the real lifted point at kappa is checked; round-off shrinks kappa geometrically.
     * Rows are grouped by the lifted coordinates P they use and sorted by their threshold t;
     * a row with t > ||Z_P|| (+ margin) holds by Cauchy-Schwarz and is not evaluated. Step 4
     * re-evaluates a row only if its slack at kappa = 0 (stored as an 8-bit code of a lower
     * bound) is within the distance the point moved. Bounds: refgov.export.rounding.
     */
    """)
    e0 = rounding.SLACK_CODE_LOWEST_EXPONENT
    low = float(rounding.slack_code_value(1))
    high = float(rounding.slack_code_value(rounding.SLACK_CODE_MAX))
    offset, code_max = rounding.SLACK_CODE_OFFSET, rounding.SLACK_CODE_MAX
    return f"""\
{doc}#include "{HEADER_NAME}"

#include <math.h>

#if defined(__GNUC__) || defined(__clang__)
#define REFGOV_SQRT(value) {sqrt}(value) /* one instruction with -fno-math-errno */
#else
#define REFGOV_SQRT(value) {libm_sqrt}(value)
#endif

#define REFGOV_TOL {lit(s.tolerance)}                /* admissible: H_i Z - h_i <= tol */
#define REFGOV_SLACK {lit(s.slack)}              /* round-off allowance of the final check */
#define REFGOV_MIN_ALLOWANCE {lit(min(s.slack, s.tolerance))}
#define REFGOV_SKIP_MARGIN {lit(s.skip_margin)}        /* a skipped row: t > F ||Z_P|| + margin */
#define REFGOV_F {lit(s.radius_factor)}                  /* radius factor (rounding, float32) */
#define REFGOV_F2 {lit(s.distance_factor)}                 /* distance factor (rounding, float32) */
#define REFGOV_SHRINK_START {lit(s.shrink_start)}
#define REFGOV_REACH_FACTOR {lit(1.0 + 2.0 ** -10)}   /* covers the rounding of |b|, |c| <= r1, r2 */
#define REFGOV_NO_ROOT {lit(2.0)}              /* no crossing in [0, 1] */
#define REFGOV_GROUPS {G}

{table_text}{search_alias}static const refgov_real refgov_decay[{nv}] = {{ {decay} }};

static refgov_real refgov_max(refgov_real a, refgov_real b) {{ return b > a ? b : a; }}
static refgov_real refgov_min(refgov_real a, refgov_real b) {{ return b < a ? b : a; }}
static int refgov_finite(refgov_real a) {{ return a - a == {lit(0.0)}; }} /* false for inf, NaN */

/* Slack codes (refgov.export.rounding, step 6): a float32's bits >> 19 (sign, exponent and 4
 * fraction bits) less REFGOV_SLACK_CODE_OFFSET, in 8 bits; code c >= 1 stands for the slack
 * 2^({e0} + c / 16) (1 + (c % 16) / 16), from {low:g} to {high:g}; code 0 for nothing known.
 * IEEE-754 binary32 float and a 32-bit unsigned int are assumed (the typedef fails otherwise). */
#define REFGOV_SLACK_CODE_OFFSET {offset}
typedef char refgov_float_has_32_bits[sizeof(float) == sizeof(unsigned int) ? 1 : -1];

/* A lower bound of the slack y: one code below y's truncated bits; 0 for y <= 0 and for y too
 * small to code. The sign bit is flipped first, so that every y <= 0 comes out below 0. */
static unsigned char refgov_slack_code(refgov_real y)
{{
    union {{ float f; unsigned int u; }} bits;
    int code;
    bits.f = (float)y;
    code = (int)((bits.u ^ 0x80000000u) >> 19) - (0x1000 + REFGOV_SLACK_CODE_OFFSET + 1);
    code = code > 0 ? code : 0; /* two clamps in this order: one usat on the Cortex-M */
    code = code < {code_max} ? code : {code_max};
    return (unsigned char)code;
}}

/* The code of a distance d >= 0: a row whose slack code exceeds it has a slack above d. */
static int refgov_reach_code(refgov_real d)
{{
    union {{ float f; unsigned int u; }} bits;
    int code;
    bits.f = (float)d;
    code = (int)(bits.u >> 19) - REFGOV_SLACK_CODE_OFFSET;
    code = code > 0 ? code : 0;
    return code < {code_max} ? code : {code_max};
}}

/* Smallest root in [0, 1] of a + b k + c k^2 (a <= 0), else REFGOV_NO_ROOT (numba kernel). */
static refgov_real refgov_root(refgov_real a, refgov_real b, refgov_real c)
{{
    refgov_real discriminant, root_of_discriminant;
    if (a + refgov_max(b, {lit(0.0)}) + refgov_max(c, {lit(0.0)}) <= {lit(0.0)})
        return REFGOV_NO_ROOT;
    discriminant = b * b - {lit(4.0)} * a * c;
    root_of_discriminant = REFGOV_SQRT(refgov_max(discriminant, {lit(0.0)}));
    if (b > {lit(0.0)}) {{
        if (discriminant >= {lit(0.0)})
            return -{lit(2.0)} * a / (b + root_of_discriminant);
        return REFGOV_NO_ROOT;
    }}
    if (c > {lit(0.0)})
        return (root_of_discriminant - b) / ({lit(2.0)} * c);
    return REFGOV_NO_ROOT;
}}

{box}{group_text}
/* The point test: z in the box (float32), then every row not ruled out by its group's radius. */
static int refgov_point(const refgov_real z[{s.n}]{', const refgov_real *Z0' if levels else ''})
{{
    refgov_real Z[{s.size}];
{box_test}{_indent(_lift_lines(s, "z", "Z"))}
{_indent(point_checks)}
    return 1;
}}

/* The point test at the final point, reusing the slacks stored at kappa = 0. */
static int refgov_final(const refgov_real z[{s.n}], const refgov_real *Z0,
                        const unsigned char *slack, const int *next)
{{
    refgov_real Z[{s.size}];
{box_test}{_indent(_lift_lines(s, "z", "Z"))}
{_indent(recheck) if recheck else '    (void)Z0; (void)slack; (void)next;'}
    return 1;
}}

static int refgov_fallback(const refgov_real v_base[{nv}], refgov_real v[{nv}], refgov_real *kappa)
{{
    int s;
    for (s = 0; s < {nv}; ++s)
        v[s] = v_base[s];
    *kappa = {lit(0.0)};
    return 0;
}}

int refgov_step(const refgov_real x[{nx}], const refgov_real v_prev[{nv}],
                const refgov_real v_nom[{nv}], refgov_real v[{nv}], refgov_real *kappa)
{{
    refgov_real z[{s.n}], d[{s.n}], v_base[{nv}], direction[{nv}];
    refgov_real Z0[{s.size}], B1[{c1}], B2[{c2}];
    refgov_real k, shrink;
    unsigned char slack[REFGOV_ROWS];
    int next[REFGOV_GROUPS], i, s, moving = 0, finite = 1, previous_finite = 1;

    for (i = 0; i < {nx}; ++i)
        finite &= refgov_finite(x[i]);
    for (s = 0; s < {nv}; ++s) {{
        previous_finite &= refgov_finite(v_prev[s]);
        finite &= refgov_finite(v_nom[s]);
    }}
    if (!finite || !previous_finite) {{
        for (s = 0; s < {nv}; ++s)
            v_base[s] = refgov_finite(v_prev[s]) ? refgov_decay[s] * v_prev[s] : {lit(0.0)};
        return refgov_fallback(v_base, v, kappa);
    }}
    for (s = 0; s < {nv}; ++s) {{
        v_base[s] = refgov_decay[s] * v_prev[s];
        direction[s] = v_nom[s] - v_base[s];
        if (direction[s] != {lit(0.0)})
            moving = 1;
    }}
{_indent(compose)}
{step_box_test}
    /* 1. Z(k) = Z0 + k B1 + k^2 B2 */
{_indent(_lift_lines(s, "z", "Z0"))}
{_indent(_segment_lines(s))}
    (void)next;

    /* 2. kappa = 0 must be admissible; the same pass starts the crossing search */
    k = {lit(1.0)};
{_indent(phase1)}
    if (!moving) {{
        for (s = 0; s < {nv}; ++s)
            v[s] = v_base[s] + direction[s];
        *kappa = {lit(1.0)};
        return 1;
    }}

    /* 3. grow each group while an unseen row could still cross before kappa */
{_indent(phase2) if phase2 else '    (void)0;'}

    /* 4. check the real lifted point; shrink kappa on round-off */
    shrink = REFGOV_SHRINK_START;
    while (k > {lit(0.0)}) {{
        for (s = 0; s < {nv}; ++s)
            v[s] = k == {lit(1.0)} ? v_base[s] + direction[s] : v_base[s] + k * direction[s];
{_indent(final_references, 8)}
        if (refgov_final(z, Z0, slack, next))
            break;
        k = shrink < {lit(0.5)} ? k * ({lit(1.0)} - shrink) : {lit(0.0)};
        shrink *= {lit(2.0)};
    }}
    if (k <= {lit(0.0)}) {{
        k = {lit(0.0)};
        for (s = 0; s < {nv}; ++s)
            v[s] = v_base[s];
    }}
    *kappa = k;
    return 1;
}}

int refgov_is_admissible(const refgov_real x[{nx}], const refgov_real v[{nv}])
{{
    refgov_real z[{s.n}];
{admissible_levels}    int i, s;
    for (i = 0; i < {nx}; ++i)
        if (!refgov_finite(x[i]))
            return 0;
    for (s = 0; s < {nv}; ++s)
        if (!refgov_finite(v[s]))
            return 0;
{_indent(compose_point)}
{admissible_lift}    return refgov_point(z{z0_arg});
}}
"""
