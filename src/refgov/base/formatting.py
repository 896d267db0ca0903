"""Numbers in printed tables: one formatter, so that none shows ``-0``.

A value that rounds to zero in the table's format (``-1e-15`` as ``{:.3f}``, or ``-0.0``) is
printed without its sign: ``-0.000`` reads as a (tiny) violation where there is none. Files
that keep values exactly (``flights.csv``, ``sweep.csv``, ``summary.json``) are not formatted
here.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["format_cell", "markdown_table"]

_NEGATIVE_ZERO = re.compile(r"^-(?=[0.]*(?:e[+-]?\d+)?$)")


def format_cell(value: Any, spec: str = "{:.3g}", missing: str = "-", zero_within: float = 0.0) -> str:
    """``spec.format(value)`` for a table, ``missing`` for None, never a signed zero.

    Parameters
    ----------
    value
        A number, None, or anything ``spec`` formats (then returned as formatted).
    spec
        A :meth:`str.format` pattern with one field.
    missing
        The text for None.
    zero_within
        A number with ``|value| <= zero_within`` is printed as 0: a margin of ``-4e-13`` deg is
        round-off at the boundary (within the violation tolerance), not a violation.

    Returns
    -------
    str
        The formatted value; ``"-0"``, ``"-0.000"`` or ``"-0e+00"`` lose their minus sign.
    """
    if value is None:
        return missing
    if zero_within and isinstance(value, (int, float)) and abs(value) <= zero_within:
        value = 0.0
    text = spec.format(value)
    return _NEGATIVE_ZERO.sub("", text)


def markdown_table(lead: Sequence[tuple[str, str]], columns: Sequence[tuple[str, str, str]],
                   rows: Iterable[Mapping[str, Any]]) -> str:
    """A Markdown table: ``lead`` columns as they are, then ``columns`` through :func:`format_cell`.

    Parameters
    ----------
    lead : sequence of (key, heading)
        Columns printed with ``str``.
    columns : sequence of (key, heading, format)
        Numeric columns; a missing key prints as ``-``.
    rows : iterable of mapping

    Returns
    -------
    str
    """
    head = "| " + " | ".join(h for _, h in lead) + " | " + " | ".join(c[1] for c in columns) + " |"
    lines = [head, "|" + "---|" * (len(lead) + len(columns))]
    for r in rows:
        cells = [format_cell(r.get(key), fmt) for key, _, fmt in columns]
        lines.append("| " + " | ".join(str(r[key]) for key, _ in lead) + " | " + " | ".join(cells) + " |")
    return "\n".join(lines)
