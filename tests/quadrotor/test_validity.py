"""The model's validity said aloud (issue 24): limits past the small-angle model, a Ts long for
the inner loop. Warnings with their numbers, never refusals; the paper's default is quiet."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import RefgovWarning
from refgov.cli import main
from refgov.quadrotor import validity
from refgov.quadrotor.parameters import QuadrotorParameters

P = QuadrotorParameters()


def test_the_small_angle_limit_is_where_tan_passes_five_percent() -> None:
    a = validity.small_angle_limit()
    assert math.tan(a) / a - 1.0 == pytest.approx(validity.SMALL_ANGLE_ERROR, rel=1e-12)
    # the error grows with the angle: below the limit inside, above outside
    assert validity.small_angle_error(a * 0.99) < 0.05 < validity.small_angle_error(a * 1.01)
    assert validity.small_angle_error(0.0) == 0.0
    # the paper's 25 deg is past it (stated in the docs and in refgov design's output)
    assert validity.small_angle_error(math.radians(25.0)) > validity.SMALL_ANGLE_ERROR


def test_the_fastest_pole_is_the_velocity_loop_s() -> None:
    """``F``'s eigenvalues are the roots of s^3 + k3 s^2 + k2 s + k1 (twice) and the integrators."""
    roots = np.roots([1.0, P.k3, P.k2, P.k1])
    assert validity.fastest_pole(P) == pytest.approx(np.max(np.abs(roots)), rel=1e-9)


def test_the_defaults_are_quiet() -> None:
    assert validity.model_validity_warnings(P) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", RefgovWarning)
        validity.warn_model_validity(P)


@pytest.mark.parametrize("deg", [30.0, 40.0, 89.0])
def test_limits_past_the_paper_s_warn_with_their_numbers(deg: float) -> None:
    q = P.replace(theta_max_deg=deg, phi_max_deg=deg)
    (message,) = validity.model_validity_warnings(q)
    a = math.radians(deg)
    assert message.startswith(f"pitch and roll limit {deg:.4g} deg")
    assert f"{100 * (math.tan(a) / a - 1):.3g} % below" in message
    assert "\n" not in message
    only_pitch = validity.model_validity_warnings(P.replace(theta_max_deg=deg))
    assert len(only_pitch) == 1 and only_pitch[0].startswith("pitch limit")


def test_a_limit_between_the_five_percent_point_and_the_paper_s_is_quiet() -> None:
    """The documented choice: past 21.6 deg but not past the paper's 25 deg, no line."""
    assert validity.model_validity_warnings(P.replace(theta_max_deg=24.0, phi_max_deg=24.0)) == []


def test_a_long_sample_period_warns_with_its_numbers() -> None:
    pole = validity.fastest_pole(P)
    longest = validity.MAX_TS_POLE_PRODUCT / pole
    assert validity.model_validity_warnings(P.replace(Ts=0.99 * longest)) == []
    (message,) = validity.model_validity_warnings(P.replace(Ts=0.5))
    assert f"Ts |lambda| = {0.5 * pole:.3g} > 0.5" in message
    assert f"keep Ts <= {1e3 * longest:.3g} ms" in message


def test_the_command_line_says_it_in_one_line_and_designs_anyway(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text("theta_max_deg = 30\nphi_max_deg = 30\n", encoding="utf-8")
    assert main(["design", "--config", str(config), "--lifting", "minimal", "--json"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("refgov: warning: pitch and roll limit 30 deg"), err


def test_refgov_design_says_the_default_s_small_angle_error_once(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["design", "--lifting", "minimal"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out.count("small-angle model: at the 25 deg limit") == 1
    assert f"{100 * validity.small_angle_error(math.radians(25.0)):.2g} %" in captured.out


def test_a_campaign_says_it_once_and_its_workers_keep_quiet(tmp_path: Path) -> None:
    """The job's process warns for each vehicle; the Dask workers drop their copies, which
    would reach the terminal as Python's two-line warnings (refgov.jobs.batches.QuietWarnings)."""
    import os
    import subprocess
    import sys

    pytest.importorskip("distributed")
    import refgov

    (tmp_path / "c.toml").write_text('count = 2\nseed = 1\nduration_s = 3.0\nplants = ["design"]\n'
                                     "[vehicles]\ntheta_max_deg = [30.0]\n", encoding="utf-8")
    src = str(Path(refgov.__file__).resolve().parents[1])
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": src}
    done = subprocess.run([sys.executable, "-m", "refgov", "campaign", "c.toml", "--out", "o",
                           "--workers", "1", "--json"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("refgov: warning: pitch limit 30 deg"), lines
