"""The ``[trajectory]`` table of a config file: any path, flown in place of a scenario's own.

The table names a ``kind`` and its keys (SI units)::

    [trajectory]
    kind = "circle"          # radius (m > 0), rate (rad/s, nonzero), center = [x, y], phase (rad)
    kind = "ramp"            # radius, rate_start, rate_end (rad/s), ramp_duration (s > 0),
                             #   center, phase
    kind = "lemniscate"      # scale (m > 0), rate (rad/s, nonzero), center, phase
    kind = "helix"           # radius (m > 0), rate (rad/s, nonzero), climb_rate_mps (m/s; < 0
                             #   descends), center, z0 (m, the altitude at t = 0), phase,
                             #   ramp_duration (s > 0; optional: both rates ramp up from 0)
    kind = "waypoints"       # points = [[x, y], ...] (or [[x, y, z], ...]: a 3-D path) and exactly one of
                             #   times = [t_0, ...] (s, strictly increasing, t_0 >= 0) or
                             #   cruise_speed_mps (m/s > 0; 'speed' is the older name);
                             # stop_at_waypoints = true: straight legs, at rest at each point,
                             #   and then accel_max_mps2 (m/s^2 > 0) may bound the acceleration
    kind = "samples"         # file = "path.csv" (t, x, y or t, x, y, z; relative to the config file's folder),
                             #   smoothing (m^2 >= 0, default 0: interpolate), hold = "rest"
                             #   (stop at the last sample) or "last" (fly on at its velocity);
                             #   without hold, a path flown past a moving end gets a warning

``center`` defaults to ``[0, 0]`` and ``phase`` to 0. ``helix``, waypoints ``[x, y, z]`` and
samples with a ``z`` column climb and descend (3-D references, :mod:`refgov.quadrotor.vertical`):
the planar part is governed as any path, the altitude is followed by the rigid-body plants'
altitude loop. ``waypoints`` fly a
:class:`~refgov.quadrotor.trajectories.MinimumSnapPath` (at rest at both ends, the drone waits at the first
point until ``t_0``; through the points without stopping, so it rounds the corners off and may
swing outside them), or with ``stop_at_waypoints = true`` a
:class:`~refgov.quadrotor.legs.RestToRestPath`: straight legs, at rest at every point, timed from
the cruise speed and the acceleration limit by
``T_i = max(315/128 L_i / v, sqrt(9.372 L_i / a))`` (:func:`refgov.quadrotor.legs.rest_to_rest_durations`:
the reference's speed stays within ``v`` and its acceleration within ``a``); ``samples`` a quintic :class:`~refgov.quadrotor.trajectories.SplinePath`. Every
problem raises :class:`~refgov.base.errors.ConfigError` with one sentence naming ``trajectory.<key>``
(or the CSV file).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.validate import did_you_mean, finite_number, number_pair, unknown_keys
from refgov.io.inputs import read_text
from refgov.quadrotor.flat_output import Trajectory
from refgov.quadrotor.legs import RestToRestPath
from refgov.quadrotor.paths import MinimumSnapPath, SplinePath, as_waypoint_times, as_waypoints
from refgov.quadrotor.trajectories import Circle, Lemniscate, RampedCircle
from refgov.quadrotor.vertical import helix

__all__ = ["TRAJECTORY_KINDS", "trajectory_from_mapping", "read_samples"]

#: For each kind: (required keys, optional keys with their defaults), besides ``kind``.
TRAJECTORY_KINDS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "circle": (("radius", "rate"), {"center": [0.0, 0.0], "phase": 0.0}),
    "ramp": (("radius", "rate_start", "rate_end", "ramp_duration"), {"center": [0.0, 0.0], "phase": 0.0}),
    "lemniscate": (("scale", "rate"), {"center": [0.0, 0.0], "phase": 0.0}),
    "helix": (("radius", "rate", "climb_rate_mps"), {"center": [0.0, 0.0], "z0": 0.0, "phase": 0.0,
                                                     "ramp_duration": None}),
    "waypoints": (("points",), {"times": None, "speed": None, "cruise_speed_mps": None,
                                "accel_max_mps2": None, "stop_at_waypoints": False}),
    "samples": (("file",), {"smoothing": 0.0, "hold": "auto"}),
}


def _key(name: str) -> str:
    return f"'trajectory.{name}'"


def _number(name: str, value: Any, condition: str = "") -> float:
    """A finite number; ``condition`` in ``{"", "positive", "nonzero", "nonnegative"}``."""
    out = finite_number(_key(name), value)
    if condition == "positive" and out <= 0.0:
        raise ConfigError(f"{_key(name)} must be positive, got {out!r}.")
    if condition == "nonzero" and out == 0.0:
        raise ConfigError(f"{_key(name)} must be nonzero (a rate of 0 stands still), got {out!r}.")
    if condition == "nonnegative" and out < 0.0:
        raise ConfigError(f"{_key(name)} must be >= 0, got {out!r}.")
    return out


def _pair(name: str, value: Any) -> tuple[float, float]:
    return number_pair(_key(name), value, what="a pair [x, y] of numbers",
                       item_label=lambda i: _key(f"{name}[{i}]"))


def _renamed(exc: ConfigError) -> ConfigError:
    """Put the ``trajectory.`` prefix on the key a trajectory validator named."""
    text = str(exc)
    for key in ("points", "times", "speed", "cruise_speed_mps", "accel_max_mps2"):
        text = text.replace(f"'{key}", f"'trajectory.{key}")
    return ConfigError(text)


def trajectory_from_mapping(table: Any, base_dir: str | Path = ".") -> Trajectory:
    """Build the trajectory a ``[trajectory]`` table describes (see the module docstring).

    Parameters
    ----------
    table : mapping
        The parsed table.
    base_dir : str or Path
        Folder against which a relative ``file`` of ``kind = "samples"`` is resolved (the config
        file's folder).

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        For an unknown kind, missing or unknown keys, values of the wrong type, not finite or out
        of range, waypoints that repeat or are fewer than 2, times that do not increase, and a
        samples file that cannot be used (:func:`read_samples`).
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"[trajectory] must be a table, got {table!r}.")
    kind = table.get("kind")
    if not isinstance(kind, str) or kind not in TRAJECTORY_KINDS:  # a list or table is no kind
        shown = "missing" if kind is None else repr(kind)
        raise ConfigError(f"{_key('kind')} must be one of {', '.join(TRAJECTORY_KINDS)}; got {shown}.")
    required, optional = TRAJECTORY_KINDS[kind]
    unknown = unknown_keys(table, (*required, *optional), skip=("kind",))
    if unknown:
        allowed = ", ".join((*required, *optional))
        hint = did_you_mean(unknown[0], (*required, *optional))
        raise ConfigError(f"Unknown key {_key(unknown[0])} for a [trajectory] of kind {kind!r} "
                          f"(allowed: {allowed}){hint or '.'}")
    missing = [k for k in required if k not in table]
    if missing:
        raise ConfigError(f"A [trajectory] of kind {kind!r} needs {_key(missing[0])}.")
    values = {**optional, **{k: v for k, v in table.items() if k != "kind"}}

    if kind in ("circle", "ramp", "lemniscate"):
        center, phase = _pair("center", values["center"]), _number("phase", values["phase"])
        if kind == "circle":
            return Circle(_number("radius", values["radius"], "positive"),
                          _number("rate", values["rate"], "nonzero"), center, phase)
        if kind == "ramp":
            return RampedCircle(_number("radius", values["radius"], "positive"),
                                _number("rate_start", values["rate_start"]),
                                _number("rate_end", values["rate_end"]),
                                _number("ramp_duration", values["ramp_duration"], "positive"),
                                center, phase)
        return Lemniscate(_number("scale", values["scale"], "positive"),
                          _number("rate", values["rate"], "nonzero"), center, phase)
    if kind == "helix":
        ramp = values["ramp_duration"]
        return helix(_number("radius", values["radius"], "positive"),
                     _number("rate", values["rate"], "nonzero"),
                     _number("climb_rate_mps", values["climb_rate_mps"]),
                     _pair("center", values["center"]), _number("z0", values["z0"]),
                     _number("phase", values["phase"]),
                     None if ramp is None else _number("ramp_duration", ramp, "positive"))
    if kind == "waypoints":
        return _waypoints(values)
    # samples
    file = values["file"]
    if not isinstance(file, str) or not file.strip():
        raise ConfigError(f"{_key('file')} must be the path of a CSV file, got {file!r}.")
    path = Path(file).expanduser()
    if not path.is_absolute():
        path = Path(base_dir) / path
    smoothing = _number("smoothing", values["smoothing"], "nonnegative")
    hold = values["hold"]
    if not isinstance(hold, str) or hold not in ("rest", "last", "auto"):
        raise ConfigError(f"{_key('hold')} must be \"rest\" (stop at the last sample) or \"last\" "
                          f"(fly on at its velocity), got {hold!r}.")
    t, xy = read_samples(path)
    try:
        return SplinePath(t, xy, smoothing, hold)
    except ConfigError as exc:
        raise ConfigError(f"Samples file {path}: {exc}") from None


