"""What an exported set is for: the vehicle, the limits, the design, the closed loop, the frames.

A set is exact for one vehicle flown by one closed loop in one frame, and a C file without that
record is a guarantee nobody can check. :func:`quadrotor_provenance` writes it down from the
inputs alone (the parameters and the ``[disturbance]`` table, never a computed number), so the
manifest and the header's comment are the same bytes on every machine: numbers appear as
``repr`` of the input floats.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

__all__ = ["FRAMES", "TILT_FRAMES", "provenance_comment", "quadrotor_provenance"]

#: The frame conventions of the design model (docs/design.md section 1, refgov.quadrotor.model).
FRAMES: dict[str, str] = {
    "axes": "x, y horizontal world axes of the paper's model (yaw held at 0, so the body's "
            "longitudinal and lateral axes are x and y); the state is measured in them",
    "theta": "pitch, rad; positive theta accelerates +x: v_x' = g theta - d_x (v_x - w_x) (Eq. 4)",
    "phi": "roll, rad; positive phi accelerates -y: v_y' = -g phi - d_y (v_y - w_y) (Eq. 5)",
    "q, p": "the pitch and roll rates, rad/s (q = theta', p = phi' on the design model)",
    "x": "[v_x, theta, q, v_y, phi, p] (m/s, rad, rad/s, m/s, rad, rad/s)",
    "v": "[v_lon, v_lat], m/s: the references of the paper's longitudinal and lateral loops "
         "(nominally (r2, r1) / k1, Eqs. 22 and 30), not a velocity setpoint of another autopilot",
}

#: The closed loop the set is exact for, in words (docs/embedded.md, "What the set assumes").
CLOSED_LOOP = (
    "the paper's controller on the design model: the collective thrust and yaw torque of Eq. (10), "
    "the decoupling of Eq. (11), the attitude loops of Eqs. (19) and (29) with gains k1, k2, k3 "
    "(s^3 + k3 s^2 + k2 s + k1 on each axis), run continuously between governor samples; the "
    "governor's v held for Ts (zero-order hold); closed loop Eqs. (20), (31), (35)"
)


#: With ``inner_loop = "tilt"`` the set is exact for the tilt loop, in its coordinates.
TILT_CLOSED_LOOP = (
    "the heading-independent tilt loop of refgov.quadrotor.tilt_loop on the rigid body: the "
    "paper's gains and torque laws (Eqs. 19, 29) realised exactly on the world-frame tilt "
    "tangents t = (n_x, n_y) / n_z of the thrust axis n = R e3, the tilt-compensated collective, "
    "the yaw held by its own loop (gains 64, 16), run continuously between governor samples; "
    "the governor's v held for Ts"
)
#: The state convention of a tilt-loop set (replaces FRAMES' ``theta``, ``phi``, ``q, p``, ``x``).
TILT_FRAMES: dict[str, str] = {
    "theta": "t_x = n_x / n_z, the tangent of the thrust axis' tilt towards +x in the world frame "
             "(replaces pitch); v_x' = g t_x - d_x (v_x - w_x) + the bounded residual",
    "phi": "-t_y = -n_y / n_z (replaces roll); positive -t_y accelerates -y",
    "q, p": "t_x' and -t_y', their rates, 1/s (not body rates)",
    "x": "[v_x, t_x, t_x', v_y, -t_y, -t_y'] (m/s, 1, 1/s, m/s, 1, 1/s)",
}


def quadrotor_provenance(params: Any, disturbance: Any = None) -> dict[str, Any]:
    """The record of a quadrotor set's inputs for ``manifest.json`` (JSON values, deterministic).

    Parameters
    ----------
    params : QuadrotorParameters
        The vehicle, its controller gains and its envelope.
    disturbance : DisturbanceSpec or None
        The robust design's ``[disturbance]`` table (None: the nominal design).

    Returns
    -------
    dict
        ``vehicle`` (mass, inertias, arm, layout, ``T_max`` per rotor, drag), ``sample_time_s``,
        ``decay`` (the fallback ``v+ = beta v``), ``limits`` (pitch, roll, the thrust band,
        margins), ``design`` (``nominal`` or ``robust`` with its table), ``closed_loop`` (gains
        and what the set assumes), ``frames`` and ``parameters`` (every field, as the config).
    """
    p = params
    robust = disturbance is not None and not disturbance.is_none
    tilt = robust and getattr(disturbance, "inner_loop", "paper") == "tilt"
    return {
        "vehicle": {
            "mass_kg": p.m, "J_xx_kg_m2": p.J_xx, "J_yy_kg_m2": p.J_yy, "J_zz_kg_m2": p.J_zz,
            "arm_m": p.l, "layout": p.layout, "T_max_N": p.T_max, "torque_to_thrust_m": p.rho,
            "d_x_per_s": p.d_x, "d_y_per_s": p.d_y, "g_mps2": p.g,
        },
        "sample_time_s": p.Ts,
        "decay": {"reference_decay": p.reference_decay, "beta": p.beta,
                  "factor_per_sample": p.decay_factor},
        "limits": {
            "pitch_max_deg": math.degrees(p.theta_max), "roll_max_deg": math.degrees(p.phi_max),
            "pitch_max_rad": p.theta_max, "roll_max_rad": p.phi_max,
            "tilt_max_deg": None if p.tilt_max is None else math.degrees(p.tilt_max),
            "rotor_thrust_N": [0.0, p.T_max],
            "thrust_margin_N": p.thrust_margin, "angle_margin_deg": p.angle_margin_deg,
        },
        "design": {"kind": "robust" if robust else "nominal",
                   "disturbance": disturbance.to_dict() if robust else None},
        "closed_loop": {"gains": {"k_p": p.k_p, "k1": p.k1, "k2": p.k2, "k3": p.k3},
                        "inner_loop": "tilt" if tilt else "paper",
                        "assumes": TILT_CLOSED_LOOP if tilt else CLOSED_LOOP},
        "frames": {**FRAMES, **TILT_FRAMES} if tilt else dict(FRAMES),
        "parameters": p.to_dict(),
    }


def provenance_comment(record: dict[str, Any] | None) -> str:
    """The header comment's lines for ``record`` (:func:`quadrotor_provenance`), or ``""``.

    Parameters
    ----------
    record : dict or None
        The manifest's record; None for a set exported without one (a bare set object).

    Returns
    -------
    str
        Lines starting with `` * ``, each number as its input's ``repr``.
    """
    if not record:
        return ""
    v, lim, d = record["vehicle"], record["limits"], record["design"]
    gains = record["closed_loop"]["gains"]
    design = "nominal" if d["kind"] == "nominal" else "robust, [disturbance] " + ", ".join(
        f"{k} = {val!r}".replace("'", '"') for k, val in d["disturbance"].items())
    lines = [
        "Made for (manifest.json has every parameter):",
        f"  vehicle  m = {v['mass_kg']!r} kg, J = ({v['J_xx_kg_m2']!r}, {v['J_yy_kg_m2']!r}, "
        f"{v['J_zz_kg_m2']!r}) kg m^2, arm l = {v['arm_m']!r} m ({v['layout']}),",
        f"           T_max = {v['T_max_N']!r} N per rotor, drag d_x = {v['d_x_per_s']!r}, "
        f"d_y = {v['d_y_per_s']!r} 1/s",
        f"  period   Ts = {record['sample_time_s']!r} s; fallback v+ = beta v, beta = "
        f"{record['decay']['factor_per_sample']!r} per sample",
        f"  limits   |pitch| <= {lim['pitch_max_deg']!r} deg, |roll| <= {lim['roll_max_deg']!r} deg, "
        f"0 <= T_i <= {v['T_max_N']!r} N",
        f"           (design margins: {lim['thrust_margin_N']!r} N, {lim['angle_margin_deg']!r} deg)",
        *(("  design   " if i == 0 else "           ") + part
          for i, part in enumerate(textwrap.wrap(design, 78, break_long_words=False))),
        f"  loop     the paper's controller, k_p = {gains['k_p']!r}, k1 = {gains['k1']!r}, "
        f"k2 = {gains['k2']!r}, k3 = {gains['k3']!r}:",
    ]
    if record["closed_loop"].get("inner_loop") == "tilt":
        lines += [
            "           realised by the tilt loop (refgov.quadrotor.tilt_loop) on the rigid body;",
            "           the set holds for that loop only (docs/robust-design.md)",
            "  state    x = [v_x, t_x, t_x', v_y, -t_y, -t_y']: t = (n_x, n_y) / n_z, the world-",
            "           frame tangents of the thrust axis' tilt and their rates, NOT Euler angles",
            "           and body rates (positive t_x accelerates +x, positive -t_y accelerates -y)",
        ]
    else:
        lines += [
            "           Eqs. (10), (11), (19), (29) on the design model; the set holds for that loop",
            "           only (docs/embedded.md: what the set assumes)",
            "  frames   positive theta accelerates +x (v_x' = g theta), positive phi accelerates -y",
            "           (v_y' = -g phi); x, y are the model's horizontal axes, yaw held at 0",
        ]
    return "".join(f" * {line}\n" for line in lines) + " *\n"
