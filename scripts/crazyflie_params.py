"""Write examples/crazyflie.toml (and its scaled scenarios) from crazyflow's own cf2x_L250 model.

Usage (needs the extra ``refgov[crazyflow]``)::

    python scripts/crazyflie_params.py [OUT_DIR]      # default: examples/

It reads crazyflow's first-principles parameters of the ``cf2x_L250`` vehicle from the installed
package (``crazyflow.dynamics.load_params``) and turns them into refgov's fields with
:func:`refgov.flight.plants.crazyflow_plant.crazyflie_fields` (mass, inertia, arm, thrust limit,
torque ratio at hover, drag), which is also what the ``crazyflow`` plant checks a configuration
against. Nothing is typed by hand: the three choices (the thrust margin, the angle limits, the
gains slowed for crazyflow's rotor lag) and the scaling of the scenarios are
:mod:`refgov.flight.crazyflie`'s, said there.

``crazyflie-guarantee.toml``: the vehicle for ``model_mismatch = "crazyflow"`` (its ``tau_m`` and
the lagged loop's gains, :func:`refgov.flight.crazyflie.guarantee_vehicle`) and :data:`GUARANTEE`.

``crazyflie-campaign.toml``: 200 random cases on the design, nonlinear and crazyflow plants with
the robust design :data:`ROBUST`, the campaign's default distributions scaled in the same way.

The scaled scenarios: ``crazyflie-paper-b.toml``, ``-paper-c.toml``, ``-lemniscate.toml``, each
the vehicle plus a ``[scenario]`` and a ``[trajectory]``
(:func:`refgov.flight.crazyflie.scaled_scenarios`).

crazyflow must be imported before SciPy (it needs SciPy's array-API mode), so this script
imports it first, then refgov.
"""

from __future__ import annotations

import sys
from pathlib import Path

import crazyflow  # noqa: F401, I001  (first: it sets SCIPY_ARRAY_API before SciPy loads)
import numpy as np
from crazyflow import Drone, Dynamics
from crazyflow.dynamics import load_params

from refgov.flight.crazyflie import (ANGLE_LIMIT_DEG, GAIN_SCALE, GUARANTEE, ROBUST, crazyflie_vehicle,
                                     guarantee_vehicle, scaled_scenarios, size_and_rate_scales)
from refgov.flight.plants.crazyflow_plant import DRONE
from refgov.quadrotor.parameters import QuadrotorParameters


def campaign(fields: dict) -> str:
    """A campaign of the Crazyflie (the campaign spec's default distributions scaled as the
    scenarios are) on the design, nonlinear and crazyflow plants with :data:`ROBUST`."""
    size, rate = size_and_rate_scales(QuadrotorParameters.from_mapping(fields))

    def pair(lo: float, hi: float, f: float) -> str:
        return f"[{lo * f!r}, {hi * f!r}]"

    robust = ", ".join(f"{k} = {v!r}".replace("'", '"') for k, v in ROBUST.items())
    return (
        "count = 200\nseed = 29\nduration_s = 10.0\n"
        # Not the design plant: it would fly the tilt design's coordinates (tangents), which
        # the campaign's judge reads as Euler angles (docs/crazyflow.md).
        'plants = ["nonlinear", "crazyflow"]\n'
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
    fields = crazyflie_vehicle(cf)
    head = (f"# crazyflow {crazyflow.__version__}'s {DRONE} (first_principles), written by "
            "scripts/crazyflie_params.py: do not edit by hand.\n"
            f"# thrust-to-weight {4 * fields['T_max'] / (fields['m'] * fields['g']):.3f}; gains: the paper's "
            f"poles times {GAIN_SCALE} (crazyflow's rotor lag); limits {ANGLE_LIMIT_DEG:g} deg.\n")
    paths = [out_dir / "crazyflie.toml"]
    paths[0].write_text(head + _toml(fields))
    for name, tables in scaled_scenarios(QuadrotorParameters.from_mapping(fields)).items():
        scenario, traj = tables["scenario"], tables["trajectory"]
        note = (f"# The paper's {name} scaled to the Crazyflie (scripts/crazyflie_params.py): lengths by "
                f"the arm ratio, rates so R w^2 / (g tan limit) is the paper's.\n"
                f"# refgov simulate custom --config examples/crazyflie-{name}.toml --plant crazyflow\n")
        path = out_dir / f"crazyflie-{name}.toml"
        path.write_text(head + note + _toml(fields) + _table("scenario", scenario) + _table("trajectory", traj))
        paths.append(path)
    path = out_dir / "crazyflie-guarantee.toml"
    g = guarantee_vehicle(cf)
    path.write_text(
        head.replace(f"gains: the paper's poles times {GAIN_SCALE} (crazyflow's rotor lag)", "gains: below")
        + f"# model_mismatch = \"crazyflow\": its rotors as a thrust lag tau_m = {g['tau_m']:.4f} s (the middle of its\n"
        "# rates over the design's thrusts), the lagged loop's poles placed at -(d + 1/tau_m) / 4 (refgov.flight.crazyflie).\n"
        "# refgov design --config examples/crazyflie-guarantee.toml   (docs/crazyflow.md: where it stops)\n"
        + _toml(g) + _table("disturbance", GUARANTEE))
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
