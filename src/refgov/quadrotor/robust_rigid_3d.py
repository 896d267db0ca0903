"""The robust 3-D design for the rigid body (``[disturbance] model_mismatch = "nonlinear"`` in 3-D).

The sets of :mod:`refgov.quadrotor.robust_3d` (robust MOAS ``R``, robust lifted tube ``O``, the
margins between the instants), with the rigid body's residuals against the 3-D model
(:mod:`refgov.quadrotor.mismatch_3d`) entered as the disturbance: on ``v_x'``, ``v_y'`` beside
the wind's ``d w``, on ``v_z'`` (new: the wind's vertical drag the collective does not know), and
on every rotor thrust (``eta_i``, tightening its band). The rigid body flies
:class:`refgov.quadrotor.inner_loop_3d.InnerLoop3D` with ``yaw = "rate"``.

**The rows of** ``R`` (what the bounds need held at every instant, each with its Taylor margin):

- the **heading polygon** (:func:`refgov.quadrotor.mismatch_3d.heading_rows_3d`) in place of
  the 3-D design's pitch and roll cones: the yaw is no longer held at 0, so the rows keep Euler
  ``|theta|, |phi| <= a_max`` for every yaw within ``psi_bar``, the yaw loop's bound for the
  region's body rates;
- the tilt polygon (with ``tilt_max``) and the linear thrust rows, as the 3-D design;
- the **rate disc**, the 16-gon inscribed in ``|(q, p)|_2 <= rate_max`` on the chain rates;
- the **vertical rows** ``|w| <= w_max``, ``|w'| <= w_rate_max`` (:class:`Envelope3D`): the
  torque residual grows as ``1 / (1 - w)`` and with ``w'`` (the thrust axis turns with ``J u /
  (1 + w)``, the chain's ``2 w' t'``), and the 3-D sets alone let ``w'`` reach about 124 1/s;
- optionally ``|v_x|, |v_y| <= speed_max`` (the drag residual grows with the speed).

**The thrust rows of** ``O``: the design's own (with their margins between the instants), and
per rotor the linear and quadratic rows of ``T_i = w_i m |mu| + S_i . z + alpha_i u_lon + beta_i
u_lat`` at the four vertices of the ``(alpha, beta)`` box (:func:`vertex_splits`), tightened by
the margins and ``eta_rest`` (:mod:`refgov.quadrotor.mismatch_3d`).

**The fixed point.** The residual bounds need the speeds, ``|u|`` and ``|w''|`` at every instant,
which come from the tube of the *nominal* ``R`` (it holds every robust ``R``) under the disturbance,
which holds the residuals. Assume velocity residuals, take the tube's bounds
(:func:`refgov.quadrotor.robust.state_tube_bounds`), bound the residuals there; grow the
assumption until what it implies is within it (as :mod:`refgov.quadrotor.robust_tilt`). Then
the residuals on every trajectory from ``O`` stay within the assumed bounds (the exit argument
of :mod:`refgov.quadrotor.robust`), and ``eta`` from the same tube bounds the thrusts.

What the guarantee covers: the rigid body of :class:`refgov.flight.plants.nonlinear_3d.NonlinearPlant3D`
with that inner loop, continuous, ``A = B = 0``, no motor lag, started at rest (yaw 0), in any
horizontal wind within ``wind_max``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.options import Lifting, choose
from refgov.core.reproducible import bound_up
from refgov.core.sets import Zonotope, robust_maximal_admissible_set
from refgov.quadrotor import robust
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.design_3d import N3, Z_VERT, design_system_3d, linear_constraint_rows_3d, thrust_split
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.mismatch_3d import Region3D, heading_rows_3d, mismatch_bounds_3d, yaw_gains_3d
from refgov.quadrotor.mismatch import MismatchRegion, yaw_altitude_bounds
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_tilt import DISC_SIDES  # the rate disc's sides, as the planar design's
from refgov.quadrotor.robust_3d import (
    SMOOTH_3D, design_flow_3d, reach_3d, robust_sets_3d, tilt_tangent_3d, wind_bounds_3d,
)
from refgov.quadrotor.thrust import design_angle_bounds

__all__ = ["Envelope3D", "check_rigid_spec_3d", "compute_rigid_design_3d", "rigid_rows_3d",
           "rigid_terms_3d", "vertex_splits"]

#: Rounds of the fixed point.
ROUNDS = 16
_Q, _P, _VX, _VY, _W, _WD = 2, 6, 0, 4, 9, 10


@dataclasses.dataclass(frozen=True)
class Envelope3D:
    """The region rows of the rigid-body design beyond the spec's (module docstring).

    Attributes
    ----------
    w_max : float
        ``|w|`` (the vertical acceleration over ``g``).
    w_rate_max : float
        ``|w'|``, 1/s.
    speed_max : float or None
        ``|v_x|, |v_y|``, m/s (None: no rows).

    The defaults are the largest of the measured table (docs/design-3d.md section 8) for which a
    design exists with ``rate_max_deg_s = 45``.
    """

    w_max: float = 0.1
    w_rate_max: float = 0.5
    speed_max: float | None = 2.0

    def __post_init__(self) -> None:
        for name in ("w_max", "w_rate_max", "speed_max"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"the 3-D rigid-body envelope's {name} must be positive, got {value!r}")


def check_rigid_spec_3d(params: QuadrotorParameters, spec: DisturbanceSpec) -> None:
    """What the rigid-body 3-D design covers (module docstring).

    Raises
    ------
    ConfigError
        A sampled inner loop, a coning row, RotorPy's mismatch, a motor lag or aerodynamic
        torques: one line naming it.
    """
    if spec.model_mismatch != "nonlinear":
        raise ConfigError(f"the rigid-body 3-D design is for model_mismatch = \"nonlinear\" ({spec.describe()})")
    if spec.inner_rate_hz is not None:
        raise ConfigError("The robust 3-D design covers the continuous 3-D inner loop, not one sampled "
                          f"at inner_rate_hz = {spec.inner_rate_hz:g} Hz.")
    if spec.coning_max is not None:
        raise ConfigError("'disturbance.coning_max' is for the planar paper loop; the 3-D inner loop has none.")
    if params.tau_m is not None:
        raise ConfigError("The robust 3-D design covers rotors without lag: drop the vehicle's tau_m.")
    if np.any(params.A != 0.0) or np.any(params.B != 0.0):
        raise ConfigError("The robust 3-D design's rigid-body bounds are derived for A = B = 0 "
                          "(no aerodynamic torques).")


def _up(x: Any) -> np.ndarray:
    """:func:`bound_up` entrywise (0 stays 0): the same rows on every machine."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    # A value at round-off size (an enclosure of 0) is raised to 1e-12, still a bound.
    return np.array([float(bound_up(max(v, 1e-12))) if v > 0.0 else 0.0 for v in x])


