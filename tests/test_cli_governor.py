"""``--governor`` on the command line and in the sweep: names, bad input, the point ids."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.core.lifting import lifted_dynamics, monomial_basis
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.sets.admissible import AdmissibleSet
from refgov.jobs.sweep.flight import fly_point
from refgov.jobs.sweep.spec import SWEEP_VERSION, SweepSpec

P = QuadrotorParameters()


@pytest.mark.parametrize(("governor", "label"), [("cg", "cg"), ("clamp", "clamp"),
                                                 ("linear-rg", "linear-rg-exact"), ("erg", "erg"),
                                                 ("cbf", "cbf")])
def test_simulate_governor_names_the_policy(governor: str, label: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc = main(["simulate", "paper-b", "--governor", governor, "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0 and summary["governor"] == label
    assert json.loads((out / "summary.json").read_text())["governor"] == label
    assert (out / "figures" / "path.png").stat().st_size > 0


def test_no_governor_is_governor_none(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["simulate", "paper-a", "--governor", "none", "--out", str(tmp_path / "a"), "--json",
               "--no-figures"])
    assert rc == 0 and json.loads(capsys.readouterr().out)["governor"] == "none"
    rc = main(["simulate", "paper-a", "--no-governor", "--governor", "none",
               "--out", str(tmp_path / "b"), "--json", "--no-figures"])
    assert rc == 0 and json.loads(capsys.readouterr().out)["governor"] == "none"


@pytest.mark.parametrize("args", [
    ["simulate", "paper-a", "--governor", "mpc"],
    ["simulate", "paper-a", "--governor", "cg", "--no-governor"],
    ["sweep", "--governor", "lqr"],
    ["simulate", "paper-a", "--governor", "erg", "--eta", "0"],
    ["simulate", "paper-a", "--governor", "erg", "--eta", "-0.1"],
    ["simulate", "paper-a", "--governor", "cbf", "--alpha", "0"],
    ["simulate", "paper-a", "--governor", "cbf", "--alpha", "nan"],
    ["simulate", "paper-a", "--governor", "rg", "--alpha", "5"],
    ["simulate", "paper-a", "--governor", "cbf", "--eta", "0.1"],
    ["simulate", "paper-c", "--governor", "cbf", "--alpha", "100"],  # the QP infeasible at 0.08 s
    ["compare", "--policies", "rg,mpc"],
])
def test_bad_governor_is_one_line_and_exit_2(args: list[str], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main([*args, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("refgov: error:") and "Traceback" not in captured.err
    assert not out.exists()


def test_cg_on_a_set_it_cannot_use_is_one_line_and_exit_2(
    default_design, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,  # noqa: ANN001
    capsys: pytest.CaptureFixture[str],
) -> None:
    from refgov.jobs import runs

    cubic = monomial_basis(8, 3)
    Z = AdmissibleSet(np.vstack([np.eye(cubic.size), -np.eye(cubic.size)]), np.ones(2 * cubic.size),
                      cubic, lifted_dynamics(default_design.Z1.dynamics, cubic),
                      reference_index=(3, 7), decay=P.decay_factor, name="Z")
    cubic_design = dataclasses.replace(default_design, Z=Z)
    monkeypatch.setattr(runs, "design_sets", lambda *args, **kwargs: cubic_design)
    out = tmp_path / "out"
    assert main(["simulate", "paper-b", "--governor", "cg", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "degree 3" in err[0]
    assert not out.exists()


def _id_before_the_governor_field(point) -> str:  # noqa: ANN001
    """The point id as computed before sweeps had a governor (the rg ids must not change)."""
    canonical = json.dumps({
        "version": SWEEP_VERSION, "vehicle": point.params.fingerprint(),
        "radius": repr(float(point.radius)), "rate": repr(float(point.rate)),
        "offset": [repr(float(o)) for o in point.offset],
        "duration_s": repr(float(point.duration_s)), "window_s": repr(float(point.window_s)),
        "kappa_method": point.kappa_method, "lifting": point.lifting,
    }, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:20]


def test_sweep_points_carry_the_governor_and_rg_keeps_its_ids() -> None:
    rg = SweepSpec().points(P)
    assert [p.id for p in rg] == [_id_before_the_governor_field(p) for p in rg]
    cg = SweepSpec(governor="cg").points(P)
    assert {p.governor for p in cg} == {"cg"}
    assert not {p.id for p in cg} & {p.id for p in rg}
    assert SweepSpec.from_mapping({"governor": "linear-rg"}).governor == "linear-rg"
    from refgov.base.errors import ConfigError

    with pytest.raises(ConfigError, match="'governor'"):
        SweepSpec(governor="lqr")


@pytest.mark.parametrize("governor", ["cg", "linear-rg", "clamp"])
def test_sweep_flies_the_named_policy(governor: str, default_design) -> None:  # noqa: ANN001
    point = SweepSpec(radius=(1.8,), rate=(2.0,), duration_s=6.0, window_s=3.0,
                      governor=governor).points(P)[0]
    row, governed, _ = fly_point(point, default_design, return_results=True)
    assert governed is not None and governed.governor.startswith(governor)
    if governor == "clamp":
        assert row["gov_violations"] > 0 and np.isnan(row["gov_inadmissible_steps"])
    else:
        assert row["gov_violations"] == 0 and row["gov_inadmissible_steps"] == 0
