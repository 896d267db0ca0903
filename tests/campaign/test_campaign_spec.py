"""Campaign files: defaults, seeded draws, stable flight ids, and one-line errors naming the key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from refgov.jobs.campaign import CampaignSpec, Distribution, load_campaign
from refgov.jobs.campaign import designs as designs_mod
from refgov.jobs.campaign.spec import SPATIAL_KINDS, TRAJECTORY_KINDS, DesignChoice
from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.wind import WindSpec

MINIMAL = 'count = 300\nseed = 7\nduration_s = 10.0\nplants = ["design", "nonlinear"]\n'


def test_the_issues_minimal_file_is_a_whole_campaign(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(MINIMAL)
    spec = load_campaign(path)
    flights = spec.flights()
    assert len(flights) == 300 * 2
    assert [f.plant for f in flights[:4]] == ["design", "nonlinear", "design", "nonlinear"]
    assert {f.design.label for f in flights} == {"nominal"}
    assert {f.duration_s for f in flights} == {10.0}
    assert len({f.id for f in flights}) == len(flights)
    kinds = {f.case.trajectory_kind for f in flights}
    # every default kind is drawn in 300 cases (the 3-D kinds only when named)
    assert kinds == set(TRAJECTORY_KINDS) - set(SPATIAL_KINDS)
    # the same file, the same flights; the spec round-trips through its recorded form
    assert [f.id for f in load_campaign(path).flights()] == [f.id for f in flights]
    assert CampaignSpec.from_mapping(spec.to_dict()) == spec
    # a larger count adds cases without changing the first ones
    more = CampaignSpec.from_mapping({**spec.to_dict(), "count": 310}).flights()
    assert [f.id for f in more[:600]] == [f.id for f in flights]


def test_vehicles_take_the_config_s_names() -> None:
    """[vehicles] says m and theta_max_deg as the config does (issue 24); mass is still read."""
    spec = CampaignSpec.from_mapping({"count": 4, "vehicles": {"m": [0.61, 0.7], "theta_max_deg": [20.0]}})
    vehicles = spec.vehicle_list()
    assert sorted(v.m for v in vehicles) == [0.61, 0.7]
    assert {v.theta_max for v in vehicles} == {math.radians(20.0)}
    old = CampaignSpec.from_mapping({"count": 4, "vehicles": {"mass": [0.61, 0.7], "theta_max_deg": [20.0]}})
    assert old.vehicle_list() == vehicles


def test_draws_follow_their_distributions() -> None:
    spec = CampaignSpec.from_mapping({
        "count": 400, "seed": 3,
        "vehicles": {"mass": [0.61, 0.7], "d_x": [0.5]},
        "trajectory": {"kinds": ["circle", "waypoints"],
                       "circle": {"radius": {"distribution": "loguniform", "low": 1.0, "high": 2.0},
                                  "rate": {"distribution": "choice", "values": [0.5, 1.5]},
                                  "phase": 0.25},
                       "waypoints": {"points": [2, 4], "extent": 3.0, "speed": [1.0, 2.0]}},
        "start": {"offset": [0.1, 0.3], "velocity": {"distribution": "fixed", "value": 0.5}},
        "wind": {"kinds": ["constant", "steps", "dryden", "sine"]},
        "kappa_method": ["exact", "bisection"],
    })
    cases = spec.cases()
    assert {c.vehicle.m for c in cases} == {0.61, 0.7} and {c.vehicle.d_x for c in cases} == {0.5}
    circles = [c for c in cases if c.trajectory_kind == "circle"]
    radii = np.array([c.trajectory_value("radius") for c in circles])
    assert radii.min() >= 1.0 and radii.max() <= 2.0
    assert {c.trajectory_value("rate") for c in circles} == {0.5, 1.5}
    assert {c.trajectory_value("phase") for c in circles} == {0.25}
    paths = [c for c in cases if c.trajectory_kind == "waypoints"]
    assert {int(c.trajectory_value("points")) for c in paths} == {2, 3, 4}
    for c in paths:
        pts = c.waypoints()
        assert pts.shape == (int(c.trajectory_value("points")), 2) and np.all(np.abs(pts) <= 3.0)
        assert c.build_trajectory().points.shape == pts.shape
    offsets = np.array([math.hypot(*c.offset) for c in cases])
    assert offsets.min() >= 0.1 - 1e-12 and offsets.max() <= 0.3 + 1e-12
    assert np.allclose([math.hypot(*c.velocity) for c in cases], 0.5, rtol=1e-12)
    for c in cases:
        spec_ = WindSpec.parse(c.wind_spec)
        assert spec_.kind == c.wind_kind
        if c.wind_kind == "constant":
            assert math.hypot(*spec_.values) == pytest.approx(c.wind_strength, rel=1e-12)
        assert 0.0 <= c.wind_strength <= 2.0
    assert {c.kappa_method for c in cases} == {"exact", "bisection"}
    # the start: at the reference plus the offset, with the drawn velocity
    c = cases[0]
    s0 = c.initial_state(c.build_trajectory())
    np.testing.assert_allclose(s0[:2] - c.build_trajectory().flat(0.0).pos, c.offset, atol=1e-12)
    assert (s0[2], s0[5]) == c.velocity


def test_integer_uniform_draws_every_whole_number() -> None:
    d = Distribution.parse("x", [2, 5], integer=True)
    rng = np.random.default_rng(0)
    assert {d.draw(rng) for _ in range(400)} == {2.0, 3.0, 4.0, 5.0}


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("colour = 'red'\n", "colour"),
        ("[trajectory]\nkinds = ['circle']\nspiral = { radius = 1.0 }\n", "trajectory.spiral"),
        ("[trajectory.circle]\nradius = [1.0, 2.0]\nwobble = 3\n", "trajectory.circle.wobble"),
        ("[start]\noffset = { distribution = 'gauss', low = 0.0, high = 1.0 }\n", "start.offset"),
        ("[trajectory.circle]\nrate = [2.5, 1.0]\n", "trajectory.circle.rate"),
        ("[wind]\nkinds = ['steps']\nsteps = [3.0, 1.0]\n", "wind.steps"),
        ("count = 0\n", "count"),
        ("count = -3\n", "count"),
        ("count = 2.5\n", "count"),
        ("plants = ['design', 'jet']\n", "plants"),
        ("designs = ['optimal']\n", "designs[0]"),
        ("designs = [{ wind_max = [2.0, 2.0], colour = 1 }]\n", "designs[0].colour"),
        ("kappa_method = 'newton'\n", "kappa_method"),
        ("[vehicles]\nmass = [5.0]\n", "vehicles"),
        ("[vehicles]\nwingspan = [1.0]\n", "vehicles.wingspan"),
        ("[vehicles]\nmass = [0.6]\nm = [0.7]\n", "vehicles.mass"),
        ("[parameters]\nT_max = -1.0\n", "parameters"),
        ("[trajectory.waypoints]\npoints = [1, 3]\n", "trajectory.waypoints.points"),
        ("[trajectory.waypoints]\npoints = [2.5, 3]\n", "trajectory.waypoints.points"),
        ("[trajectory.circle]\nradius = [-1.0, 2.0]\n", "trajectory.circle.radius"),
        ("[start]\noffset = [0.0, 1.0, 2.0]\n", "start.offset"),
        ("[start]\noffset = { distribution = 'loguniform', low = 0.0, high = 1.0 }\n", "start.offset"),
        ("duration_s = 0.001\n", "duration_s"),
        ("implementation = 'fortran'\n", "implementation"),
        ("[wind]\nkinds = ['hurricane']\n", "wind.kinds"),
        # physical sense, judged on the upper ends (refgov.quadrotor.limits)
        ("[wind]\nkinds = ['constant']\nconstant = [0.0, 1e300]\n", "wind.constant"),
        ("[wind]\nkinds = ['sine']\nsine = { amplitude = 200.0 }\n", "wind.sine.amplitude"),
        ("[start]\nvelocity = 1e10\n", "start.velocity"),
        ("duration_s = 1.0\n[start]\noffset = [0.0, 1e308]\n", "start.offset"),
        ("[trajectory]\nkinds = ['circle']\ncircle = { radius = 1e300 }\n", "trajectory.circle"),
        ("[trajectory]\nkinds = ['ramp']\nramp = { radius = 2.0, rate_end = 1e3 }\n", "trajectory.ramp"),
        ("[trajectory]\nkinds = ['waypoints']\nwaypoints = { speed = 400.0 }\n", "trajectory.waypoints"),
        ("count = 600000\nplants = ['design', 'nonlinear']\n", "count"),
        ("policies = ['mpc']\n", "policies"),
        ("policies = ['none']\n", "policies"),
        ("policies = ['erg']\ndesigns = ['none']\n", "policies"),
    ],
)
def test_bad_campaign_files_name_the_key_in_one_line(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_campaign(path)
    message = str(info.value)
    assert "\n" not in message and message.endswith(".")
    assert f"'{key}" in message, message


def test_the_start_limits_are_the_slowest_vehicle_s() -> None:
    """The upper ends are judged against refgov.quadrotor.limits' top speed of the slowest vehicle (the one
    with the most drag), plus the wind's top speed; just inside is accepted."""
    from refgov.quadrotor.limits import start_speed_limits

    heavy = QuadrotorParameters(m=1.2)
    speed = min(min(start_speed_limits(QuadrotorParameters(m=m), 2.0)) for m in (0.61, 1.2))
    assert speed == pytest.approx(min(start_speed_limits(heavy, 2.0)), rel=1e-12)
    base = {"duration_s": 2.0, "vehicles": {"mass": [0.61, 1.2]},
            "wind": {"kinds": ["none", "constant"], "constant": [0.0, 2.0]}}
    CampaignSpec.from_mapping({**base, "start": {"velocity": 0.999 * speed, "offset": 1.99 * speed}})
    with pytest.raises(ConfigError, match="start.velocity"):
        CampaignSpec.from_mapping({**base, "start": {"velocity": 1.001 * speed}})
    with pytest.raises(ConfigError, match="start.offset"):
        CampaignSpec.from_mapping({**base, "start": {"offset": 2.01 * speed}})


