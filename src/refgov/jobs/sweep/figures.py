"""Figures of a sweep: the envelope map over (rate, radius) and the rate each circle reaches.

Rows of ``sweep.csv`` in, :class:`matplotlib.figure.Figure` out (no pyplot state); saving is the
caller's business (:func:`refgov.io.results.save_figure`).

* ``envelope_map``: two panels over (commanded rate w, radius R): the governed drone's rms
  tracking error (last window) and its achieved/commanded speed ratio. Only the cells flown are
  coloured: each is centred on its (w, R), reaches at most half way to its neighbours and at
  most 10 % of the axis's extent, so a sparse axis (three radii) shows bands with blank between. Cells where the
  ungoverned drone breaks a limit are hatched; the physical 25-deg boundary
  (:func:`refgov.jobs.sweep.physics.feasible_rate`) is drawn on top, and the largest rate the governed
  drone tracks at each radius is marked.
* ``rate_tracking``: achieved against commanded rate and speed, one line per radius, with each
  radius's physical boundary.

When several points share (w, R) (other axes: mass, drag, offset), a cell shows the worst of
them (largest error, smallest ratio; hatched if any ungoverned flight broke a limit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.sweep.physics import feasible_rate
from refgov.jobs.sweep.spec import SweepSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["sweep_figures", "envelope_map", "rate_tracking"]

_BOUNDARY = "tab:red"


def _figure(ncols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    from refgov.base.extras import require

    require("matplotlib", "plots", "Drawing the sweep's figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_1d(fig.subplots(1, ncols, squeeze=False)).ravel()


#: A cell reaches at most this share of the axis's extent on each side of the value flown (and
#: at most half way to its neighbours): the cells of an axis of 6 or more evenly spaced values
#: touch; a sparser axis (three radii) shows bands with blank between them, where nothing flew.
_CELL_SHARE = 0.1


def _cell_bounds(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each flown value's cell, ``(lower, upper)`` edges: centred on the value, half-width
    ``min(half the gap to each neighbour, _CELL_SHARE * extent)`` (5 % of the value for one)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        h = np.array([0.05 * max(abs(v[0]), 1e-3)])
        return v - h, v + h
    cap = _CELL_SHARE * float(v[-1] - v[0])
    gaps = np.diff(v) / 2.0
    below = np.minimum(np.concatenate([[gaps[0]], gaps]), cap)
    above = np.minimum(np.concatenate([gaps, [gaps[-1]]]), cap)
    return v - below, v + above


def _interleaved(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The mesh edges ``lo_0, hi_0, lo_1, hi_1, ...``: the even columns are the cells, the odd
    ones the gaps between them (zero wide where cells touch)."""
    return np.column_stack([lower, upper]).ravel()


def _with_gaps(values: np.ndarray) -> np.ndarray:
    """``values`` (n_radii, n_rates) on the interleaved mesh, the gap cells NaN (masked)."""
    out = np.full((2 * values.shape[0] - 1, 2 * values.shape[1] - 1), np.nan)
    out[::2, ::2] = values
    return out


