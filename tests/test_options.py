"""Named choices are defined once and give the same one-line error wherever a typo is made."""

from __future__ import annotations

import pytest

from refgov.base.errors import ConfigError
from refgov.base.options import KappaMethod, Lifting, PlantName, choose, values


def test_members_are_their_strings() -> None:
    assert KappaMethod.exact == "exact" and values(Lifting) == ("full", "minimal")
    assert choose(PlantName, "rotorpy", "plant") is PlantName.rotorpy
    assert choose(PlantName, PlantName.design, "plant") is PlantName.design


@pytest.mark.parametrize(
    "call",
    [
        lambda: __import__("refgov.flight.plants", fromlist=["make_plant"]).make_plant(
            "gazebo", __import__("refgov.quadrotor", fromlist=["QuadrotorParameters"]).QuadrotorParameters()),
        lambda: __import__("refgov.quadrotor.design", fromlist=["design_envelope"]).design_envelope(
            __import__("refgov.quadrotor", fromlist=["QuadrotorParameters"]).QuadrotorParameters(), "maximal"),
        lambda: choose(KappaMethod, "newton", "kappa_method"),
    ],
    ids=["plant", "lifting", "kappa"],
)
def test_typos_get_one_sentence_naming_the_choice(call) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError) as info:
        call()
    message = str(info.value)
    assert "must be one of" in message and "got" in message and "\n" not in message
