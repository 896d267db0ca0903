"""The functions the report calls: the plant comparison table and the restoring-margin search."""

from __future__ import annotations

import pytest
from plants_helpers import PARAMS

from refgov.base.errors import ConfigError
from refgov.jobs.validation import plant_comparison, smallest_restoring_margin

ROW_KEYS = {
    "scenario", "plant", "governor", "min_rotor_thrust_N", "max_rotor_thrust_N", "max_abs_pitch_deg",
    "max_abs_roll_deg", "max_angle_deg", "max_tilt_deg", "violations",
    "max_thrust_violation_N", "max_angle_violation_deg", "max_intersample_violation", "saturated_samples",
    "rms_tracking_error_m", "rms_tracking_error_last_5s_m", "final_mean_radius_m", "governor_active_fraction", "envelope_kept",
    "wall_seconds", "inadmissible_steps", "thrust_margin_N", "angle_margin_deg",
}  # fmt: skip


def test_plant_comparison_rows(default_design) -> None:  # noqa: ANN001
    rows = plant_comparison(PARAMS, ["paper-b"], ["design", "nonlinear"], design=default_design, duration=1.0)
    assert [(r["plant"], r["governor"]) for r in rows] == [
        ("design", "none"), ("design", "rg-exact"), ("nonlinear", "none"), ("nonlinear", "rg-exact"),
    ]  # fmt: skip
    for r in rows:
        assert set(r) == ROW_KEYS
        assert r["envelope_kept"] == (r["violations"] == 0)
        assert r["max_tilt_deg"] >= r["max_angle_deg"] - 1e-9
    ungov_design, gov_design, ungov_nl, gov_nl = rows
    assert gov_design["envelope_kept"] and not ungov_design["envelope_kept"]
    # Without governor paper-b starts with a negative rotor thrust, which the nonlinear plant clips.
    assert ungov_nl["min_rotor_thrust_N"] < 0 and ungov_nl["saturated_samples"] > 0
    assert ungov_nl["max_thrust_violation_N"] == pytest.approx(-ungov_nl["min_rotor_thrust_N"])
    assert gov_nl["saturated_samples"] == 0 and gov_nl["inadmissible_steps"] >= 0
    with pytest.raises(ConfigError, match="'plant' must be one of"):
        plant_comparison(PARAMS, ["paper-b"], ["xplane"], governed=(False,))


@pytest.mark.slow
def test_smallest_restoring_margin_on_a_short_paper_c(cache_dir) -> None:  # noqa: ANN001
    """paper-c on the rigid body overshoots the roll limit by ~0.95 deg; 1 deg of margin restores it."""
    out = smallest_restoring_margin(
        PARAMS, ["paper-c"], "nonlinear", thrust_margins_N=(0.2,), angle_margins_deg=(0.0, 1.0), duration=1.0
    )
    first, last = out["tried"]
    assert first["violations"] > 0 and 0.5 < first["max_angle_violation_deg"] < 1.0
    assert first["max_thrust_violation_N"] == 0.0  # only the angle kind was raised
    assert out["restored"] and (out["thrust_margin_N"], out["angle_margin_deg"]) == (0.2, 1.0)
    assert last["violations"] == 0 and all(r["envelope_kept"] for r in out["rows"])
    with pytest.raises(ConfigError, match="criterion"):
        smallest_restoring_margin(PARAMS, criterion="vibes")
