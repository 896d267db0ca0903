"""The metrics every policy is judged by: intervention rate, mean |v - v_nom|, worst margins, and
the per-policy summary of the comparison."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.core.governors.polynomial import GovernorStep
from refgov.flight.metrics import flight_metrics
from refgov.flight.simulation import simulate
from refgov.jobs.comparison import policy_summary, policy_table
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.trajectories import Circle

P = QuadrotorParameters()


class _EveryOther:
    """Shifts v_nom by (0.3, 0.4) (|shift| = 0.5 m/s) on odd samples."""

    label = "every-other"

    def __init__(self) -> None:
        self.k = 0

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        self.k = 0
        return v_nom0

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        self.k += 1
        shift = np.array([0.3, 0.4]) if self.k % 2 else np.zeros(2)
        return GovernorStep(v_nom + shift, 1.0, True)


def test_intervention_rate_and_mean_change() -> None:
    result = simulate(P, Circle(1.0, 0.5), np.array([1.0, 0, 0, 0, 0, 0, 0, 0]), 2.0, _EveryOther())
    m = flight_metrics(result)
    n = result.samples  # samples 1, 3, 5, ... are shifted
    assert m["intervention_rate"] == pytest.approx((n // 2) / n, rel=0, abs=1e-12)
    assert m["mean_reference_change_mps"] == pytest.approx(0.5 * (n // 2) / n, rel=1e-12)
    T = result.thrusts
    assert m["worst_thrust_margin_N"] == pytest.approx(min(T.min(), (P.T_max - T).min()), rel=1e-12)
    worst_angle = min(P.theta_max - np.abs(result.s[:, 3]).max(), P.phi_max - np.abs(result.s[:, 6]).max())
    assert m["worst_angle_margin_rad"] == pytest.approx(worst_angle, rel=1e-12)
    unchanged = flight_metrics(simulate(P, Circle(1.0, 0.5), np.zeros(8), 1.0))
    assert unchanged["intervention_rate"] == 0.0 and unchanged["mean_reference_change_mps"] == 0.0


def test_policy_summary_counts_errors_as_failures() -> None:
    base = {"plant": "design", "worst_thrust_margin_N": 1.0, "worst_angle_margin_deg": 2.0,
            "rms_tracking_error_m": 0.5, "intervention_rate": 0.2, "mean_reference_change_mps": 0.1,
            "step_us_median": 10.0, "step_us_p99": 20.0, "step_us_max": 30.0, "failed": None}
    rows = [dict(base, name="a", violations=0), dict(base, name="a", violations=3,
                                                     worst_thrust_margin_N=-0.2, step_us_max=90.0),
            dict(base, name="b", violations=0),
            {"plant": "design", "name": "b", "violations": None, "failed": "QP infeasible"}]
    a, b = policy_summary(rows)
    assert (a["flights"], a["errors"], a["failure_rate"], a["violating_samples"]) == (2, 0, 0.5, 3)
    assert a["worst_thrust_margin_N"] == -0.2 and a["step_us_max"] == 90.0
    assert (b["flights"], b["errors"], b["failure_rate"]) == (2, 1, 0.5)
    assert b["rms_tracking_error_m"] == 0.5  # the failed flight has no number, and adds none
    text = policy_table([a, b])
    assert "| design | a | 2 | 0 | 0.50 | 3 | -0.200 |" in text
    assert not math.isnan(b["intervention_rate"])