def _waypoints(values: dict[str, Any]) -> Trajectory:
    """The ``waypoints`` kind: a minimum-snap path, or rest-to-rest legs (module docstring)."""
    stop = values["stop_at_waypoints"]
    if not isinstance(stop, bool):
        raise ConfigError(f"{_key('stop_at_waypoints')} must be true or false, got {stop!r}.")
    if values["speed"] is not None and values["cruise_speed_mps"] is not None:
        raise ConfigError(f"Give either {_key('cruise_speed_mps')} or {_key('speed')} (the same "
                          "cruise speed, m/s), not both.")
    speed_key = "speed" if values["speed"] is not None else "cruise_speed_mps"
    has_times, has_speed = values["times"] is not None, values[speed_key] is not None
    if has_times == has_speed:
        raise ConfigError("A [trajectory] of kind 'waypoints' needs exactly one of "
                          f"{_key('times')} and {_key('cruise_speed_mps')} (or its older name "
                          f"{_key('speed')}).")
    accel = values["accel_max_mps2"]
    if accel is not None and not (stop and has_speed):
        raise ConfigError(f"{_key('accel_max_mps2')} times the legs of 'stop_at_waypoints = true' "
                          f"from {_key('cruise_speed_mps')}; "
                          + ("give the speed instead of the times." if stop else
                             "set stop_at_waypoints = true, or leave it out."))
    try:
        points = as_waypoints(values["points"])
        if has_times:
            times = as_waypoint_times(values["times"], points.shape[0])
            return RestToRestPath(points, times) if stop else MinimumSnapPath(points, times)
        speed = _number(speed_key, values[speed_key], "positive")
        if stop:
            return RestToRestPath.from_limits(
                points, speed, None if accel is None else _number("accel_max_mps2", accel, "positive"))
        return MinimumSnapPath.from_speed(points, speed)
    except ConfigError as exc:
        raise _renamed(exc) from None