def test_a_plant_that_is_not_installed_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    import refgov.jobs.campaign.spec as spec_mod

    monkeypatch.setattr(spec_mod, "available", lambda module: module != "rotorpy")
    with pytest.raises(ConfigError, match="'plants'.*rotorpy.*not installed"):
        CampaignSpec.from_mapping({"plants": ["design", "rotorpy"]})
    monkeypatch.setattr(spec_mod, "available", lambda module: module != "numba")
    with pytest.raises(ConfigError, match="'implementation'.*numba"):
        CampaignSpec.from_mapping({})
    assert CampaignSpec.from_mapping({"implementation": "reference"}).implementation == "reference"


def test_robust_designs_go_through_one_function(monkeypatch: pytest.MonkeyPatch) -> None:
    """A disturbance table is checked when the file is read, then passed through as a
    DisturbanceSpec."""
    from refgov.quadrotor.robust import DisturbanceSpec

    table = {"wind_max": [2.0, 2.0], "model_mismatch": "nonlinear"}
    with pytest.raises(ConfigError, match="'designs'.*wind_max"):
        CampaignSpec.from_mapping({"designs": ["nominal", {"wind_max": [-1.0, 2.0]}]})
    with pytest.raises(ConfigError, match="'designs.*gusts"):
        CampaignSpec.from_mapping({"designs": [{"gusts": 2}]})
    seen = {}

    def design_envelope(params, lifting="full", *, cache=None, disturbance=None):  # noqa: ANN001, ANN202
        seen.update(params=params, lifting=lifting, disturbance=disturbance)
        return "a robust design"

    monkeypatch.setattr(designs_mod, "design_envelope", design_envelope)
    spec = CampaignSpec.from_mapping({"designs": ["nominal", table, "none"], "count": 2})
    flights = spec.flights()
    labels = [f.design.label for f in flights[:3]]
    assert labels == ["nominal", 'robust(model_mismatch="nonlinear";wind_max=[2.0, 2.0])', "none"]
    keys = [f.design_key for f in flights[:3]]
    assert keys[0] != keys[1] and keys[2] is None and flights[3].design_key == keys[0]
    assert designs_mod.build_design(spec.parameters, "full", flights[1].design.disturbance_mapping()) \
        == "a robust design"
    assert seen["disturbance"] == DisturbanceSpec.from_mapping(table) and seen["lifting"] == "full"
    assert DesignChoice.parse("d", table) == flights[1].design


