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
- float32: a group with at least :data:`WEIGHTING_MIN_ROWS_PER_COLUMN` rows per coordinate
  measures the radius as ``||L Z_P||`` (``L^T L = sum_i H_i H_i^T / h_i^2``, the polytope's
  shape) with thresholds ``h_i / ||L^-T H_i||`` (:mod:`refgov.export.rounding`, step 5b): the
  ellipsoid skips about three quarters of the rows the ball evaluated, same answers.

``float64`` reproduces the Python governor (``constants.MEMBERSHIP_TOL``, the level rule, the
round-off allowance). ``float32`` is sound in exact arithmetic: rows are compared with bounds
tightened by the rigorous error bound of :mod:`refgov.export.rounding`, the box of the design
coordinates is checked first, and the thresholds and radii are rounded so that a skipped row
provably holds.

This module derives the tables and settings from a set and writes the files; the C text itself
is :mod:`refgov.export.c_source`, from the templates under ``c/templates/``.
"""

from __future__ import annotations

import hashlib
import json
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
from refgov.export.c_source import (
    HEADER_NAME,
    SOURCE_NAME,
    RowGroup,
    _literal,
    _Settings,
    header_text,
    source_text,
)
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
MANIFEST_NAME = "manifest.json"

#: More sparsity patterns than this are merged into one dense group (code size stays bounded);
#: the compiled Python step groups its rows the same way (``_quadratic.row_groups``).
MAX_GROUPS = _quadratic.MAX_ROW_GROUPS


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
    """Rows by sparsity pattern, largest groups first; excess patterns merged into one; each
    group's rows in index order (the caller sorts them by its thresholds)."""
    return _quadratic.row_groups(H, np.zeros(H.shape[0]))


#: A group gets a weighted radius (rounding.py, step 5b) only with this many rows per column:
#: below it the rows do not outline a body whose shape is worth a matrix.
WEIGHTING_MIN_ROWS_PER_COLUMN = 4


def _weighting(rows: np.ndarray, bounds: np.ndarray) -> np.ndarray | None:
    """``L``, float32 upper triangular with ``L^T L = Q = sum_i (H_i / h_i)(H_i / h_i)^T``, or None.

    ``{Z : Z^T Q Z <= 1}`` follows the group's polytope ``{H_i Z <= h_i}`` far better than a
    ball, so ``||L Z_P||`` skips many more rows than ``||Z_P||``. Any invertible ``L`` is sound
    (its exact float32 values are what the thresholds use), so only reproducibility matters
    here: the sums are ``math.fsum`` (correctly rounded) and the Cholesky factor is written out
    in plain float64 operations in a fixed order, not LAPACK's, whose blocking depends on the
    BLAS build; the exported bytes stay the same everywhere. None for small groups, for a bound
    ``h_i <= 0`` and for a factor whose pivot is not clearly positive.
    """
    import math

    count, width = rows.shape
    if width < 2 or count < WEIGHTING_MIN_ROWS_PER_COLUMN * width or not np.all(bounds > 0.0):
        return None
    scaled = [[float(v) / float(b) for v in row] for row, b in zip(rows, bounds)]
    Q = [[math.fsum(r[a] * r[c] for r in scaled) for c in range(width)] for a in range(width)]
    U = [[0.0] * width for _ in range(width)]
    largest = max(Q[a][a] for a in range(width))
    for a in range(width):
        pivot = Q[a][a] - math.fsum(U[c][a] * U[c][a] for c in range(a))
        if not pivot > 1e-9 * largest:
            return None
        U[a][a] = math.sqrt(pivot)
        for c in range(a + 1, width):
            U[a][c] = (Q[a][c] - math.fsum(U[e][a] * U[e][c] for e in range(a))) / U[a][a]
    return np.array(U, dtype=np.float32)


def _round_f32_down_array(values: Sequence[Fraction]) -> np.ndarray:
    return np.array([rounding.round_down_f32(v) for v in values], dtype=np.float32)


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
    box_lower = box_upper = magnitudes = None
    if float32:
        try:
            box_lower, box_upper = rounding.outward_box_f32(fields.box_lower, fields.box_upper)
        except ValueError as exc:  # a box beyond float32's range (a hostile --sets file)
            raise ConfigError(f"set: its box holds {exc}; export it with --precision float64") from None
        magnitudes = rounding.monomial_magnitudes(exponents, box_lower, box_upper)
        thresholds_all = rounding.skip_thresholds(H, h)
    else:
        thresholds_all = h.copy()  # unit rows, reference point 0: the slack is h

    order: list[int] = []
    groups: list[RowGroup] = []
    offset = 0
    for columns, rows in _group_rows(H):
        weighting = None
        if float32 and magnitudes is not None:
            weighting = _weighting(H[rows][:, list(columns)], h[rows])
        if weighting is not None and magnitudes is not None:
            # the radius ||L Z_P|| (rounding.py, step 5b): thresholds of the weighted norm
            L_full = np.zeros((len(columns), size))
            L_full[:, list(columns)] = weighting
            e = rounding.row_error_bounds(L_full, L_full.astype(np.float32), [columns] * len(columns),
                                          list(degrees), magnitudes)
            thresholds_all[rows] = rounding.weighted_skip_thresholds(
                rounding.weighted_norms_squared(weighting, H[rows][:, list(columns)]), h[rows], sum(e))
        rows_sorted = sorted(rows, key=lambda i: (float(thresholds_all[i]), i))
        start = len(order)
        order.extend(rows_sorted)
        groups.append(RowGroup(
            columns=columns, start=start, stop=len(order), offset=offset,
            linear=tuple(q for q, j in enumerate(columns) if j in linear_columns),
            quadratic=tuple(q for q, j in enumerate(columns) if j in quadratic_columns),
            weighting=None if weighting is None else tuple(tuple(float(x) for x in r) for r in weighting),
        ))
        offset += len(columns) * len(rows)
    order_array = np.array(order, dtype=int)
    H_stored, h_stored = H[order_array], h[order_array]
    thresholds = thresholds_all[order_array]
    coded = [g.columns for g in groups for _ in range(g.rows)]

    dtype = np.float32 if float32 else np.float64
    weights = np.concatenate([H_stored[g.start : g.stop][:, list(g.columns)].reshape(-1)
                              for g in groups]).astype(dtype)
    errors = np.zeros(m)
    if float32 and magnitudes is not None:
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

    header = header_text(fields, settings, real)
    source = source_text(settings, table_text, h_search is not None, box_lower is not None)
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
        **({} if fields.provenance is None else
           {key: value for key, value in fields.provenance.items() if key != "sample_time_s"}),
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

    Parameters
    ----------
    export : CExport
        What :func:`generate_c` returned.
    out_dir : str or pathlib.Path
        The folder of the three files.

    Returns
    -------
    dict of str to pathlib.Path
        Each file's name and where it was written.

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
