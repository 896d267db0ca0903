"""One wind type from spec to design (issue 22): the wind a flight flies bounds the one designed for."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.wind import make_wind
from refgov.flight.wind_spec import WindSpec as FlightWindSpec
from refgov.jobs.campaign.designs import check_disturbance
from refgov.quadrotor.config import read_config
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec as RobustDisturbanceSpec
from refgov.quadrotor.robust import disturbance_bounds
from refgov.quadrotor.wind_spec import WindSpec

TS = 0.01
HORIZON = 600.0  # s: 10 minutes, hundreds of steps per axis


def _flown_max(spec: str, **options: object) -> np.ndarray:
    """``[max |w_x|, max |w_y|]`` of the flown wind on a fine grid over a long horizon, seed 0..2."""
    out = np.zeros(2)
    for seed in range(3):
        wind = make_wind(spec, seed=seed, duration=HORIZON, sample_time=TS, **options)
        t = np.arange(0.0, wind.horizon, TS / 2)
        out = np.maximum(out, np.abs(wind.velocity(t)).max(axis=0))
        for t_scalar in t[:: 997]:  # the scalar path (ODE right-hand sides) too
            out = np.maximum(out, np.abs(wind.velocity(float(t_scalar))))
    return out


@pytest.mark.parametrize(
    ("spec", "options", "expected"),
    [
        ("none", {}, (0.0, 0.0)),
        ("constant:2,-1.5", {}, (2.0, 1.5)),
        ("constant:0,3", {}, (0.0, 3.0)),
        ("sine:1.5,4", {}, (1.5, 1.5)),  # AMP [sin, cos]: both axes reach AMP
        ("sine:2,7.3", {}, (2.0, 2.0)),
        ("steps:2", {}, (2.0, 2.0)),  # each axis uniform in [-MAX, MAX]
        ("steps:1.2", {"vertices": True}, (1.2, 1.2)),  # +-MAX only
        ("steps:0.8", {"hold_min": 0.1, "hold_max": 0.5}, (0.8, 0.8)),
    ],
)
def test_the_bound_holds_for_the_flown_wind_and_is_reached(spec: str, options: dict, expected: tuple) -> None:
    parsed = WindSpec.parse(spec)
    assert parsed.wind_max == expected == parsed.bound()
    flown = _flown_max(spec, **options)
    bound = np.array(expected)
    assert np.all(flown <= bound), (flown, bound)
    assert np.all(flown >= 0.97 * bound), (flown, bound)  # the least box: reached to within 3 %


def test_a_flown_wind_knows_its_box_clip_included() -> None:
    steps = make_wind("steps:2", duration=10.0, sample_time=TS)
    assert steps.wind_max == (2.0, 2.0)
    assert steps.clipped((1.0, 3.0)).wind_max == (1.0, 2.0)
    gusts = make_wind("dryden:1", duration=10.0, sample_time=TS, clip=(1.5, 2.5))
    assert gusts.wind_max == (1.5, 2.5)
    assert np.all(np.abs(gusts.velocity(np.arange(0.0, gusts.horizon, TS))) <= (1.5, 2.5))
    with pytest.raises(ConfigError, match="bounded wind .* or a clip"):
        make_wind("dryden:1", duration=10.0, sample_time=TS).wind_max


def test_the_spec_moved_below_and_every_import_still_works() -> None:
    assert FlightWindSpec is WindSpec and RobustDisturbanceSpec is DisturbanceSpec
    assert WindSpec.__module__ == "refgov.quadrotor.wind_spec"


@pytest.mark.parametrize("wind", ["steps:2", WindSpec.parse("steps:2")])
def test_a_design_for_a_wind_is_one_for_its_box(wind: object) -> None:
    params = QuadrotorParameters()
    spec = DisturbanceSpec(wind=wind)
    assert spec.wind == WindSpec.parse("steps:2") and spec.wind_max == (2.0, 2.0)
    box = DisturbanceSpec(wind_max=(2.0, 2.0))
    a, b = disturbance_bounds(params, spec), disturbance_bounds(params, box)
    assert np.array_equal(a.lon, b.lon) and np.array_equal(a.lat, b.lat)
    assert (a.eta_up, a.eta_down) == (b.eta_up, b.eta_down)
    assert DisturbanceSpec.from_mapping(spec.to_dict()) == spec
    assert spec.to_dict()["wind"] == "steps:2" and "wind_max" not in spec.to_dict()
    assert "steps:2" in spec.describe() and spec.describe().startswith("wind_max = [2, 2] m/s")
    # dataclasses.replace passes the derived wind_max back in: it agrees, so it is accepted
    assert dataclasses.replace(spec, rate_max_deg_s=90.0).wind_max == (2.0, 2.0)


def test_for_wind_takes_a_spec_or_the_flown_wind() -> None:
    assert DisturbanceSpec.for_wind("constant:2,-1").wind_max == (2.0, 1.0)
    sine = DisturbanceSpec.for_wind(make_wind("sine:1.5,4", duration=5.0), model_mismatch="nonlinear")
    assert sine.wind == WindSpec.parse("sine:1.5,4") and sine.wind_max == (1.5, 1.5)
    assert sine.model_mismatch == "nonlinear"
    clipped = DisturbanceSpec.for_wind(make_wind("dryden:1,2,0", duration=5.0, clip=(2.5, 1.0)))
    assert clipped.wind is None and clipped.wind_max == (2.5, 1.0)
    assert DisturbanceSpec.for_wind("none").is_none


def test_the_box_alone_works_as_before() -> None:
    spec = DisturbanceSpec(wind_max=(2.0, 2.0))
    assert spec.wind is None and spec.to_dict()["wind_max"] == [2.0, 2.0] and "wind" not in spec.to_dict()
    # the cache key of a box design is what it was before the wind key existed
    assert spec.fingerprint() == "403be927b9f11cebb6b5545ab9466fea3e37656e6682cd38ac3edabc6e1e3818"
    assert DisturbanceSpec().wind_max == (0.0, 0.0) and DisturbanceSpec().is_none


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wind": "dryden:1"}, r"'dryden:1' has no bound .* bounded wind .* or a clip"),
        ({"wind": "gale:3"}, "unknown kind"),
        ({"wind": 3}, r"'disturbance.wind' must be a wind spec string"),
        ({"wind": "steps:2", "wind_max": (1.0, 2.0)}, r"not the bound \[2.0, 2.0\] m/s of 'disturbance.wind'"),
        ({"wind": "steps:2", "wind_max": "2,2"}, "two numbers"),
    ],
)
def test_bad_winds_are_one_config_error(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        DisturbanceSpec(**kwargs)


def test_a_table_takes_wind_or_wind_max_not_both() -> None:
    assert DisturbanceSpec.from_mapping({"wind": "steps:2"}).wind_max == (2.0, 2.0)
    with pytest.raises(ConfigError, match=r"takes 'wind' .* or 'wind_max' .* not both"):
        DisturbanceSpec.from_mapping({"wind": "steps:2", "wind_max": [2.0, 2.0]})
    with pytest.raises(ConfigError, match="Campaign key 'designs'.*not both"):
        check_disturbance({"wind": "steps:2", "wind_max": [2.0, 2.0]})
    assert check_disturbance({"wind": "sine:1,3"}).wind_max == (1.0, 1.0)


def test_the_config_file_takes_a_wind(tmp_path) -> None:  # noqa: ANN001
    path = tmp_path / "robust.toml"
    path.write_text('[disturbance]\nwind = "steps:2"\nmodel_mismatch = "none"\n')
    config = read_config(path)
    assert config.disturbance == DisturbanceSpec(wind="steps:2")
    assert config.disturbance.wind_max == (2.0, 2.0)
    path.write_text('[disturbance]\nwind = "steps:2"\nwind_max = [2.0, 2.0]\n')
    with pytest.raises(ConfigError, match="not both"):
        read_config(path)
    path.write_text('[disturbance]\nwind = "dryden:1"\n')
    with pytest.raises(ConfigError, match="or a clip"):
        read_config(path)
