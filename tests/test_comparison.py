"""The comparison job: its rows are the flights' metrics, its section links what it wrote."""

from __future__ import annotations

from pathlib import Path

import pytest

from refgov.jobs.comparison import comparison_flights, comparison_section, largest_linear_mass
from refgov.base.errors import ConfigError
from refgov.quadrotor.linear_design import compute_linear_design
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.runs import run_scenario

P = QuadrotorParameters()


def test_rows_are_the_flights_metrics(default_design) -> None:  # noqa: ANN001
    rows, paths = comparison_flights(P, scenarios=("paper-c",), plants=("design",),
                                     policies=("rg", "clamp"), designs={"nominal": default_design},
                                     workers=1)
    assert [(r["scenario"], r["name"]) for r in rows] == [("paper-c", "rg"), ("paper-c", "clamp")]
    for row in rows:
        run = run_scenario("paper-c", P, design=default_design, governor=row["policy"],
                           with_ungoverned=False)
        assert row["violations"] == run.summary["violations"]
        assert row["rms_tracking_error_last_5s_m"] == pytest.approx(
            run.summary["rms_tracking_error_last_5s_m"], rel=1e-12)
        assert row["final_mean_radius_m"] == pytest.approx(run.summary["final_mean_radius_m"], rel=1e-12)
    assert set(paths) == {("design", "rg"), ("design", "clamp")}
    assert paths[("design", "rg")]["xy"].shape == (2000, 2)


def test_designs_label_the_set_policies(default_design) -> None:  # noqa: ANN001
    rows, _ = comparison_flights(P, scenarios=("paper-b",), plants=("design",),
                                 policies=("rg", "none"),
                                 designs={"nominal": default_design, "robust": default_design},
                                 workers=1)
    assert [r["name"] for r in rows] == ["rg", "rg (robust)", "none"]


def test_section_has_the_tables_the_goals_and_the_figure(tmp_path: Path, default_design) -> None:  # noqa: ANN001
    text = comparison_section(P, tmp_path, scenarios=("paper-c",), plants=("design",),
                              policies=("rg", "cg", "linear-rg"), designs={"nominal": default_design},
                              sweep=False, heavier_masses=(), workers=1)
    assert "### design plant" in text and "| paper-c | cg | 0 |" in text
    assert "**cg against rg on paper-c (design plant):**" in text
    assert "(comparison/paper-c-paths.png)" in text
    assert (tmp_path / "comparison" / "paper-c-paths.png").stat().st_size > 0


def test_erg_and_cbf_fly_once_with_every_metric(tmp_path: Path, default_design) -> None:  # noqa: ANN001
    collected: dict = {}
    text = comparison_section(P, tmp_path, scenarios=("paper-c",), plants=("design",),
                              policies=("rg", "erg", "cbf"),
                              designs={"nominal": default_design, "robust": default_design},
                              sweep=False, heavier_masses=(), workers=1, collect=collected)
    names = [r["name"] for r in collected["rows"]]
    assert names == ["rg", "rg (robust)", "erg", "cbf"]
    summary = {r["policy"]: r for r in collected["policies"]}
    erg = summary["erg"]
    assert erg["violating_samples"] == 0 and erg["failure_rate"] == 0.0
    assert 0.0 < erg["intervention_rate"] <= 1.0 and erg["step_us_median"] > 0.0
    assert "### Every policy, the same metrics" in text
    assert "**erg against rg on paper-c (design plant):**" in text
    assert "**cbf, a continuous-time filter sampled at Ts:** design plant:" in text


def test_largest_linear_mass_is_the_boundary_of_existence() -> None:
    limit = largest_linear_mass(P, 1.0, 1.8, resolution=0.02)
    assert limit is not None and 1.0 < limit < 1.8
    compute_linear_design(P.replace(m=limit))  # exists at the limit ...
    with pytest.raises(ConfigError, match="exclude hover"):
        compute_linear_design(P.replace(m=limit + 0.02))  # ... and not one resolution beyond


@pytest.mark.slow
def test_section_with_a_small_envelope_map(tmp_path: Path, default_design) -> None:  # noqa: ANN001
    text = comparison_section(P, tmp_path, scenarios=("paper-b",), plants=("design",),
                              designs={"nominal": default_design}, sweep_rates=(1.0, 1.5),
                              sweep_radii=(1.8,), heavier_masses=(1.4,), workers=2)
    assert "### Envelope map: the largest tracked rate [rad/s]" in text
    assert "| linear-rg |" in text and "physical 25-deg boundary" in text
    assert "A linear design exists up to m = " in text
    for name in ("rg", "cg", "linear-rg", "erg", "cbf"):
        table = (tmp_path / "comparison" / f"sweep-{name}" / "sweep.csv").read_text().splitlines()
        assert len(table) == 1 + 2, name  # the two rates on the one radius asked for
