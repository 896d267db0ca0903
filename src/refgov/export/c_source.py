"""The C text of the exported governor: the templates under ``c/templates/`` filled from a set's settings.

:func:`header_text` and :func:`source_text` give ``refgov_governor.h`` and ``refgov_governor.c``
for the settings :func:`refgov.export.c.generate_c` derives from a set (:class:`_Settings`: the
precision, the row groups, the tolerances and the rounding factors). The fixed C lives in the
template files (``refgov_governor.h.in``, ``refgov_governor.c.in`` and one per per-group
function), filled with :class:`string.Template`; the code that varies with the set (the lifting,
the segment's coefficients, the row tests, the phases of the step) is written here, line by
line, and each literal is the shortest decimal that converts exactly (:func:`_literal`).
"""

from __future__ import annotations

import functools
import math
import string
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.export import rounding
from refgov.export.fields import ExportSet

__all__ = ["HEADER_NAME", "SOURCE_NAME", "RowGroup", "header_text", "source_text"]

HEADER_NAME = "refgov_governor.h"
SOURCE_NAME = "refgov_governor.c"


@functools.cache
def _template(name: str) -> string.Template:
    """The template ``c/templates/<name>`` (package data)."""
    path = resources.files("refgov.export") / "c" / "templates" / name
    return string.Template(path.read_text(encoding="utf-8"))


def _fill(name: str, **values: object) -> str:
    return _template(name).substitute({key: str(value) for key, value in values.items()})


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
    weighting
        float32: the upper-triangular ``L`` of the group's radius ``||L Z_P||`` (rounding.py,
        step 5b), or None for ``||Z_P||``.
    """

    columns: tuple[int, ...]
    start: int
    stop: int
    offset: int
    linear: tuple[int, ...]
    quadratic: tuple[int, ...]
    weighting: tuple[tuple[float, ...], ...] | None = None

    @property
    def rows(self) -> int:
        """Number of rows."""
        return self.stop - self.start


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


def header_text(fields: ExportSet, s: _Settings, real: str) -> str:
    """``refgov_governor.h`` for the set ``fields`` under the settings ``s``.

    Parameters
    ----------
    fields : ExportSet
        The exported set (names, lifting, sample time, digests).
    s : _Settings
        The export's settings (rows, precision, index maps).
    real : str
        The C type of ``refgov_real`` (``"float"`` or ``"double"``).

    Returns
    -------
    str
    """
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
    from refgov.export.provenance import provenance_comment

    return _fill("refgov_governor.h.in", header_name=HEADER_NAME, lifting=fields.lifting, rows=s.rows,
                 size=s.size, fingerprint=fields.fingerprint, digest=fields.digest(), sound=sound,
                 provenance=provenance_comment(fields.provenance),
                 state=state, refs=refs, period=period, nv=nv, nx=nx, real=real, precision=s.precision)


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


def _weighted_terms(s: _Settings, g: RowGroup, names: dict[int, str]) -> list[str]:
    """``(L v)_a`` for the vector with ``names[q]`` at position ``q`` of the group (0 elsewhere)."""
    assert g.weighting is not None
    out = []
    for a, row in enumerate(g.weighting):
        terms = [f"{s.lit(row[q])} * {names[q]}" for q in sorted(names) if q >= a and row[q] != 0.0]
        if terms:
            out.append(" + ".join(terms))
    return out


def _weighted_norm(s: _Settings, g: RowGroup, names: dict[int, str], prefix: str) -> tuple[str, str]:
    """Statements and the C expression of ``||L v||`` (``"0"`` when ``v`` has no entries)."""
    terms = _weighted_terms(s, g, names)
    if not terms:
        return "", s.lit(0.0)
    lines = " ".join(f"const refgov_real {prefix}{a} = {t};" for a, t in enumerate(terms))
    return lines, _norm([f"{prefix}{a}" for a in range(len(terms))])


def _radius_function(s: _Settings, g: RowGroup, k: int) -> str:
    """``refgov_radius_k(Z)``: the group's weighted radius ``||L Z_P||`` (rounding.py, step 5b)."""
    lines, norm = _weighted_norm(s, g, {q: f"z{q}" for q in range(len(g.columns))}, "y")
    return (f"/* group {k}: ||L Z_P||, the radius its thresholds are for (rounding.py, step 5b) */\n"
            f"static refgov_real refgov_radius_{k}(const refgov_real *Z)\n{{\n"
            f"    {_loads('z', 'Z', g.columns)}\n    {lines}\n    return {norm};\n}}\n")