def _psi_bar(params: QuadrotorParameters, spec: DisturbanceSpec, env: Envelope3D, widen: float) -> float:
    """The yaw bound from the rows alone (the tube's bounds are within them), rounded up."""
    a = min(design_angle_bounds(params)) * widen
    omega = (spec.rate_max + env.w_rate_max * tilt_tangent_3d(params)) / (1.0 - env.w_max) * widen
    region = MismatchRegion(theta=a, phi=a, rate=omega, coning=omega * math.sin(a), vx=0.0, vy=0.0,
                            wind=spec.wind_max)
    return float(bound_up(yaw_altitude_bounds(params, yaw_gains_3d(), region).psi))


def rigid_rows_3d(params: QuadrotorParameters, spec: DisturbanceSpec, env: Envelope3D,
                  psi_bar: float) -> tuple[np.ndarray, np.ndarray, int]:
    """``R``'s rows (module docstring) and the index of the first linear thrust row.

    Parameters
    ----------
    params : QuadrotorParameters
    spec : DisturbanceSpec
    env : Envelope3D
    psi_bar : float
        The yaw bound, rad.

    Returns
    -------
    H : ndarray, shape (r, 12)
    h : ndarray, shape (r,)
    first_thrust : int
    """
    H0, h0 = linear_constraint_rows_3d(params, "linear")
    tilt_rows = H0.shape[0] - 4 - 8  # the 3-D rows: pitch (2), roll (2), tilt polygon, thrust (8)
    Hh, hh = heading_rows_3d(math.tan(min(design_angle_bounds(params))), psi_bar)
    angles = np.arange(DISC_SIDES // 2) * 2.0 * math.pi / DISC_SIDES
    half = np.zeros((DISC_SIDES // 2, N3))
    half[:, _Q], half[:, _P] = np.cos(angles), np.sin(angles)
    Hr = np.vstack([half, -half])
    hr = np.full(DISC_SIDES, spec.rate_max * math.cos(math.pi / DISC_SIDES))
    boxes = [(_W, env.w_max), (_WD, env.w_rate_max)]
    if env.speed_max is not None:
        boxes += [(_VX, env.speed_max), (_VY, env.speed_max)]
    Hb = np.zeros((2 * len(boxes), N3))
    hb = np.zeros(2 * len(boxes))
    for k, (j, b) in enumerate(boxes):
        Hb[2 * k, j], Hb[2 * k + 1, j] = 1.0, -1.0
        hb[2 * k: 2 * k + 2] = b
    H = np.vstack([Hh, H0[4:4 + tilt_rows], H0[4 + tilt_rows:], Hr, Hb])
    h = np.concatenate([hh, h0[4:4 + tilt_rows], h0[4 + tilt_rows:], hr, hb])
    return H, h, Hh.shape[0] + tilt_rows


def _region(params: QuadrotorParameters, spec: DisturbanceSpec, env: Envelope3D, values: np.ndarray,
            rates: np.ndarray) -> Region3D:
    """The region the tube's bounds give, within the rows' own bounds."""
    return Region3D(
        angle=min(design_angle_bounds(params)), tilt_tan=tilt_tangent_3d(params),
        chain_rate=min(spec.rate_max, math.hypot(values[_Q], values[_P])),
        w=min(env.w_max, float(values[_W])), w_rate=min(env.w_rate_max, float(values[_WD])),
        w_accel=float(rates[_WD]), u=(float(rates[_Q]), float(rates[_P])),
        speeds=(float(values[_VX]), float(values[_VY]), float(values[Z_VERT[0]])), wind=spec.wind_max)


def rigid_terms_3d(params: QuadrotorParameters, spec: DisturbanceSpec, env: Envelope3D,
                   progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The rows, the fixed point's bounds and the thrusts' ``eta`` of the rigid-body design.

    Returns
    -------
    dict
        ``H1``, ``h1``, ``first_thrust``, ``psi_bar``, ``bounds`` (the planar channels' wind
        plus residuals), ``vertical`` (m/s^2), ``eta`` (4,), ``mismatch``
        (:class:`refgov.quadrotor.mismatch_3d.Bounds3D`), ``region`` (:class:`Region3D`),
        ``rounds``.

    Raises
    ------
    ConfigError
        What :func:`check_rigid_spec_3d` refuses, or no consistent bound within
        :data:`ROUNDS` rounds.
    """
    check_rigid_spec_3d(params, spec)
    say = progress or (lambda _msg: None)
    widen = 1.0 + robust.REGION_WIDENING
    psi_bar = _psi_bar(params, spec, env, widen)
    H1, h1, first = rigid_rows_3d(params, spec, env, psi_bar)
    A = design_system_3d(params)
    F = design_flow_3d(params)
    say("nominal O_inf,Z1 (3-D, the region of the rigid-body bounds)")
    nominal = robust_maximal_admissible_set(A, H1, h1, np.eye(N3), Zonotope(np.zeros(N3), np.zeros((N3, 0))))
    extremes = robust.tube_extremes(params, nominal.polyhedron, flow=F)
    wind = wind_bounds_3d(params, spec.wind_max)
    assumed = np.zeros(3)  # residuals on v_x', v_y', v_z'
    say("rigid-body bounds (3-D)")
    for rounds in range(1, ROUNDS + 1):
        bounds = dataclasses.replace(wind, lon=wind.lon + np.array([assumed[0], 0.0, 0.0]),
                                     lat=wind.lat + np.array([assumed[1], 0.0, 0.0]))
        dbar = np.zeros(N3)
        dbar[[0, 1, 2]], dbar[[4, 5, 6]], dbar[Z_VERT[0]] = bounds.lon, bounds.lat, assumed[2]
        smooth = [j for j in SMOOTH_3D if j != Z_VERT[0]]
        values, rates, _ = robust.state_tube_bounds(F, reach_3d(params, bounds, params.Ts, float(assumed[2])),
                                                    dbar, np.zeros(N3), extremes, smooth)
        region = _region(params, spec, env, values, rates)
        mb = mismatch_bounds_3d(params, region, widen=widen)
        if mb.region.psi > psi_bar:
            raise ConfigError("the 3-D rigid-body yaw bound exceeds the heading rows' (internal)")
        if np.all(mb.velocity <= assumed):
            break
        assumed = _up(np.maximum(assumed, 1.05 * mb.velocity))
    else:
        raise ConfigError(f"the 3-D rigid-body design found no consistent residual bound in {ROUNDS} rounds "
                          f"(still growing: {mb.velocity.tolist()!r} m/s^2); set a speed limit or lower the wind")
    sources = {"wind": {"lon": wind.lon.tolist(), "lat": wind.lat.tolist()},
               "mismatch": {"inner_loop": "3d", "velocity_mps2": assumed.tolist(),
                            "eta_N": _up(mb.eta).tolist(), "torque_N": mb.torque.tolist(),
                            "collective_N": mb.collective, "psi_bar_rad": psi_bar}}
    eta = _up(mb.eta)
    sources["mismatch"]["eta_rest_N"] = _up(mb.eta_rest).tolist()
    sources["mismatch"]["alpha"] = mb.alpha.tolist()
    sources["mismatch"]["beta"] = mb.beta.tolist()
    bounds = dataclasses.replace(bounds, eta_up=float(np.max(eta)), eta_down=float(np.max(eta)), sources=sources)
    return {"H1": H1, "h1": h1, "first_thrust": first, "psi_bar": psi_bar, "bounds": bounds,
            "rate_rows": list(range(first + 8, first + 8 + DISC_SIDES)),
            "vertical": float(assumed[2]), "eta": eta, "eta_rest": _up(mb.eta_rest),
            "splits": vertex_splits(params, mb), "mismatch": mb, "region": region, "rounds": rounds}


def vertex_splits(params: QuadrotorParameters, mb: Any) -> list[np.ndarray]:
    """The thrusts' torque shares at the four vertices of the ``(alpha, beta)`` box
    (:class:`refgov.quadrotor.mismatch_3d.Bounds3D`): ``S_i + alpha_i u_lon(z) + beta_i
    u_lat(z)``, with ``u_lon = tau_2 / J_yy`` and ``u_lat = tau_1 / J_xx`` the model's torque
    laws over ``z`` (Eqs. 19, 29). Each (4, 12); the rows of all four imply the row at every
    point of the box (it is affine in ``(alpha, beta)``).

    Parameters
    ----------
    params : QuadrotorParameters
    mb : Bounds3D

    Returns
    -------
    list of ndarray
    """
    C = wrench_polynomial(params).coefficients
    u_lon = np.zeros(N3)
    u_lat = np.zeros(N3)
    u_lon[:8], u_lat[:8] = C[2, 1:9] / params.J_yy, C[1, 1:9] / params.J_xx
    S = thrust_split(params)[1]
    return [S + np.outer(mb.alpha[:, a], u_lon) + np.outer(mb.beta[:, b], u_lat)
            for a in (0, 1) for b in (0, 1)]


def compute_rigid_design_3d(params: QuadrotorParameters, spec: DisturbanceSpec, lifting: str | Lifting = "minimal",
                            progress: Callable[[str], None] | None = None, floor: str = "linear",
                            envelope: Envelope3D | None = None, vertices: bool = True) -> Any:
    """The robust 3-D sets for the rigid body under the 3-D inner loop (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    spec : DisturbanceSpec
        ``model_mismatch = "nonlinear"``, a wind box.
    lifting : {"minimal", "full"}
    progress : callable, optional
    floor : {"linear"}
    envelope : Envelope3D, optional
        The vertical (and speed) rows; default :class:`Envelope3D` (with ``spec.speed_max_mps``).
    vertices : bool, default True
        Write the thrust rows at the vertices of the torque gains ``(alpha, beta)``, tightened
        by ``eta_rest`` (:mod:`refgov.quadrotor.mismatch_3d`); False: the design's own thrust
        rows tightened by the whole ``eta`` (simpler, more conservative).

    Returns
    -------
    refgov.quadrotor.design_3d_sets.Design3D
        With ``robust``: the spec, the bounds (the mismatch's share in ``sources``), the margins.

    Raises
    ------
    ConfigError
        What :func:`check_rigid_spec_3d` refuses, a floor other than ``"linear"``.
    refgov.base.errors.DisturbanceTooLargeError
        No robust set.
    """
    if floor != "linear":
        raise ConfigError(f"the robust 3-D design takes the linear thrust floor, got floor = {floor!r}")
    lifting = choose(Lifting, lifting, "lifting").value
    env = envelope or (Envelope3D() if spec.speed_max_mps is None else Envelope3D(speed_max=spec.speed_max_mps))
    say = progress or (lambda _msg: None)
    start = time.perf_counter()
    terms = rigid_terms_3d(params, spec, env, say)
    mb = terms["mismatch"]
    info = {"rigid_body": {
        "yaw_law": "rate", "psi_bar_rad": terms["psi_bar"], "r_bar_rad_s": float(mb.region.r),
        "body_rate_rad_s": float(mb.region.rate), "velocity_residual_mps2": terms["bounds"].sources["mismatch"]["velocity_mps2"],
        "eta_N": terms["eta"].tolist(), "eta_rest_N": terms["eta_rest"].tolist(), "vertices": bool(vertices),
        "torque_share_N": mb.torque.tolist(), "collective_N": mb.collective,
        "w_max": env.w_max, "w_rate_max": env.w_rate_max, "speed_max_mps": env.speed_max,
        "region": dataclasses.asdict(terms["region"]), "rounds": terms["rounds"]}}
    return robust_sets_3d(params, spec, lifting, say, floor, terms["H1"], terms["h1"], terms["first_thrust"],
                          terms["bounds"], vertical=terms["vertical"],
                          eta=terms["eta_rest"] if vertices else terms["eta"], margins_info=info,
                          start=start, hint=_hint(terms), splits=terms["splits"] if vertices else None,
                          rate_rows=terms["rate_rows"])


def _hint(terms: dict[str, Any]) -> str:
    """What to change when no set exists: the largest term of the thrust bound, by name."""
    mb = terms["mismatch"]
    i = int(np.argmax(terms["eta"]))
    return (f"the rigid body's thrust residual is up to {terms['eta'][i]:.3g} N per rotor (torques "
            f"{mb.torque[i]:.3g} N, with the yaw loop's {mb.yaw_accel:.3g} rad/s^2; collective drag "
            f"{mb.collective:.3g} N), growing with rate_max_deg_s, the wind and the vertical rows: lower "
            "them (measured at 25 deg with the default rows: rate_max_deg_s = 90 passes in still air "
            "and 60 in 1 m/s, 105 and 2 m/s do not; docs/design-3d.md section 8)")
