"""A campaign's files: ``flights.csv`` (one row per flight) and the numbers of ``summary.json``.

Numbers are written with 17 significant digits (``repr``), so a row read back is the row that was
journaled, bit for bit; NaN is ``nan`` and an empty text column is empty.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from refgov.jobs.campaign.flight import STRING_COLUMNS, TABLE_COLUMNS
from refgov.base.errors import ConfigError
from refgov.io.inputs import read_text
from refgov.io.results import write_text_atomic

__all__ = ["WORST_FLIGHTS", "read_flights", "row_from_journal", "summarise", "write_flights"]

#: How many of the worst flights ``summary.json`` lists.
WORST_FLIGHTS: int = 10
#: How many refused flight ids ``summary.json`` lists (the count is always complete).
LISTED_REFUSALS: int = 100


def _format(column: str, value: Any) -> str:
    if column in STRING_COLUMNS:
        return "" if value is None else str(value)
    if value is None:
        return "nan"
    return repr(float(value))


def write_flights(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]]) -> Any:
    """Write ``flights.csv`` (header :data:`refgov.jobs.campaign.flight.TABLE_COLUMNS`), atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TABLE_COLUMNS)
    for row in rows:
        writer.writerow([_format(c, row.get(c)) for c in TABLE_COLUMNS])
    return write_text_atomic(path, buffer.getvalue())


def _parse(column: str, text: str) -> Any:
    if column in STRING_COLUMNS:
        return text or None
    return float(text)


