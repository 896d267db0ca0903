"""Figures of a campaign: worst-margin histograms, and violations against wind and rate.

Rows of ``flights.csv`` in, :class:`matplotlib.figure.Figure` out (no pyplot state):

* ``worst_margin``: per plant and design, histograms of each flight's worst rotor-thrust margin
  ``min(T_i, T_max - T_i)`` (N) and worst angle margin (limit minus ``|theta|`` or ``|phi|``,
  deg) over its samples; a margin below 0 (red line) is a violation when it exceeds
  :data:`refgov.base.constants.VIOLATION_TOL` (the legend counts the flights with violations).
  Still-air flights (``wind_kind = "none"``) and flights in wind are drawn in separate rows of
  panels, on the same bins: a nominal design's guarantee covers the first only.
* ``violations``: violating samples per flight against the largest wind the flight met
  (``max_wind_mps``) and against the path's angular rate (circles, ramps -- their final rate --
  and lemniscates), one colour per plant and design.

Refused and failed flights have no margins and are left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["campaign_figures", "violations_figure", "worst_margin_figure"]


def _figure(ncols: int, size: tuple[float, float], nrows: int = 1) -> tuple[Figure, np.ndarray]:
    from refgov.base.extras import require

    require("matplotlib", "plots", "Drawing the campaign's figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()


#: The rows of the worst-margin figure: the flights' wind, and its title.
_AIR = (("still air", lambda r: r["wind_kind"] == "none"), ("in wind", lambda r: r["wind_kind"] != "none"))


def _groups(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if r["refused"] == 1.0 or r["error"]:
            continue
        out.setdefault(f"{r['plant']} / {r['design']}", []).append(r)
    return out


def worst_margin_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Histograms of the worst thrust and angle margins, one outline per plant and design; a row
    of panels for still air and one for wind (only those that have flights)."""
    groups = _groups(rows)
    flown = [r for g in groups.values() for r in g]
    airs = [(name, keep) for name, keep in _AIR if any(keep(r) for r in flown)] or [_AIR[0]]
    fig, axes = _figure(2, (11.0, 4.2 * len(airs)), nrows=len(airs))
    for col, (column, unit) in enumerate((("worst_thrust_margin_N", "N"), ("worst_angle_margin_deg", "deg"))):
        every = np.array([r[column] for r in flown], dtype=float)
        finite = every[np.isfinite(every)]
        bins = None
        if finite.size:  # the same bins in both rows, so the two read against each other
            lo, hi = min(float(finite.min()), 0.0), max(float(finite.max()), 0.0)
            bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 41)
        for row, (air, keep) in enumerate(airs):
            ax = axes[2 * row + col]
            for i, (label, g) in enumerate(groups.items()):
                kept = [r for r in g if keep(r)]
                d = np.array([r[column] for r in kept], dtype=float)
                if bins is None or not kept:
                    continue
                violating = sum(1 for r in kept if r["violations"] > 0)
                ax.hist(d[np.isfinite(d)], bins=bins, histtype="step", lw=1.8 - 0.4 * (i % 2),
                        ls=("-", "--", ":", "-.")[i % 4], color=f"C{i % 10}",
                        label=f"{label} ({d.size} flights, {violating} with violations)")
            ax.axvline(0.0, color="tab:red", lw=1.2)
            ax.set_xlabel(f"worst margin over the flight ({unit})")
            ax.set_ylabel("flights")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
            what = "rotor thrust: min(T_i, T_max - T_i)" if col == 0 else "pitch and roll: limit - max(|theta|, |phi|)"
            ax.set_title(f"{air}: {what}")
    fig.suptitle(f"Worst margins of {len(flown)} flights")
    return fig


def violations_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Violating samples against the largest wind met and against the path's rate."""
    fig, (ax_w, ax_r) = _figure(2, (11.0, 4.2))
    for i, (label, g) in enumerate(_groups(rows).items()):
        v = np.array([r["violations"] for r in g], dtype=float)
        wind = np.array([r["max_wind_mps"] for r in g], dtype=float)
        rate = np.array([r["rate_end_rad_s"] if r["trajectory"] == "ramp" else r["rate_rad_s"] for r in g],
                        dtype=float)
        kw = {"s": 10, "alpha": 0.6, "color": f"C{i % 10}", "edgecolors": "none"}
        ax_w.scatter(wind, v, label=label, **kw)
        has_rate = np.isfinite(rate)
        ax_r.scatter(np.abs(rate[has_rate]), v[has_rate], label=label, **kw)
    ax_w.set_xlabel("largest |w_x| or |w_y| met (m/s)")
    ax_r.set_xlabel("path angular rate (rad/s; ramps: final rate)")
    for ax in (ax_w, ax_r):
        ax.set_ylabel("samples violating the envelope")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax_w.set_title("violations against wind strength")
    ax_r.set_title("violations against rate (circles, ramps, lemniscates)")
    return fig


def campaign_figures(rows: Sequence[dict[str, Any]]) -> dict[str, Figure]:
    """``{"worst_margin": ..., "violations": ...}``; empty when no flight was flown."""
    if not _groups(rows):
        return {}
    return {"worst_margin": worst_margin_figure(rows), "violations": violations_figure(rows)}