def _radius(g: RowGroup, k: int, Z: str, names: Sequence[str]) -> str:
    """The C expression of the group's radius at the lifted point ``Z`` (loaded as ``names``)."""
    return f"refgov_radius_{k}({Z})" if g.weighting is not None else _norm(names)


def _group_functions(s: _Settings, g: RowGroup, k: int) -> str:
    """The point test, the search and the final re-check of one group, as C functions."""
    width = len(g.columns)
    lit = s.lit
    levels = s.tolerance > 0.0
    z_loads = _loads("z", "Z", g.columns)
    y_loads = ("\n    " + _loads("y", "Z0", g.columns)) if levels else ""
    row_test = _row_test(s, width, "z", "        ")
    where = dict(k=k, start=g.start, stop=g.stop, offset=g.offset, width=width, z_loads=z_loads)
    out = [_radius_function(s, g, k)] if g.weighting is not None else []
    out += [_fill("group_check.c.in", **where, columns=", ".join(map(str, g.columns)),
                 z0_param=", const refgov_real *Z0" if levels else "", y_loads=y_loads, row_test=row_test)]
    z_names = [f"z{q}" for q in range(width)]
    r0 = _radius(g, k, "Z", z_names)
    if not _moving(g):
        out.append(_fill("group_scan_fixed.c.in", **where, r0=r0, dot=_dot("w", z_names)))
        return "".join(out)
    l_index = [s.linear_columns.index(g.columns[q]) for q in g.linear]
    q_index = [s.quadratic_columns.index(g.columns[q]) for q in g.quadratic]
    search_bound = "REFGOV_F * (r0 + k * (r1 + k * r2)) + REFGOV_SKIP_MARGIN"
    weighted = ""
    if g.weighting is not None:
        # the search's radius in the weighted norm too: ||L Z(k)|| <= ||L Z0|| + k ||L B1|| + k^2 ||L B2||
        l_lines, w1 = _weighted_norm(s, g, {q: f"l{q}" for q in g.linear}, "a")
        q_lines, w2 = _weighted_norm(s, g, {q: f"q{q}" for q in g.quadratic}, "c")
        weighted = f"    {l_lines} {q_lines}\n    const refgov_real w1 = {w1}, w2 = {w2};\n"
        search_bound = "REFGOV_F * (r0 + k * (w1 + k * w2)) + REFGOV_SKIP_MARGIN"
    out.append(_fill(
        "group_scan_moving.c.in", **where, r0=r0, dot=_dot("w", z_names), zero=lit(0.0), weighted=weighted,
        l_loads=" ".join(f"const refgov_real l{q} = B1[{i}];" for q, i in zip(g.linear, l_index)),
        q_loads=" ".join(f"const refgov_real q{q} = B2[{i}];" for q, i in zip(g.quadratic, q_index)),
        r1=_norm([f"l{q}" for q in g.linear]),
        r2=_norm([f"q{q}" for q in g.quadratic]),
        b_expr=" + ".join(f"w[{q}] * l{q}" for q in g.linear) or lit(0.0),
        c_expr=" + ".join(f"w[{q}] * q{q}" for q in g.quadratic) or lit(0.0),
        a_expr="s - refgov_h_search[p]" if s.float32 else "offset",
        search_bound=search_bound))
    moving_columns = [g.columns[q] for q in g.linear]
    out.append(_fill(
        "group_recheck.c.in", **where, r0=r0, y_loads=y_loads, row_test=row_test,
        delta_loads=" ".join(f"const refgov_real e{q} = Z[{j}] - Z0[{j}];"
                             for q, j in enumerate(moving_columns)),
        distance=_norm([f"e{q}" for q in range(len(moving_columns))]),
        offset_literal=lit(s.distance_offsets[k])))
    return "".join(out)


def _indent(lines: Sequence[str], spaces: int = 4) -> str:
    pad = " " * spaces
    return "\n".join(pad + line.replace("\n", "\n" + pad) for line in lines)


