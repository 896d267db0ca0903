"""``implementation = "compiled-c"``: the compiled loops stepping the governor's C export."""

from __future__ import annotations

import dataclasses
import math

import pytest

from refgov.jobs.campaign import CampaignSpec
from refgov.jobs.campaign.flight import flight_row
from refgov.base.errors import ConfigError

pytest.importorskip("numba")


def test_a_compiled_c_flight_has_the_compiled_flight_s_row(default_design) -> None:  # noqa: ANN001
    spec = CampaignSpec.from_mapping({"count": 2, "seed": 4, "duration_s": 4.0,
                                      "plants": ["design", "nonlinear"],
                                      "implementation": "compiled-c",
                                      "wind": {"kinds": ["dryden"], "dryden": [0.3, 0.6]}})
    flights = [f for f in spec.flights() if f.design.governed]
    assert {f.implementation for f in flights} == {"compiled-c"} and len(flights) == 4
    for flight in flights:
        c_row = flight_row(flight, default_design)
        numba_row = flight_row(dataclasses.replace(flight, implementation="compiled"), default_design)
        assert c_row["error"] == numba_row["error"] == ""
        assert (c_row["governor"], numba_row["governor"]) == ("rg-exact-c", "rg-exact")  # which ran
        for key, value in numba_row.items():
            if key in ("implementation", "governor", "task_seconds", "wall_seconds"):
                continue
            if isinstance(value, float) and math.isnan(value):
                assert math.isnan(c_row[key]), key
            elif isinstance(value, float):
                assert c_row[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
            else:
                assert c_row[key] == value, key


def test_compiled_c_is_refused_where_it_cannot_run(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="'implementation'.*exact kappa only"):
        CampaignSpec.from_mapping({"implementation": "compiled-c",
                                   "kappa_method": ["exact", "bisection"]})
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(ConfigError, match=r"'implementation' 'compiled-c' needs a C compiler"):
        CampaignSpec.from_mapping({"implementation": "compiled-c"})
    assert CampaignSpec.from_mapping({"implementation": "compiled"}).implementation == "compiled"