def _cells(rows: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Worst case per (radius, rate) cell."""
    radii = np.unique([r["radius_m"] for r in rows])
    rates = np.unique([r["rate_rad_s"] for r in rows])
    shape = (radii.size, rates.size)
    err = np.full(shape, np.nan)
    ratio = np.full(shape, np.nan)
    breaks = np.zeros(shape, dtype=bool)
    tracked = np.ones(shape, dtype=bool)
    filled = np.zeros(shape, dtype=bool)
    for r in rows:
        i = int(np.searchsorted(radii, r["radius_m"]))
        j = int(np.searchsorted(rates, r["rate_rad_s"]))
        filled[i, j] = True
        err[i, j] = np.fmax(err[i, j], r["gov_rms_tracking_error_final_window_m"])
        ratio[i, j] = np.fmin(ratio[i, j], r["gov_speed_ratio"])
        breaks[i, j] |= r["ungov_violations"] > 0
        tracked[i, j] &= r["gov_tracked"] == 1.0
    return {"radii": radii, "rates": rates, "err": err, "ratio": ratio, "breaks": breaks,
            "tracked": tracked & filled, "filled": filled}


def _boundary(ax: Any, params: QuadrotorParameters, r_lo: float, r_hi: float) -> None:
    R = np.linspace(max(r_lo, 1e-3), r_hi, 200)
    w = np.array([feasible_rate(x, params) for x in R])
    ax.plot(w, R, color=_BOUNDARY, lw=2.2,
            label=f"physical {np.degrees(params.theta_max):.0f}-deg boundary")


def envelope_map(rows: Sequence[dict[str, Any]], params: QuadrotorParameters,
                 spec: SweepSpec | None = None) -> Figure:
    """The envelope map (see the module docstring); ``params`` is the base vehicle."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch

    fig, (ax_e, ax_s) = _figure(2, (12.0, 4.8))
    random = spec is not None and spec.random is not None
    rates = np.array([r["rate_rad_s"] for r in rows])
    radii = np.array([r["radius_m"] for r in rows])
    err = np.array([r["gov_rms_tracking_error_final_window_m"] for r in rows])
    ratio = np.array([r["gov_speed_ratio"] for r in rows])
    breaks = np.array([r["ungov_violations"] > 0 for r in rows])
    finite = err[np.isfinite(err) & (err > 0)]
    norm = LogNorm(vmin=max(finite.min(), 1e-4), vmax=max(finite.max(), 2e-4)) if finite.size else None
    if random:
        for ax, values, cmap, kw in ((ax_e, err, "viridis", {"norm": norm}),
                                     (ax_s, ratio, "RdYlGn", {"vmin": 0.0, "vmax": 1.05})):
            sc = ax.scatter(rates, radii, c=values, cmap=cmap, s=36, edgecolors="none", **kw)
            ax.scatter(rates[breaks], radii[breaks], marker="x", color="k", s=16, lw=0.8)
            fig.colorbar(sc, ax=ax)
        r_lo, r_hi = radii.min() * 0.95, radii.max() * 1.05
    else:
        c = _cells(rows)
        (x_lo, x_hi), (y_lo, y_hi) = _cell_bounds(c["rates"]), _cell_bounds(c["radii"])
        xe, ye = _interleaved(x_lo, x_hi), _interleaved(y_lo, y_hi)
        m1 = ax_e.pcolormesh(xe, ye, np.ma.masked_invalid(_with_gaps(c["err"])), cmap="viridis", norm=norm)
        fig.colorbar(m1, ax=ax_e, label="governed rms tracking error, last window (m)")
        m2 = ax_s.pcolormesh(xe, ye, np.ma.masked_invalid(_with_gaps(c["ratio"])), cmap="RdYlGn",
                             vmin=0.0, vmax=1.05)
        fig.colorbar(m2, ax=ax_s, label="governed achieved / commanded speed")
        for ax in (ax_e, ax_s):
            # Hatch the cells where the ungoverned drone breaks a limit.
            for i, R in enumerate(c["radii"]):
                for j, w in enumerate(c["rates"]):
                    if c["breaks"][i, j]:
                        ax.add_patch(_hatch(x_lo[j], x_hi[j], y_lo[i], y_hi[i]))
            # Largest tracked rate per radius.
            for i, R in enumerate(c["radii"]):
                ok = np.where(c["tracked"][i])[0]
                if ok.size:
                    ax.plot(c["rates"][ok.max()], R, marker="D", color="w", mec="k", ms=7,
                            ls="none")
        pad = 0.04 * float(ye[-1] - ye[0])
        r_lo, r_hi = ye[0] - pad, ye[-1] + pad
    for ax in (ax_e, ax_s):
        _boundary(ax, params, r_lo, r_hi)
        ax.set_xlabel("commanded angular rate w (rad/s)")
        ax.set_ylabel("circle radius R (m)")
        ax.set_ylim(r_lo, r_hi)
    ax_e.set_title("governed tracking error")
    ax_s.set_title("governed speed (achieved / commanded)")
    handles = [
        ax_s.get_lines()[-1],
        Patch(facecolor="none", edgecolor="k", hatch="///", label="ungoverned breaks a limit"),
    ]
    if not random:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], marker="D", color="w", mec="k", ls="none",
                              label="largest rate tracked (governed)"))
    ax_s.legend(handles=handles, loc="lower left", fontsize=8, framealpha=0.9)
    worst = " (worst case over the other axes)" if _has_other_axes(rows) else ""
    fig.suptitle(f"Flight-envelope map, {len(rows)} points{worst}")
    return fig