def source_text(s: _Settings, table_text: str, has_search: bool, has_box: bool) -> str:
    """``refgov_governor.c``: the tables ``table_text`` and the step for the settings ``s``.

    Parameters
    ----------
    s : _Settings
        The export's settings (groups, constants, precision).
    table_text : str
        The C text of the constant tables.
    has_search : bool
        The tables hold search bounds ``refgov_h_search`` apart from the check bounds.
    has_box : bool
        They hold the box ``refgov_box_lower/upper``, checked first (float32).

    Returns
    -------
    str
    """
    lit = s.lit
    nx, nv = len(s.state_index), len(s.reference_index)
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
        f"if (!refgov_check_{k}(Z{z0_arg}, REFGOV_F * {_radius(g, k, 'Z', [f'Z[{j}]' for j in g.columns])}"
        " + REFGOV_SKIP_MARGIN))\n    return 0;"
        for k, g in enumerate(s.groups)]
    compose = [f"z[{i}] = x[{q}];" for q, i in enumerate(s.state_index)] + [
        f"z[{i}] = v_base[{q}];" for q, i in enumerate(s.reference_index)] + [
        f"d[{i}] = {lit(0.0)};" for i in s.state_index] + [
        f"d[{i}] = direction[{q}];" for q, i in enumerate(s.reference_index)]
    compose_point = [f"z[{i}] = x[{q}];" for q, i in enumerate(s.state_index)] + [
        f"z[{i}] = v[{q}];" for q, i in enumerate(s.reference_index)]
    final_references = [f"z[{i}] = v[{q}];" for q, i in enumerate(s.reference_index)]
    return _fill(
        "refgov_governor.c.in",
        header_name=HEADER_NAME, source_name=SOURCE_NAME, nx=nx, nv=nv, n=s.n, size=s.size,
        c1=max(len(s.linear_columns), 1), c2=max(len(s.quadratic_columns), 1),
        sqrt="__builtin_sqrtf" if s.float32 else "__builtin_sqrt",
        libm_sqrt="sqrtf" if s.float32 else "sqrt",
        tolerance=lit(s.tolerance), slack=lit(s.slack), min_allowance=lit(min(s.slack, s.tolerance)),
        skip_margin=lit(s.skip_margin), radius_factor=lit(s.radius_factor),
        distance_factor=lit(s.distance_factor), shrink_start=lit(s.shrink_start),
        reach_factor=lit(1.0 + 2.0 ** -10),
        zero=lit(0.0), half=lit(0.5), one=lit(1.0), two=lit(2.0), four=lit(4.0),
        groups=len(s.groups), tables=table_text,
        search_alias="" if has_search else "#define refgov_h_search refgov_h_check\n",
        decay=", ".join(lit(b) for b in s.decay),
        e0=rounding.SLACK_CODE_LOWEST_EXPONENT,
        low=f"{float(rounding.slack_code_value(1)):g}",
        high=f"{float(rounding.slack_code_value(rounding.SLACK_CODE_MAX)):g}",
        code_offset=rounding.SLACK_CODE_OFFSET, code_max=rounding.SLACK_CODE_MAX,
        box=_fill("box.c.in", n=s.n) if has_box else "",
        group_text=group_text,
        z0_param=", const refgov_real *Z0" if levels else "",
        z0_arg=z0_arg,
        box_test="    if (!refgov_in_box(z))\n        return 0;\n" if has_box else "",
        step_box_test=("    if (!refgov_in_box(z))\n        return refgov_fallback(v_base, v, kappa);\n"
                       if has_box else ""),
        lift_Z=_indent(_lift_lines(s, "z", "Z")),
        lift_Z0=_indent(_lift_lines(s, "z", "Z0")),
        segment=_indent(_segment_lines(s)),
        point_checks=_indent(point_checks),
        recheck=_indent(recheck) if recheck else "    (void)Z0; (void)slack; (void)next;",
        phase1=_indent(phase1),
        phase2=_indent(phase2) if phase2 else "    (void)0;",
        compose=_indent(compose),
        final_references=_indent(final_references, 8),
        compose_point=_indent(compose_point),
        admissible_levels=f"    refgov_real Z0[{s.size}];\n" if levels else "",
        admissible_lift=(_indent(_lift_lines(s, "z", "Z0")) + "\n") if levels else "",
    )
