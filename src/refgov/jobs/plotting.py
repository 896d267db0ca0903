"""Figures in the spirit of the paper's Figs. 1-9: results in, matplotlib figures out.

Every function takes :class:`refgov.flight.simulation.SimulationResult` objects (a governed run and,
optionally, the ungoverned run of the same scenario) and returns a :class:`matplotlib.figure.Figure`;
saving is the caller's business (:func:`refgov.io.results.save_figure`). Units, legends and limits
are on every plot, so a figure is readable without the code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from refgov.flight.simulation import SimulationResult

_GOV = "tab:blue"
_NOM = "tab:orange"
_REF = "0.35"
_LIMIT = "tab:red"


def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    from refgov.base.extras import require

    require("matplotlib", "plots", "Drawing figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    return fig, axes


def _label(run: SimulationResult) -> str:
    return "governed" if run.governor != "none" else "no governor"


def _title(run: SimulationResult, what: str) -> str:
    plant = getattr(run, "plant", None)
    name = run.scenario or "run"
    return f"{name}: {what}" + (f" ({plant} plant)" if plant else "")


#: The path figure is scaled to the governed flight and the reference; an ungoverned flight that
#: reaches farther than this many times their extent beyond them is clipped (and says so).
_CLIP_FACTOR = 1.0


def _path_limits(run: SimulationResult, ungoverned: SimulationResult | None
                 ) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Axis limits (lower, upper corner) of the path figure, and the clipped flight's note."""
    core = np.vstack([run.s[:, :2], run.ref[np.all(np.isfinite(run.ref), axis=1)]])
    lo, hi = core.min(axis=0), core.max(axis=0)
    span = float(max(np.max(hi - lo), 0.5))
    note = None
    if ungoverned is not None:
        u = ungoverned.s[np.all(np.isfinite(ungoverned.s[:, :2]), axis=1), :2]
        if u.size:
            ulo, uhi = u.min(axis=0), u.max(axis=0)
            if np.all(ulo >= lo - _CLIP_FACTOR * span) and np.all(uhi <= hi + _CLIP_FACTOR * span):
                lo, hi = np.minimum(lo, ulo), np.maximum(hi, uhi)
            else:  # name the farthest coordinate it reaches
                out = np.concatenate([lo - ulo, uhi - hi])
                k = int(np.argmax(out))
                axis, value = "xy"[k % 2], (ulo if k < 2 else uhi)[k % 2]
                note = f"clipped: it reaches {axis} = {value:.1f} m"
    pad = 0.06 * float(max(np.max(hi - lo), 0.5))
    return lo - pad, hi + pad, note


def plot_path(run: SimulationResult, ungoverned: SimulationResult | None = None) -> Figure:
    """The flown path over the reference (the paper's Figs. 1, 4, 7).

    The reference trajectory is drawn dashed; the start is marked with a dot, and the waypoints
    of a waypoint path (its ``points``) with squares. The axes are scaled to the governed flight
    and the reference: an ungoverned flight that flies far away (the ``stop`` scenario's) is
    clipped, its legend entry saying how far it went. When the reference stream fails (a
    trajectory's ``failure_time``), a cross marks where each drone was at that time.
    """
    fig, (ax,) = _figure(1, 1, (6.0, 5.6))
    ax.plot(run.ref[:, 0], run.ref[:, 1], "--", color=_REF, lw=1.2, label="reference")
    points = getattr(run.trajectory, "points", None)
    if points is not None:
        points = np.asarray(points, dtype=float)
        ax.plot(points[:, 0], points[:, 1], "s", color="k", mfc="none", ms=7, label="waypoints")
    lo, hi, note = _path_limits(run, ungoverned)
    if ungoverned is not None:
        ax.plot(ungoverned.s[:, 0], ungoverned.s[:, 1], color=_NOM, lw=1.0, alpha=0.8,
                label="no governor" + (f" ({note})" if note else ""))
    color = _GOV if run.governor != "none" else _NOM
    ax.plot(run.s[:, 0], run.s[:, 1], color=color, lw=1.4, label=_label(run))
    ax.plot(run.s[0, 0], run.s[0, 1], "o", color="k", ms=5, label="start")
    failure_time = getattr(run.trajectory, "failure_time", None)
    if failure_time is not None and run.t[0] <= failure_time <= run.t[-1]:
        label = f"reference stream fails (t = {failure_time:g} s)"
        for r in (run, ungoverned):
            if r is None:
                continue
            k = min(int(np.searchsorted(r.t, failure_time, side="left")), r.samples - 1)
            ax.plot(r.s[k, 0], r.s[k, 1], "X", color=_LIMIT, mec="k", ms=9, label=label)
            label = None
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="box")  # the limits above are kept; the box adapts
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(_title(run, "trajectory tracking"))
    return fig


