"""Write examples/crazyflie.toml (and its scaled scenarios) from crazyflow's own cf2x_L250 model.

Usage (needs the extra ``refgov[crazyflow]``)::

    python scripts/crazyflie_params.py [OUT_DIR]      # default: examples/

It reads crazyflow's first-principles parameters of the ``cf2x_L250`` vehicle from the installed
package (``crazyflow.dynamics.load_params``) and turns them into refgov's fields with
:func:`refgov.flight.plants.crazyflow_plant.crazyflie_fields` (mass, inertia, arm, thrust limit,
torque ratio at hover, drag), which is also what the ``crazyflow`` plant checks a configuration
against. Nothing is typed by hand but the choices below, each said where it is made:

- ``thrust_margin = thrust_min``: crazyflow clips each rotor's command to ``[thrust_min,
  thrust_max]``, so the design keeps the commanded thrusts inside it;
- the angle limits (:data:`ANGLE_LIMIT_DEG`): the Crazyflie's thrust-to-weight ratio is
  ``4 T_max / m g`` = 1.49 (the paper's vehicle 3.0);
- the gains: the paper's poles (``k_p``, ``k1..k3``) slowed by :data:`GAIN_SCALE` (``k_p``,
  ``k3`` times s, ``k2`` times s^2, ``k1`` times s^3): crazyflow's rotors lag their command by
  0.14 s spinning up (``1 / rotor_dyn_coef[0]``) and 0.11 s spinning down at hover, and the
  paper's loop, designed for rotors without lag, oscillates with a growing amplitude on it.

``crazyflie-campaign.toml``: 200 random cases on the design, nonlinear and crazyflow plants with
the robust design :data:`ROBUST`, the campaign's default distributions scaled in the same way.

The scaled scenarios (``crazyflie-paper-b.toml``, ``-paper-c.toml``, ``-lemniscate.toml``, each
the vehicle plus a ``[trajectory]``): lengths (radius, start offset, the figure eight's size) by
the size ratio ``l / 0.14 m`` of the arms, and rates so that the centripetal acceleration
``R w^2`` takes the same share of ``g tan(limit)`` as on the paper's vehicle at 25 deg:
``w' = w sqrt(tan(limit) / tan(25 deg) / size ratio)``. So paper-b stays near the limit and
paper-c past it (infeasible), as in the paper.

crazyflow must be imported before SciPy (it needs SciPy's array-API mode), so this script
imports it first, then refgov.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import crazyflow  # noqa: F401, I001  (first: it sets SCIPY_ARRAY_API before SciPy loads)
import numpy as np
from crazyflow import Drone, Dynamics
from crazyflow.dynamics import load_params

from refgov.flight.plants.crazyflow_plant import DRONE, crazyflie_fields
from refgov.quadrotor.parameters import QuadrotorParameters

#: Pitch and roll limits, deg, and the tilt of the thrust axis: at 20 deg the rotors need
#: ``hover / cos(20 deg)`` = 0.0856 N of the 0.107 N the margin leaves.
ANGLE_LIMIT_DEG: float = 20.0
#: The factor on the paper's closed-loop poles (see the module docstring).
GAIN_SCALE: float = 0.5
#: The paper's vehicle: arm, m, and angle limit, deg (the defaults of QuadrotorParameters).
PAPER_ARM_M: float = QuadrotorParameters().l
PAPER_LIMIT_DEG: float = 25.0
#: The paper's scenarios: (name, kind, size (radius or scale, m), rate (rad/s), start offset (m)).
SCENARIOS: tuple[tuple[str, str, float, float, tuple[float, float]], ...] = (
    ("paper-b", "circle", 1.8, 1.0, (2.0, 2.0)),
    ("paper-c", "circle", 1.8, 2.0, (0.5, 0.5)),
    ("lemniscate", "lemniscate", 2.5, 1.0, (0.0, 0.0)),
)


def vehicle(cf: dict) -> dict:
    """The vehicle's fields: crazyflow's, the margin, the limits and the slowed gains."""
    fields = crazyflie_fields(cf)
    base = QuadrotorParameters()
    s = GAIN_SCALE
    fields.update({
        "thrust_margin": float(np.asarray(cf["thrust_min"])),
        "theta_max_deg": ANGLE_LIMIT_DEG, "phi_max_deg": ANGLE_LIMIT_DEG,
        "k_p": base.k_p * s, "k3": base.k3 * s, "k2": base.k2 * s**2, "k1": base.k1 * s**3,
    })  # fmt: skip
    QuadrotorParameters.from_mapping(fields)  # valid, or the script stops here
    return fields


def scaled(fields: dict) -> list[tuple[str, dict, dict]]:
    """The scenarios scaled to the vehicle: (name, [scenario] table, [trajectory] table)."""
    size = fields["l"] / PAPER_ARM_M
    rate = math.sqrt(math.tan(math.radians(ANGLE_LIMIT_DEG)) / math.tan(math.radians(PAPER_LIMIT_DEG)) / size)
    out = []
    for name, kind, length, w, offset in SCENARIOS:
        key = "radius" if kind == "circle" else "scale"
        traj = {"kind": kind, key: length * size, "rate": w * rate}
        out.append((name, {"start_offset": [offset[0] * size, offset[1] * size], "duration": 20.0}, traj))
    return out


#: The robust design measured on the Crazyflie (docs/crazyflow.md): the tilt loop's, with the
#: wind and the speed rows scaled down to the vehicle.
ROBUST: dict = {"wind_max": [0.5, 0.5], "model_mismatch": "nonlinear", "inner_loop": "tilt",
                "rate_max_deg_s": 75.0, "speed_max_mps": 2.0}


def campaign(fields: dict) -> str:
    """A campaign of the Crazyflie (the campaign spec's default distributions scaled as the
    scenarios are) on the design, nonlinear and crazyflow plants with :data:`ROBUST`."""
    size = fields["l"] / PAPER_ARM_M
    rate = math.sqrt(math.tan(math.radians(ANGLE_LIMIT_DEG)) / math.tan(math.radians(PAPER_LIMIT_DEG)) / size)

    def pair(lo: float, hi: float, f: float) -> str:
        return f"[{lo * f!r}, {hi * f!r}]"

    robust = ", ".join(f"{k} = {v!r}".replace("'", '"') for k, v in ROBUST.items())
    return (
        "count = 200\nseed = 29\nduration_s = 10.0\n"
        'plants = ["design", "nonlinear", "crazyflow"]\n'
        f"designs = [{{ {robust} }}]\n\n[parameters]\n" + _toml(fields)
        + '\n[trajectory]\nkinds = ["circle", "ramp", "lemniscate", "waypoints"]\n'
        f"circle = {{ radius = {pair(1.0, 2.5, size)}, rate = {pair(0.5, 2.5, rate)} }}\n"
        f"ramp = {{ radius = {pair(1.0, 2.5, size)}, rate_start = {pair(0.3, 1.0, rate)}, "
        f"rate_end = {pair(1.0, 2.5, rate)}, ramp_duration = [5.0, 15.0] }}\n"
        f"lemniscate = {{ scale = {pair(1.5, 3.0, size)}, rate = {pair(0.3, 1.0, rate)} }}\n"
        f"waypoints = {{ points = [3, 6], extent = {pair(1.0, 4.0, size)}, speed = {pair(0.5, 2.5, size * rate)} }}\n"
        f"\n[start]\noffset = {pair(0.0, 0.5, size)}\n"
        '\n[wind]\nkinds = ["none", "constant", "steps", "sine"]\nconstant = [0.0, 0.5]\nsteps = [0.0, 0.5]\n'
        "sine = { amplitude = [0.0, 0.5], period = [2.0, 10.0] }\n"
    )


def _toml(fields: dict) -> str:
    lines = []
    for key, value in fields.items():
        lines.append(f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {float(value)!r}")
    return "\n".join(lines) + "\n"


def _table(name: str, table: dict) -> str:
    body = []
    for key, value in table.items():
        if isinstance(value, str):
            body.append(f'{key} = "{value}"')
        elif isinstance(value, list):
            body.append(f"{key} = [{', '.join(repr(float(x)) for x in value)}]")
        else:
            body.append(f"{key} = {float(value)!r}")
    return f"\n[{name}]\n" + "\n".join(body) + "\n"


def main(out_dir: Path) -> list[Path]:
    """Write the vehicle and the scaled scenarios into ``out_dir``; return the paths."""
    cf = {k: np.asarray(v, dtype=float) for k, v in load_params(Dynamics.first_principles, Drone[DRONE]).items()}
    fields = vehicle(cf)
    head = (f"# crazyflow {crazyflow.__version__}'s {DRONE} (first_principles), written by "
            "scripts/crazyflie_params.py: do not edit by hand.\n"
            f"# thrust-to-weight {4 * fields['T_max'] / (fields['m'] * fields['g']):.3f}; gains: the paper's "
            f"poles times {GAIN_SCALE} (crazyflow's rotor lag); limits {ANGLE_LIMIT_DEG:g} deg.\n")
    paths = [out_dir / "crazyflie.toml"]
    paths[0].write_text(head + _toml(fields))
    for name, scenario, traj in scaled(fields):
        note = (f"# The paper's {name} scaled to the Crazyflie (scripts/crazyflie_params.py): lengths by "
                f"the arm ratio, rates so R w^2 / (g tan limit) is the paper's.\n"
                f"# refgov simulate custom --config examples/crazyflie-{name}.toml --plant crazyflow\n")
        path = out_dir / f"crazyflie-{name}.toml"
        path.write_text(head + note + _toml(fields) + _table("scenario", scenario) + _table("trajectory", traj))
        paths.append(path)
    path = out_dir / "crazyflie-campaign.toml"
    path.write_text(head + "# refgov campaign examples/crazyflie-campaign.toml --out results/crazyflie-campaign\n"
                    + campaign(fields))
    paths.append(path)
    return paths


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "examples"
    for p in main(target):
        print(p)
