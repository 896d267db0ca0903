"""What one campaign flight is: :class:`DesignChoice` (what governs it), :class:`Case` (a draw), :class:`Flight`.

A campaign's cases are its random draws (a vehicle, a trajectory, a start and a wind), each
flown on every plant with every design; a :class:`Flight` is one such triple and knows its row
of the results table, its journal key and the key of the design it shares with other flights
(:func:`design_key`). :mod:`refgov.jobs.campaign.spec` draws the cases from a validated spec.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec
from refgov.jobs.campaign.distributions import _check_keys, _error

__all__ = ["CAMPAIGN_VERSION", "SPATIAL_KINDS", "Case", "DesignChoice", "Flight", "design_key",
           "vehicle_fingerprint"]

#: The trajectory kinds that climb and descend (3-D references; refgov.jobs.campaign.spec).
SPATIAL_KINDS: tuple[str, ...] = ("helix", "climb", "waypoints_3d")

#: Bump when what a flight's row means changes: old journal entries then match no flight.
CAMPAIGN_VERSION = 1
#: A robust design's keys (the disturbance table of the robust design).
_DISTURBANCE_KEYS = tuple(f.name for f in dataclasses.fields(DisturbanceSpec))


_FINGERPRINTS: dict[int, tuple[QuadrotorParameters, str]] = {}


def vehicle_fingerprint(params: QuadrotorParameters) -> str:
    """``params.fingerprint()`` (a JSON dump and a hash), once per parameters object: a
    campaign's flights share their vehicles' objects (kept here, so an id is never reused)."""
    known = _FINGERPRINTS.get(id(params))
    if known is not None and known[0] is params:
        return known[1]
    if len(_FINGERPRINTS) >= 4096:
        _FINGERPRINTS.clear()
    digest = params.fingerprint()
    _FINGERPRINTS[id(params)] = (params, digest)
    return digest


@dataclasses.dataclass(frozen=True)
class DesignChoice:
    """What governs a flight: the nominal sets, none, or a robust design for a disturbance.

    Attributes
    ----------
    name : str
        ``"nominal"``, ``"none"`` or ``"robust"``.
    disturbance : tuple of (str, Any) or None
        The robust design's table (sorted items, lists as tuples); None otherwise.
    """

    name: str
    disturbance: tuple[tuple[str, Any], ...] | None = None

    @classmethod
    def parse(cls, key: str, value: Any) -> DesignChoice:
        """``"nominal"``, ``"none"`` or a disturbance table (its keys checked)."""
        if isinstance(value, str):
            if value not in ("nominal", "none"):
                raise _error(key, f"must be \"nominal\", \"none\" or a robust-design table, got {value!r}.")
            return cls(value)
        if isinstance(value, Mapping):
            table = _check_keys(key, value, _DISTURBANCE_KEYS)
            if not table:
                raise _error(key, "is an empty robust-design table.")
            frozen = tuple(sorted((str(k), _freeze(v)) for k, v in table.items()))
            return cls("robust", frozen)
        raise _error(key, f"must be \"nominal\", \"none\" or a robust-design table, got {value!r}.")

    @property
    def governed(self) -> bool:
        """Whether a governor flies (every design but ``"none"``)."""
        return self.name != "none"

    @property
    def label(self) -> str:
        """The ``design`` column: ``nominal``, ``none`` or ``robust(key=value;...)``."""
        if self.disturbance is None:
            return self.name
        return "robust(" + ";".join(f"{k}={json.dumps(_thaw(v))}" for k, v in self.disturbance) + ")"

    def disturbance_mapping(self) -> dict[str, Any] | None:
        """The disturbance table as plain values (None for nominal and none)."""
        return None if self.disturbance is None else {k: _thaw(v) for k, v in self.disturbance}

    def to_value(self) -> Any:
        """The TOML/JSON form."""
        return self.disturbance_mapping() if self.disturbance is not None else self.name


def _freeze(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), _freeze(v)) for k, v in value.items()))
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


# ------------------------------------------------------------------------------ cases, flights
@dataclasses.dataclass(frozen=True)
class Case:
    """One random draw: a vehicle, a trajectory, a start and a wind.

    Attributes
    ----------
    index : int
        The case number (its generator is ``SeedSequence(seed, spawn_key=(index,))``).
    seed : int
        The seed of the case's random wind (drawn from the case's generator).
    vehicle : QuadrotorParameters
    trajectory_kind : str
    trajectory : tuple of (str, float)
        The drawn trajectory keys (waypoints: ``points``, ``extent``, ``speed``, and the drawn
        coordinates as ``x0, y0, x1, y1, ...``).
    offset, velocity : (float, float)
        Start position minus the reference at t = 0 (m), and the start velocity (m/s).
    wind_kind : str
    wind_strength : float
        The drawn wind number: ``|w|`` (constant), MAX (steps), SIGMA (dryden), AMP (sine), m/s.
    wind_spec : str
        The :class:`refgov.flight.wind.WindSpec` text flown (``"none"`` in still air).
    kappa_method : str
    """

    index: int
    seed: int
    vehicle: QuadrotorParameters
    trajectory_kind: str
    trajectory: tuple[tuple[str, float], ...]
    offset: tuple[float, float]
    velocity: tuple[float, float]
    wind_kind: str
    wind_strength: float
    wind_spec: str
    kappa_method: str

    def trajectory_value(self, name: str) -> float:
        """A drawn trajectory number (NaN when this kind has none of that name)."""
        return dict(self.trajectory).get(name, float("nan"))

    def waypoints(self) -> np.ndarray:
        """The drawn waypoints, (n, 2), m (waypoints kind), or (n, 3) (waypoints_3d)."""
        d = dict(self.trajectory)
        n = int(d["points"])
        axes = "xyz" if self.trajectory_kind == "waypoints_3d" else "xy"
        return np.array([[d[f"{a}{i}"] for a in axes] for i in range(n)])

    @property
    def spatial(self) -> bool:
        """Whether the drawn trajectory climbs or descends (a 3-D kind)."""
        return self.trajectory_kind in SPATIAL_KINDS

    def build_trajectory(self) -> Any:
        """The :class:`refgov.quadrotor.trajectories.Trajectory` of this case."""
        from refgov.quadrotor.paths import MinimumSnapPath
        from refgov.quadrotor.trajectories import Circle, Lemniscate, RampedCircle

        d = dict(self.trajectory)
        if self.trajectory_kind == "helix":
            from refgov.quadrotor.vertical import helix

            return helix(d["radius"], d["rate"], d["climb_rate"], phase=d["phase"],
                         ramp_duration=d["ramp_duration"])
        if self.trajectory_kind == "climb":
            from refgov.quadrotor.legs import RestToRestPath

            return RestToRestPath.from_limits([(0.0, 0.0, 0.0), (0.0, 0.0, d["height"]), (0.0, 0.0, 0.0)],
                                              d["speed"], d["accel"])
        if self.trajectory_kind == "circle":
            return Circle(d["radius"], d["rate"], phase=d["phase"])
        if self.trajectory_kind == "ramp":
            return RampedCircle(d["radius"], d["rate_start"], d["rate_end"], d["ramp_duration"],
                                phase=d["phase"])
        if self.trajectory_kind == "lemniscate":
            return Lemniscate(d["scale"], d["rate"], phase=d["phase"])
        return MinimumSnapPath.from_speed(self.waypoints(), d["speed"])

    def initial_state(self, trajectory: Any) -> np.ndarray:
        """At the reference's position at t = 0 plus the offset, with the drawn velocity."""
        s0 = np.zeros(8)
        s0[:2] = np.asarray(trajectory.flat(0.0).pos, dtype=float) + np.asarray(self.offset)
        s0[2], s0[5] = self.velocity
        return s0

    def describe(self) -> dict[str, Any]:
        """Plain values of everything drawn (for ids and rows)."""
        return {
            "case": self.index, "seed": self.seed, "vehicle": vehicle_fingerprint(self.vehicle),
            "trajectory": self.trajectory_kind,
            "trajectory_values": [[k, repr(float(v))] for k, v in self.trajectory],
            "offset": [repr(float(o)) for o in self.offset],
            "velocity": [repr(float(o)) for o in self.velocity],
            "wind": self.wind_spec, "kappa_method": self.kappa_method,
        }