def plot_constraints(run: SimulationResult, ungoverned: SimulationResult | None = None) -> Figure:
    """The constrained variables with their limits (the paper's Figs. 2, 5, 8).

    Four rotor thrusts against 0 and ``T_max``, pitch and roll against their limits in degrees,
    and, when the vehicle has a tilt limit, the true tilt ``acos(cos(theta) cos(phi))`` against it.
    """
    from refgov.quadrotor.thrust import tilt_angle

    p = run.params
    tilted = p.tilt_max is not None
    fig, axes = _figure(4 if tilted else 3, 2, (10.0, 10.5 if tilted else 8.0))
    runs = [(run, _GOV if run.governor != "none" else _NOM, _label(run))]
    if ungoverned is not None:
        runs.insert(0, (ungoverned, _NOM, "no governor"))
    for i in range(4):
        ax = axes[i]
        for r, color, label in runs:
            ax.plot(r.t, r.thrusts[:, i], color=color, lw=1.0, label=label)
        ax.axhline(0.0, color=_LIMIT, ls="--", lw=1.0, label="limits")
        ax.axhline(p.T_max, color=_LIMIT, ls="--", lw=1.0)
        ax.set_ylabel(f"T{i + 1} [N]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    for ax, col, limit, name in ((axes[4], 0, p.theta_max, "pitch theta"),
                                 (axes[5], 1, p.phi_max, "roll phi")):
        for r, color, label in runs:  # the thrust axis's angles (the 3-D plant's, not mu / g)
            ax.plot(r.t, np.rad2deg(r.angles[col]), color=color, lw=1.0, label=label)
        for sign in (1, -1):
            ax.axhline(sign * np.rad2deg(limit), color=_LIMIT, ls="--", lw=1.0)
        ax.set_ylabel(f"{name} [deg]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    if tilted:
        ax = axes[6]
        for r, color, label in runs:
            ax.plot(r.t, np.rad2deg(tilt_angle(*r.angles)), color=color, lw=1.0, label=label)
        ax.axhline(np.rad2deg(p.tilt_max), color=_LIMIT, ls="--", lw=1.0)
        ax.set_ylabel("tilt acos(cos theta cos phi) [deg]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        axes[7].set_visible(False)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(_title(run, "constrained variables and their limits"))
    return fig


def plot_references(run: SimulationResult) -> Figure:
    """(x, y) tracking and the references, nominal against governed (the paper's Figs. 3, 6, 9).

    The nominal references are ``r2/k1`` and ``r1/k1`` (the paper scales out ``k1``): the legend
    says "nominal reference" (what the path asks for) and "governed reference" (what the governor
    applied; "applied reference" without a governor), the axis names the paper's symbols.
    """
    fig, axes = _figure(2, 2, (10.0, 6.5))
    for ax, col, name in ((axes[0], 0, "x"), (axes[1], 1, "y")):
        ax.plot(run.t, run.ref[:, col], "--", color=_REF, lw=1.2, label=f"reference {name}_c")
        ax.plot(run.t, run.s[:, col], color=_GOV, lw=1.2, label=f"flown {name}")
        ax.set_ylabel(f"{name} [m]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    applied = "governed reference" if run.governor != "none" else "applied reference"
    for ax, col, name, nom in ((axes[2], 0, "v_lon", "r2/k1"), (axes[3], 1, "v_lat", "r1/k1")):
        ax.plot(run.t, run.v_nom[:, col], color=_NOM, lw=1.0, label="nominal reference")
        ax.plot(run.t, run.v[:, col], color=_GOV, lw=1.2, label=applied)
        ax.set_ylabel(f"{name} (nominal {nom}) [m/s]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(_title(run, "tracking and references"))
    return fig


def plot_kappa(run: SimulationResult) -> Figure:
    """The governor's kappa over time (1 = nominal reference passed unchanged)."""
    fig, (ax,) = _figure(1, 1, (8.0, 3.0))
    ax.plot(run.t, run.kappa, color=_GOV, lw=1.0)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("kappa [-]")
    ax.grid(True, alpha=0.3)
    ax.set_title(_title(run, "governor kappa"))
    return fig


def plot_path_3d(run: SimulationResult, ungoverned: SimulationResult | None = None) -> Figure:
    """The flown path in space over the 3-D reference (matplotlib 3-D axes), for a flight with a
    vertical reference: ``(x, y, z)`` flown against ``(x_c, y_c, z_c)``, the start marked, and
    the waypoints of a 3-D waypoint path."""
    from refgov.base.extras import require

    require("matplotlib", "plots", "Drawing figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(run.ref[:, 0], run.ref[:, 1], run.vertical[:, 0], "--", color=_REF, lw=1.2, label="reference")
    points = getattr(run.trajectory, "points", None)
    if points is not None and np.shape(points)[-1] == 3:
        points = np.asarray(points, dtype=float)
        ax.plot(points[:, 0], points[:, 1], points[:, 2], "s", color="k", mfc="none", ms=7,
                label="waypoints")
    runs = [(run, _GOV if run.governor != "none" else _NOM, _label(run))]
    if ungoverned is not None and ungoverned.altitude is not None:
        runs.insert(0, (ungoverned, _NOM, "no governor"))
    for r, color, label in runs:
        if r.altitude is not None:
            ax.plot(r.s[:, 0], r.s[:, 1], r.altitude[:, 0], color=color, lw=1.2, label=label)
    if run.altitude is not None:
        ax.plot([run.s[0, 0]], [run.s[0, 1]], [run.altitude[0, 0]], "o", color="k", ms=5, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(_title(run, "path in space"))
    return fig


def plot_altitude(run: SimulationResult, ungoverned: SimulationResult | None = None) -> Figure:
    """Altitude and vertical speed against time with their reference, for a flight with a
    vertical reference (the altitude loop follows ``z_c``, ``v_zc`` ungoverned)."""
    fig, axes = _figure(2, 1, (9.0, 6.0))
    runs = [(run, _GOV if run.governor != "none" else _NOM, _label(run))]
    if ungoverned is not None and ungoverned.altitude is not None:
        runs.insert(0, (ungoverned, _NOM, "no governor"))
    for ax, col, name, unit in ((axes[0], 0, "altitude z", "m"), (axes[1], 1, "vertical speed v_z", "m/s")):
        ax.plot(run.t, run.vertical[:, col], "--", color=_REF, lw=1.2, label="reference")
        for r, color, label in runs:
            if r.altitude is not None:
                ax.plot(r.t, r.altitude[:, col], color=color, lw=1.0, label=label)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(_title(run, "altitude and vertical speed"))
    return fig


def scenario_figures(
    run: SimulationResult, ungoverned: SimulationResult | None = None
) -> dict[str, Figure]:
    """Every figure of one scenario, keyed by file stem (with a vertical reference, also
    ``path_3d`` and ``altitude``)."""
    figures = {
        "path": plot_path(run, ungoverned),
        "constraints": plot_constraints(run, ungoverned),
        "references": plot_references(run),
    }
    if run.governor != "none":
        figures["kappa"] = plot_kappa(run)
    if run.vertical is not None:
        figures["path_3d"] = plot_path_3d(run, ungoverned)
        figures["altitude"] = plot_altitude(run, ungoverned)
    return figures
