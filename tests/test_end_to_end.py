"""The paper's system end to end on the design model (issue: flight-envelope protection).

Every check recomputes what it tests from the logged states (thrusts from Eq. 34 through
``rotor_thrusts``, angles from the state), never only the run's own counters.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.core.lifting import MonomialBasis
from refgov.quadrotor.design import STATE_NAMES
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.model import design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts
from refgov.jobs.runs import run_scenario

PARAMS = QuadrotorParameters()
#: Slack on "inside the envelope": round-off of the thrust equations, far below any physical unit.
ENVELOPE_ATOL = 1e-9


@pytest.fixture(scope="module")
def governed(default_design):  # noqa: ANN001, ANN201
    """Every scenario flown with the governor (exact kappa), and without."""
    return {name: run_scenario(name, PARAMS, design=default_design)
            for name in ("paper-a", "paper-b", "paper-c", "ramp")}


def envelope_excess(result) -> np.ndarray:  # noqa: ANN001
    """Largest violation per sample, recomputed from (s_k, v_k) with the thrust equations."""
    T = rotor_thrusts(PARAMS, result.s, result.v)
    return np.max(
        np.column_stack([
            -T.min(axis=1),
            T.max(axis=1) - PARAMS.T_max,
            np.abs(result.s[:, 3]) - PARAMS.theta_max,
            np.abs(result.s[:, 6]) - PARAMS.phi_max,
        ]),
        axis=1,
    )


@pytest.mark.parametrize("name", ["paper-a", "paper-b", "paper-c", "ramp"])
def test_governed_scenarios_hold_the_envelope_at_every_sample(governed, name: str) -> None:  # noqa: ANN001
    run = governed[name]
    assert np.all(envelope_excess(run.result) <= ENVELOPE_ATOL)
    assert run.summary["violations"] == 0
    np.testing.assert_allclose(run.result.thrusts, rotor_thrusts(PARAMS, run.result.s, run.result.v),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["paper-b", "paper-c"])
def test_ungoverned_twins_break_the_envelope(governed, name: str) -> None:  # noqa: ANN001
    assert np.max(envelope_excess(governed[name].ungoverned)) > 0.1


def test_every_logged_pair_lies_in_the_exported_set_and_obeys_the_update_law(
    governed, default_design, tmp_path: Path  # noqa: ANN001
) -> None:
    path = default_design.save(tmp_path / "sets.npz")
    with np.load(path, allow_pickle=False) as data:
        H, h, E = data["Z_H"], data["Z_h"], data["Z_exponents"]
        assert tuple(data["state_names"]) == STATE_NAMES
        A_Z = data["Z_A"]
    basis = MonomialBasis(E)
    A_z = design_system(PARAMS)
    beta = PARAMS.decay_factor
    for name, run in governed.items():
        r = run.result
        z = design_state(r.s, r.v)
        Z = basis.lift(z)
        assert np.all(Z @ H.T <= h + 1e-8), name
        # The exported matrix is the lifted design dynamics: Z_A lift(z) = lift(A_z z).
        np.testing.assert_allclose(Z @ A_Z.T, basis.lift(z @ A_z.T), rtol=1e-9, atol=1e-9)
        # The update law: v_k = beta v_{k-1} + kappa_k (v_nom_k - beta v_{k-1}), k >= 1.
        base = beta * r.v[:-1]
        expected = base + r.kappa[1:, None] * (r.v_nom[1:] - base)
        np.testing.assert_allclose(r.v[1:], expected, rtol=1e-12, atol=1e-12)
        assert np.all((r.kappa >= 0.0) & (r.kappa <= 1.0))


def test_paper_a_governor_activity_is_measured(governed) -> None:  # noqa: ANN001
    """The paper says the governor never activates in scenario A; we measure and report it."""
    run = governed["paper-a"]
    active = run.result.kappa < 1.0 - 1e-9
    assert run.summary["governor_active_fraction"] == pytest.approx(active.mean(), abs=0.0)
    # Whatever the activity, the circle is tracked as well as without the governor.
    assert run.summary["rms_tracking_error_last_5s_m"] < 0.01


def test_paper_b_active_at_start_then_tracks(governed) -> None:  # noqa: ANN001
    r = governed["paper-b"].result
    active = r.kappa < 1.0 - 1e-9
    assert active[r.t < 3.0].any()
    assert not active[r.t > 10.0].any()
    summary = governed["paper-b"].summary
    assert summary["rms_tracking_error_last_5s_m"] < 0.01
    # The whole flight's rms includes the start 2 m off the circle: a number for a table must
    # not read as 4 mm (issue 24). At least the first sample's 2 m over sqrt(N) samples.
    assert summary["rms_tracking_error_m"] > 2.0 / np.sqrt(r.samples)
    assert summary["rms_tracking_error_m"] > 10 * summary["rms_tracking_error_last_5s_m"]


def test_paper_c_often_active_and_on_a_smaller_circle(governed) -> None:  # noqa: ANN001
    run = governed["paper-c"]
    assert run.summary["governor_active_fraction"] > 0.2
    assert run.summary["final_mean_radius_m"] < 1.8 - 0.1
    # The physical reason: following 1.8 m at 2 rad/s needs more than 25 deg of pitch on the
    # linearised model (pitch amplitude R w sqrt(w^2 + d_x^2) / g).
    w, R = 2.0, 1.8
    assert R * w * np.hypot(w, PARAMS.d_x) / PARAMS.g > PARAMS.theta_max


def test_ramp_holds_the_envelope_past_the_feasible_rate(governed) -> None:  # noqa: ANN001
    run = governed["ramp"]
    assert run.summary["violations"] == 0
    # The ungoverned ramp breaks the envelope once the rate passes what the drone can do.
    assert np.max(envelope_excess(run.ungoverned)) > 0.0
    # The governed drone cannot go round the 1.8 m circle faster than 25 deg allows.
    R = 1.8
    rate, radius = run.summary["final_angular_rate_rad_s"], run.summary["final_mean_radius_m"]
    speed_needed = radius * rate * np.hypot(rate, PARAMS.d_x) / PARAMS.g
    assert speed_needed <= PARAMS.theta_max * 1.05 or radius < R


def test_bisection_governor_also_holds_the_envelope(default_design) -> None:  # noqa: ANN001
    run = run_scenario("paper-c", PARAMS, design=default_design, kappa_method="bisection",
                       with_ungoverned=False)
    assert np.all(envelope_excess(run.result) <= ENVELOPE_ATOL)
    assert run.summary["governor"] == "rg-bisection"


def test_start_without_admissible_reference_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_design  # noqa: ANN001
) -> None:
    config = tmp_path / "fast.toml"
    config.write_text("[scenario]\nstart_velocity = [25.0, 0.0]\n")
    out = tmp_path / "out"
    rc = main(["simulate", "paper-a", "--config", str(config), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "admissible" in err[0]
    assert not out.exists()


def test_simulate_governed_cli_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       default_design) -> None:  # noqa: ANN001
    out = tmp_path / "b"
    assert main(["simulate", "paper-b", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["governor"] == "rg-exact" and summary["violations"] == 0
    assert summary["rg_step_us_median"] > 0
    for fig in ("path", "constraints", "references", "kappa"):
        assert (out / "figures" / f"{fig}.png").exists()


def test_simulate_no_figures_writes_the_tables_only(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                   default_design) -> None:  # noqa: ANN001
    """--no-figures: the same timeseries and summary, no figures/ folder (and no figure drawn)."""
    config = tmp_path / "short.toml"
    config.write_text("[scenario]\nduration = 2.0\n")
    out = tmp_path / "b"
    assert main(["simulate", "paper-b", "--config", str(config), "--out", str(out), "--json",
                 "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeseries.csv"]
    assert summary["samples"] == 200 and summary["violations"] == 0
    lines = (out / "timeseries.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 1 + summary["samples"]


def test_design_cli_json_and_npz(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 default_design) -> None:  # noqa: ANN001
    assert main(["design", "--json", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("Z1", "Z"):
        assert {"dim", "t_star", "rows", "seconds"} <= set(summary[key])
    assert summary["Z"]["dim"] == 44 and summary["Z1"]["dim"] == 8
    with np.load(tmp_path / "sets.npz", allow_pickle=False) as data:
        for s in ("Z1", "Z"):
            assert data[f"{s}_H"].shape == (summary[s]["rows"], summary[s]["dim"])
            assert data[f"{s}_exponents"].shape == (summary[s]["dim"], 8)
            assert data[f"{s}_A"].shape == (summary[s]["dim"],) * 2


@pytest.mark.parametrize("plant", ["nonlinear", "rotorpy"])
def test_simulate_on_another_plant(tmp_path: Path, capsys: pytest.CaptureFixture[str], plant: str,
                                   default_design) -> None:  # noqa: ANN001
    """Same outputs on every plant; the summary and the figures say which plant flew."""
    config = tmp_path / "short.toml"
    config.write_text("[scenario]\nduration = 2.0\n")
    out = tmp_path / plant
    assert main(["simulate", "paper-b", "--plant", plant, "--config", str(config), "--out", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["plant"] == plant and summary["samples"] == 200
    assert "max_intersample_violation" in summary
    assert (out / "figures" / "constraints.png").exists()


def test_unknown_plant_is_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", "--plant", "wind-tunnel"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