def read_flights(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read ``flights.csv`` back: text columns as str (empty as None), the rest as float.

    Raises
    ------
    ConfigError
        For a file that is missing, not UTF-8 text, or not a campaign's table.
    """
    text = read_text(path, "campaign table")  # the one input boundary
    try:
        return [{k: _parse(k, v) for k, v in row.items()}
                for row in csv.DictReader(io.StringIO(text, newline=""))]
    except (ValueError, TypeError, AttributeError) as exc:
        raise ConfigError(f"{path} is not a campaign's flights.csv: {exc}.") from None


def is_campaign_row(row: Mapping[str, Any]) -> bool:
    """A row a campaign journaled: every column, text (or null) in the text columns and numbers
    (NaN as null) in the rest (:class:`refgov.jobs.journaled.Journal`'s ``check``)."""
    for c in TABLE_COLUMNS:
        if c not in row:
            return False
        v = row[c]
        if v is None:
            continue
        if c in STRING_COLUMNS:
            if not isinstance(v, str):
                return False
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
    return True


def row_from_journal(row: dict[str, Any]) -> dict[str, Any]:
    """A journaled row with every column (JSON null back to NaN or None)."""
    out = {}
    for c in TABLE_COLUMNS:
        v = row.get(c)
        out[c] = v if c in STRING_COLUMNS else (math.nan if v is None else float(v))
    return out


# ------------------------------------------------------------------------------ summary
def _values(rows: Iterable[dict[str, Any]], column: str) -> np.ndarray:
    return np.array([r[column] for r in rows], dtype=float)


def _finite(a: np.ndarray, reduce: Any) -> float | None:
    a = a[np.isfinite(a)]
    return float(reduce(a)) if a.size else None


def group_stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts and extremes of a group of flights (refused and failed flights counted apart)."""
    flown = [r for r in rows if r["refused"] != 1.0 and not r["error"]]
    v = _values(flown, "violations")
    refused = sum(1 for r in rows if r["refused"] == 1.0)
    return {
        "flights": len(rows),
        "flown": len(flown),
        "refused": sum(1 for r in rows if r["refused"] == 1.0),
        "errors": sum(1 for r in rows if r["error"]),
        "with_violations": int(np.count_nonzero(v > 0)),
        "violations_total": int(np.sum(v)) if v.size else 0,
        "violations_max": int(np.max(v)) if v.size else None,
        "max_thrust_violation_N": _finite(_values(flown, "max_thrust_violation_N"), np.max),
        "max_angle_violation_deg": _finite(_values(flown, "max_angle_violation_deg"), np.max),
        "max_intersample_violation": _finite(_values(flown, "max_intersample_violation"), np.max),
        "worst_thrust_margin_N": _finite(_values(flown, "worst_thrust_margin_N"), np.min),
        "worst_angle_margin_deg": _finite(_values(flown, "worst_angle_margin_deg"), np.min),
        "inadmissible_steps_total": int(np.nansum(_values(flown, "inadmissible_steps"))) if flown else 0,
        "median_rms_tracking_error_m": _finite(_values(flown, "rms_tracking_error_m"), np.median),
        # an errored flight fails; a refused start is counted apart, outside the rate
        "failure_rate": ((sum(1 for r in rows if r["error"]) + int(np.count_nonzero(v > 0)))
                         / (len(rows) - refused) if len(rows) > refused else None),
        "mean_intervention_rate": _finite(_values(flown, "intervention_rate"), np.mean),
        "mean_reference_change_mps": _finite(_values(flown, "mean_reference_change_mps"), np.mean),
        "step_us_median": _finite(_values(flown, "rg_step_us_median"), np.median),
        "step_us_p99": _finite(_values(flown, "rg_step_us_p99"), np.max),
        "step_us_max": _finite(_values(flown, "rg_step_us_max"), np.max),
        "mean_wall_seconds": _finite(_values(flown, "wall_seconds"), np.mean),
    }


def _by(rows: Sequence[dict[str, Any]], key: Any) -> dict[str, Any]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    return {k: group_stats(v) for k, v in groups.items()}


def worst_flights(rows: Sequence[dict[str, Any]], count: int = WORST_FLIGHTS) -> list[dict[str, Any]]:
    """The flights with most violating samples, then the largest excess over the envelope."""
    flown = [r for r in rows if r["refused"] != 1.0 and not r["error"]]
    ranked = sorted(flown, key=lambda r: (-r["violations"], -np.nan_to_num(r["max_excess"], nan=-np.inf)))
    keys = ("flight_id", "plant", "design", "design_flown", "policy", "trajectory", "wind", "violations", "max_thrust_violation_N",
            "max_angle_violation_deg", "max_excess", "worst_thrust_margin_N", "worst_angle_margin_deg",
            "max_intersample_violation", "inadmissible_steps")
    return [{k: r[k] for k in keys} for r in ranked[:count]]


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The outcome part of ``summary.json``: counts by plant, design, wind and both, by the
    design flown (planar, 3-D nominal, 3-D robust, none) and by plant and design flown; the
    worst flights; the refused starts; the failed flights."""
    refused = [r["flight_id"] for r in rows if r["refused"] == 1.0]
    errors = [r for r in rows if r["error"]]
    return {
        "all": group_stats(rows),
        "by_plant": _by(rows, lambda r: r["plant"]),
        "by_design": _by(rows, lambda r: r["design"]),
        "by_wind": _by(rows, lambda r: r["wind_kind"]),
        "by_plant_and_design": _by(rows, lambda r: f"{r['plant']} / {r['design']}"),
        # which design governed (planar, 3-D nominal, 3-D robust, none: Flight.design_flown)
        "by_design_flown": _by(rows, lambda r: r.get("design_flown") or "planar"),
        "by_plant_and_design_flown": _by(rows, lambda r: f"{r['plant']} / {r.get('design_flown') or 'planar'}"),
        "by_policy": _by(rows, lambda r: r.get("policy") or "rg"),
        "by_plant_and_policy": _by(rows, lambda r: f"{r['plant']} / {r.get('policy') or 'rg'}"
                                   + ("" if r["design"] in ("nominal", "none") else f" / {r['design']}")),
        "worst_flights": worst_flights(rows),
        "refused_starts": {"count": len(refused), "flight_ids": refused[:LISTED_REFUSALS]},
        "flight_errors": {"count": len(errors),
                          "examples": [{"flight_id": r["flight_id"], "error": r["error"]} for r in errors[:10]]},
    }