def _hatch(x0: float, x1: float, y0: float, y1: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="none", edgecolor="k", hatch="///",
                     lw=0.0, alpha=0.6)


def _has_other_axes(rows: Sequence[dict[str, Any]]) -> bool:
    keys = {(r["mass_kg"], r["d_x_per_s"], r["d_y_per_s"], r["offset_x_m"], r["offset_y_m"])
            for r in rows}
    return len(keys) > 1


def rate_tracking(rows: Sequence[dict[str, Any]], params: QuadrotorParameters) -> Figure:
    """Achieved against commanded rate and speed, per radius, with the physical boundaries."""
    fig, (ax_w, ax_v) = _figure(2, (11.0, 4.5))
    radii = np.unique([r["radius_m"] for r in rows])
    colors = [f"C{i % 10}" for i in range(radii.size)]
    wmax_all = 0.0
    for R, color in zip(radii, colors):
        rs = sorted((r for r in rows if r["radius_m"] == R), key=lambda r: r["rate_rad_s"])
        w = np.array([r["rate_rad_s"] for r in rs])
        ax_w.plot(w, [r["gov_achieved_rate_rad_s"] for r in rs], "o-", color=color, ms=3,
                  label=f"R = {R:g} m governed")
        ax_v.plot(w * R, [r["gov_achieved_speed_mps"] for r in rs], "o-", color=color, ms=3,
                  label=f"R = {R:g} m governed")
        w_max = feasible_rate(R, params)
        wmax_all = max(wmax_all, float(w.max()))
        ax_w.axvline(w_max, color=color, ls="--", lw=1.2)
        ax_v.axvline(w_max * R, color=color, ls="--", lw=1.2)
        ax_v.axhline(w_max * R, color=color, ls=":", lw=1.0)
    ax_w.plot([0, wmax_all], [0, wmax_all], color="0.5", lw=1.0, label="achieved = commanded")
    ax_v.plot([0, wmax_all * radii.max()], [0, wmax_all * radii.max()], color="0.5", lw=1.0,
              label="achieved = commanded")
    ax_w.set_xlabel("commanded rate w (rad/s)")
    ax_w.set_ylabel("achieved rate, last window (rad/s)")
    ax_w.set_title("angular rate (dashed: physical boundary)")
    ax_v.set_xlabel("commanded speed R w (m/s)")
    ax_v.set_ylabel("achieved speed, last window (m/s)")
    ax_v.set_title("speed (dashed/dotted: physical boundary R w_max)")
    for ax in (ax_w, ax_v):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def sweep_figures(rows: Sequence[dict[str, Any]], params: QuadrotorParameters,
                  spec: SweepSpec | None = None) -> dict[str, Figure]:
    """``{"envelope_map": ..., "rate_tracking": ...}`` (the second for grid sweeps only).

    Figures need governed flights; without them (``governed=False``) none is drawn.
    """
    rows = [r for r in rows if np.isfinite(r["gov_rms_tracking_error_final_window_m"])]
    if not rows:
        return {}
    out = {"envelope_map": envelope_map(rows, params, spec)}
    if spec is None or spec.random is None:
        out["rate_tracking"] = rate_tracking(rows, params)
    return out