@dataclasses.dataclass(frozen=True)
class Flight:
    """One flight: a case on one plant with one design.

    Attributes
    ----------
    case : Case
    plant : str
    design : DesignChoice
    lifting, initialisation, implementation : str
        ``implementation`` is ``"reference"`` on RotorPy (it has no compiled loop).
    duration_s : float
    id : str
        Stable hash of everything above (and :data:`CAMPAIGN_VERSION`), the policy included
        when it is not ``rg``.
    policy : str
        The reference policy (:func:`refgov.flight.policies.make_policy`) of a governed flight.
    """

    case: Case
    plant: str
    design: DesignChoice
    lifting: str
    initialisation: str
    implementation: str
    duration_s: float
    id: str = ""
    policy: str = "rg"

    def __post_init__(self) -> None:
        if not self.id:
            described = {
                "version": CAMPAIGN_VERSION, "case": self.case.describe(), "plant": self.plant,
                "design": self.design.label, "lifting": self.lifting,
                "initialisation": self.initialisation, "implementation": self.implementation,
                "duration_s": repr(float(self.duration_s)),
            }
            if self.policy != "rg":  # rg's flights keep the ids they had before policies existed
                described["policy"] = self.policy
            canonical = json.dumps(described, sort_keys=True, separators=(",", ":"))
            object.__setattr__(self, "id", hashlib.sha256(canonical.encode()).hexdigest()[:16])

    @functools.cached_property
    def dimension(self) -> int:
        """3 when the flight flies the 3-D design, else 2: what ``refgov simulate`` would fly
        (:func:`refgov.jobs.three_d.flies_3d`, the same function). A 3-D kind flies it on the
        design plant (nominal, or robust to a wind table), and on the nonlinear and RotorPy
        plants in still air with the nominal design and rg (or none); elsewhere the planar
        design governs and the altitude is followed ungoverned."""
        from refgov.jobs.three_d import flies_3d

        governor = self.policy if self.design.governed else "none"
        wind = None if self.case.wind_spec == "none" else self.case.wind_spec
        return 3 if flies_3d(self.case.spatial, self.plant, self.case.vehicle, governor, wind,
                             self.design.disturbance_mapping()) else 2

    @property
    def design_flown(self) -> str:
        """Which design governs the flight: ``planar``, ``3-D nominal``, ``3-D robust`` or
        ``none`` (the ``design_flown`` column)."""
        if not self.design.governed:
            return "none"
        if self.dimension != 3:
            return "planar"
        return "3-D nominal" if self.design.disturbance is None else "3-D robust"

    @functools.cached_property
    def refusal(self) -> str | None:
        """Why the 3-D design cannot fly this flight (the one line ``refgov simulate`` would
        print: another policy, a model mismatch; :func:`refgov.jobs.three_d.check_design_3d`), or
        None. Such a flight is an error row, and no design is built for it."""
        if self.dimension != 3:
            return None
        from refgov.base.errors import ConfigError
        from refgov.jobs.three_d import check_design_3d

        governor = self.policy if self.design.governed else "none"
        try:
            check_design_3d(governor, self.case.wind_spec, self.design.disturbance_mapping(), None)
        except ConfigError as exc:
            return str(exc)
        return None

    @functools.cached_property
    def design_key(self) -> str | None:
        """What identifies the flight's set design: (vehicle, lifting, disturbance, dimension);
        None without one, or when the flight is refused (:attr:`refusal`; computed once per
        flight: a vehicle's fingerprint is a JSON dump and a hash)."""
        if not self.design.governed or self.refusal is not None:
            return None
        return design_key(self.case.vehicle, self.lifting, self.design.disturbance_mapping(),
                          self.dimension)


def design_key(params: QuadrotorParameters, lifting: str, disturbance: Mapping[str, Any] | None,
               dimension: int = 2) -> str:
    """A stable key of the design ``(params, lifting, disturbance, dimension)``: flights sharing
    it share one set (a planar design's key is what it was before the 3-D design existed)."""
    described: dict[str, Any] = {"vehicle": vehicle_fingerprint(params), "lifting": lifting,
                                 "disturbance": disturbance}
    if dimension != 2:
        described["dimension"] = int(dimension)
    canonical = json.dumps(described, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:20]