def _float_or_none(field: str) -> float | None:
    try:
        return float(field.strip())
    except ValueError:
        return None


def read_samples(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV of ``t, x, y`` (s, m, m) or ``t, x, y, z``, one sample a line, an optional header line.

    Blank lines are skipped. The first line is a header when none of its fields is a number. The
    first sample sets the columns: 3 (planar) or 4 (with the altitude ``z``, m, up: a 3-D path);
    every later one must have as many.

    Returns
    -------
    t : ndarray, shape (n,)
    xy : ndarray, shape (n, 2) or (n, 3)
        ``[x, y]`` or ``[x, y, z]``.

    Raises
    ------
    ConfigError
        Naming the file and the problem: missing or unreadable, not UTF-8, empty, a first sample
        without 3 or 4 fields, a later line with another number of fields than the first sample
        or with a field that is not a number, a value that is not finite, times that do not
        increase strictly, fewer than ``SplinePath.degree + 1`` samples.
    """
    p = Path(path)
    text = read_text(p, "samples file")  # the one input boundary: size, binary, UTF-8
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip()]
    if not lines:
        raise ConfigError(f"Samples file {p} is empty.")
    rows: list[list[float]] = []
    width = 0
    for index, (number, line) in enumerate(lines):
        parsed = [_float_or_none(f) for f in line.split(",")]
        if index == 0 and all(v is None for v in parsed):
            continue  # a header line: no field is a number
        if any(v is None for v in parsed):
            raise ConfigError(f"Samples file {p}, line {number}: {line.strip()!r} holds a field "
                              "that is not a number.")
        values = [float(v) for v in parsed if v is not None]
        if not width and len(values) not in (3, 4):
            raise ConfigError(f"Samples file {p}, line {number}: expected 3 columns (t, x, y) or 4 "
                              f"(t, x, y, z), got {len(values)}.")
        width = width or len(values)
        if len(values) != width:
            names = "t, x, y, z" if width == 4 else "t, x, y"
            raise ConfigError(f"Samples file {p}, line {number}: expected {width} columns ({names}) "
                              f"as in the first sample, got {len(values)}.")
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"Samples file {p}, line {number}: the values must be finite, "
                              f"got {line.strip()!r}.")
        rows.append(values)
    if not rows:
        raise ConfigError(f"Samples file {p} holds a header but no samples.")
    data = np.array(rows, dtype=float)
    t, xy = data[:, 0], data[:, 1:]
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ConfigError(f"Samples file {p}: the times must increase strictly, but sample {i + 1} "
                          f"(t = {t[i]:.6g} s) follows t = {t[i - 1]:.6g} s.")
    need = SplinePath.degree + 1
    if t.size < need:
        raise ConfigError(f"Samples file {p} holds {t.size} samples; a degree-{SplinePath.degree} "
                          f"spline needs at least {need}.")
    return t, xy