def test_flight_ids_change_with_what_determines_the_flight() -> None:
    base = CampaignSpec.from_mapping({"count": 3, "seed": 1})
    ids = [f.id for f in base.flights()]
    for change in ({"seed": 2}, {"duration_s": 10.0}, {"implementation": "reference"},
                   {"parameters": {"angle_margin_deg": 1.0}}, {"lifting": "minimal"}):
        other = CampaignSpec.from_mapping({"count": 3, "seed": 1, **change})
        assert not set(ids) & {f.id for f in other.flights()}, change


def test_policies_pair_with_designs_and_keep_rg_ids() -> None:
    """Set policies fly every governed design, the others once with the nominal entry; rg's
    flights keep the ids they had without the key, the others fly through simulate."""
    designs = ["nominal", {"wind_max": [1.0, 1.0]}, "none"]
    spec = CampaignSpec.from_mapping({"count": 2, "seed": 1, "designs": designs,
                                      "policies": ["rg", "cg", "erg", "cbf"]})
    pairs = [(d.label.split("(")[0], p) for d, p in spec.design_policies()]
    assert pairs == [("nominal", "rg"), ("nominal", "cg"), ("robust", "rg"), ("robust", "cg"),
                     ("none", "none"), ("nominal", "erg"), ("nominal", "cbf")]
    flights = spec.flights()
    assert len(flights) == spec.flight_count == 2 * len(pairs)
    plain = CampaignSpec.from_mapping({"count": 2, "seed": 1, "designs": designs})
    rg_ids = {f.id for f in flights if f.policy == "rg"}
    assert rg_ids == {f.id for f in plain.flights()}  # 'none' flights included (policy "rg")
    others = [f for f in flights if f.policy in ("cg", "erg", "cbf")]
    assert len({f.id for f in others}) == len(others) and not rg_ids & {f.id for f in others}
    assert {f.implementation for f in others} == {"reference"}
