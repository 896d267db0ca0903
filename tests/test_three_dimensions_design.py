"""The 3-D design flies: the engine on the 3-D design plant against the design's own loop, the
selection by the reference, the command line's outputs and refusals, and the 3-D campaign cases."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from refgov.base.errors import ConfigError
from refgov.cli import main
from refgov.flight.plants.design_3d import DesignPlant3D
from refgov.flight.simulation import simulate
from refgov.io.results import GOVERNED_VERTICAL_COLUMNS, TIMESERIES_COLUMNS, VERTICAL_COLUMNS, read_csv
from refgov.quadrotor.design_3d import (
    attitude_3d,
    design_state_3d,
    envelope_excess_3d,
    nominal_reference_3d,
    plant_closed_loop_3d,
    rotor_thrusts_3d,
)
from refgov.quadrotor.design_3d_flight import SpiralReference, fly_design_3d
from refgov.quadrotor.design_3d_sets import design_envelope_3d
from refgov.quadrotor.flat_output import FlatOutput, VerticalOutput
from refgov.quadrotor.governor import EnvelopeGovernor
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_excess
from refgov.quadrotor.trajectories import Circle

#: A small instance (t* 38): a faster decay and a longer sample (as tests/quadrotor/test_design_3d.py).
SMALL = dataclasses.replace(QuadrotorParameters(), beta=0.9, Ts=0.02, tilt_max=math.radians(30.0))
SMALL_TOML = "beta = 0.9\nTs = 0.02\ntilt_max_deg = 30.0\n"


@pytest.fixture(scope="module")
def design(cache_dir: Path):  # noqa: ANN201 - Design3D
    return design_envelope_3d(SMALL, "minimal", cache=cache_dir)


class _Spatial:
    """A three-column reference (``SpiralReference``) as the engine takes it: planar ``flat``
    plus ``vertical``."""

    dimension = 3

    def __init__(self, reference: SpiralReference) -> None:
        self.reference = reference

    def flat(self, t):  # noqa: ANN001, ANN201
        return FlatOutput(*(a[..., :2] for a in self.reference.flat(t).as_array()))

    def vertical(self, t):  # noqa: ANN001, ANN201
        return VerticalOutput(*(a[..., 2] for a in self.reference.flat(t).as_array()))


#: Hard enough that the governor acts and the ungoverned flight leaves the envelope.
SPIRAL = SpiralReference(1.8, 2.0, -3.0, ramp_s=0.3)


@pytest.fixture(scope="module")
def flights(design):  # noqa: ANN001, ANN201
    ref = _Spatial(SPIRAL)
    s0 = np.r_[SPIRAL.flat(0.0).pos[:2], np.zeros(6)]
    governed = simulate(SMALL, ref, s0, 4.0, EnvelopeGovernor(design, initialisation="update"),
                        plant=DesignPlant3D(SMALL))
    free = simulate(SMALL, ref, s0, 4.0, None, plant=DesignPlant3D(SMALL))
    return governed, free


def test_the_engine_flies_the_3d_design_as_its_own_loop_does(design, flights) -> None:  # noqa: ANN001
    governed, _ = flights
    own = fly_design_3d(design, SPIRAL, 4.0, backend="numpy")
    assert governed.s.shape == (200, 12) and governed.v.shape == (200, 3)
    np.testing.assert_allclose(governed.s, own.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(governed.v, own.references, rtol=0, atol=1e-9)
    np.testing.assert_allclose(governed.kappa, own.kappa, rtol=0, atol=1e-9)
    assert np.min(governed.kappa) < 0.5  # the governor acted
    # Eqs. (22), (30) on each axis, from the three-column reference
    t = governed.t
    np.testing.assert_allclose(governed.v_nom, nominal_reference_3d(SMALL, governed.s, SPIRAL.flat(t)),
                               rtol=1e-12, atol=1e-9)


def test_the_3d_design_plant_reports_the_models_envelope(design, flights) -> None:  # noqa: ANN001
    governed, free = flights
    for r in (governed, free):
        z = design_state_3d(r.s, r.v)
        np.testing.assert_allclose(r.thrusts, rotor_thrusts_3d(SMALL, z), rtol=1e-12, atol=1e-12)
        pitch, roll = attitude_3d(SMALL, z)
        np.testing.assert_allclose(np.column_stack(r.angles), np.column_stack([pitch, roll]),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(envelope_excess(SMALL, r.thrusts, *r.angles),
                                   envelope_excess_3d(SMALL, z), rtol=1e-12, atol=1e-12)
    g, f = governed.summary_metrics(), free.summary_metrics()
    assert g["violations"] == 0 and g["max_intersample_violation"] <= 1e-3
    assert f["violations"] > 10  # ungoverned, the dive breaks the envelope
    assert g["max_altitude_error_m"] == pytest.approx(
        np.max(np.abs(governed.s[:, 8] - governed.vertical[:, 0])), rel=1e-12)


def test_the_3d_design_plants_states_between_samples_are_the_exact_hold(flights) -> None:  # noqa: ANN001
    governed, _ = flights
    F, G = plant_closed_loop_3d(SMALL)
    frac = np.array([1.0, 2.0]) / 3.0  # intersample(2): j / (2 + 1)
    _, dense = governed.intersample(2)
    k = 57
    for j, f in enumerate(frac):
        M = expm(np.block([[F, G], [np.zeros((3, 15))]]) * f * SMALL.Ts)
        expected = M[:12, :12] @ governed.s[k] + M[:12, 12:] @ governed.v[k]
        np.testing.assert_allclose(dense[k, j], expected, rtol=1e-10, atol=1e-12)


def test_the_3d_design_plant_refuses_what_it_does_not_fly() -> None:
    with pytest.raises(ConfigError, match="planar"):
        simulate(SMALL, Circle(1.0, 1.0), np.r_[1.0, np.zeros(7)], 0.1, plant=DesignPlant3D(SMALL))


# ---------------------------------------------------------------------- the command line
HELIX_TOML = SMALL_TOML + ('\n[trajectory]\nkind = "helix"\nradius = 1.8\nrate = 1.5\n'
                           'climb_rate_mps = 1.0\nramp_duration = 1.0\n\n[scenario]\nduration = 3.0\n')


def test_simulate_selects_the_3d_design_for_a_3d_reference(design, tmp_path: Path) -> None:  # noqa: ANN001
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--lifting", "minimal",
                 "--out", str(out)]) == 0
    table = read_csv(out / "timeseries.csv")
    assert tuple(table) == TIMESERIES_COLUMNS + VERTICAL_COLUMNS + GOVERNED_VERTICAL_COLUMNS
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["design_dimension"] == 3 and summary["altitude_governed"] is True
    assert summary["set_rows"] == design.Z.H.shape[0] and summary["violations"] == 0
    assert summary["max_altitude_error_m"] == pytest.approx(
        np.max(np.abs(np.asarray(table["z"]) - np.asarray(table["z_c"]))), rel=1e-7)  # 10 digits in the csv
    figures = {p.stem for p in (out / "figures").iterdir()}
    assert {"path_3d", "altitude", "constraints"} <= figures


@pytest.mark.parametrize("flags, needle", [
    (["--governor", "cg"], "governor 'cg' is built on the planar design"),
])
def test_what_the_3d_design_does_not_take_is_one_line(flags: list[str], needle: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_a_climb_beyond_t_max_is_refused_before_the_3d_design(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML.replace("climb_rate_mps = 1.0", "climb_rate_mps = 20.0"), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "climbs harder than T_max can lift" in err[0], err
    assert not out.exists()


# ---------------------------------------------------------------------- campaigns
def test_a_campaign_flies_3d_cases_on_the_3d_design(design, cache_dir: Path) -> None:  # noqa: ANN001
    from refgov.jobs.campaign import CampaignSpec, build_design, flight_row
    from refgov.jobs.campaign.cases import design_key

    spec = CampaignSpec.from_mapping({
        "count": 3, "seed": 4, "duration_s": 2.0, "lifting": "minimal",
        "parameters": {"beta": 0.9, "Ts": 0.02, "tilt_max_deg": 30.0},
        "trajectory": {"kinds": ["helix", "climb", "waypoints_3d"]},
    })
    flights = spec.flights()
    assert {f.case.trajectory_kind for f in flights} <= {"helix", "climb", "waypoints_3d"}
    assert all(f.dimension == 3 for f in flights) and len({f.design_key for f in flights}) == 1
    assert {f.implementation for f in flights} == {"reference"}  # the compiled loops are planar
    built = build_design(SMALL, "minimal", None, cache=cache_dir, dimension=3)
    assert built.from_cache and built.Z.digest() == design.Z.digest()
    for f in flights:
        row = flight_row(f, built)
        assert row["error"] == "" and row["design_dimension"] == 3.0, row["error"]
        assert row["violations"] == 0 and row["max_altitude_error_m"] >= 0.0
    # a planar design's key is what it was before the dimension existed
    old = json.dumps({"vehicle": SMALL.fingerprint(), "lifting": "full", "disturbance": None},
                     sort_keys=True, separators=(",", ":"))
    assert design_key(SMALL, "full", None) == hashlib.sha256(old.encode()).hexdigest()[:20]
    assert design_key(SMALL, "full", None, 3) != design_key(SMALL, "full", None)
    # the robust 3-D designs' refusal: RotorPy's mismatch (the rigid body's is the rigid-body
    # 3-D design, tests/quadrotor/test_mismatch_3d.py)
    with pytest.raises(ConfigError, match="horizontal wind on the 3-D design model"):
        build_design(SMALL, "minimal", {"wind_max": [1.0, 1.0], "model_mismatch": "rotorpy"},
                     cache=False, dimension=3)


# ---------------------------------------------------------------------- the C export
def test_export_c_writes_the_3d_governor_for_a_3d_config(design, tmp_path: Path) -> None:  # noqa: ANN001
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML, encoding="utf-8")
    out = tmp_path / "export"
    assert main(["export", "c", "--config", str(config), "--lifting", "minimal", "--precision",
                 "float64", "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["state"] == ["v_x", "theta", "q", "v_y", "phi", "p", "v_z", "w", "w'"]
    assert manifest["references"] == ["v_lon", "v_lat", "v_zr"] and manifest["dimension"] == 3
    assert manifest["rows"] == design.Z.H.shape[0] and manifest["set_digest"] == design.Z.digest()


def test_the_3d_c_step_equals_the_python_step(design, flights) -> None:  # noqa: ANN001
    pytest.importorskip("numba")
    from refgov.export.build import c_governor

    try:
        compiled = c_governor(design, "c")
    except ConfigError as exc:  # no C compiler on this machine
        pytest.skip(str(exc))
    python = design.reference_governor(backend="numpy")
    governed, _ = flights
    X = governed.s[:, list(design.plant_to_design)]
    active = 0
    for k in range(1, governed.samples, 3):
        a = python.step(X[k], governed.v[k - 1], governed.v_nom[k])
        v, kappa, admissible = compiled.step(X[k], governed.v[k - 1], governed.v_nom[k])
        np.testing.assert_allclose(v, a.v, rtol=0, atol=1e-9)
        assert kappa == pytest.approx(a.kappa, abs=1e-9) and admissible == a.admissible
        active += a.kappa < 0.999
    assert active >= 5  # the comparison covers steps where the governor acts


# ---------------------------------------------------------------------- the demo
def test_the_demo_section_flies_the_helix_and_the_dive(design, tmp_path: Path) -> None:  # noqa: ANN001
    from refgov.jobs.demo_3d import DEMO_3D_SCENARIOS, three_d_section

    text = three_d_section(SMALL, tmp_path, cache=None)  # $REFGOV_CACHE_DIR: the tests' cache
    assert text.startswith("## Three dimensions")
    for name in DEMO_3D_SCENARIOS:
        summary = json.loads((tmp_path / name / "summary.json").read_text(encoding="utf-8"))
        assert summary["design_dimension"] == 3 and summary["violations"] == 0
        assert f"| {name} | {summary['governor']} | 0 |" in text
        assert (tmp_path / name / "figures" / "path_3d.png").exists()
    # the ungoverned dive breaks the envelope, and the sentence says by how much
    dive = [line for line in text.splitlines() if line.startswith("| dive | none |")][0]
    broken = int(dive.split("|")[3])
    assert broken > 0 and f"dive {broken} against 0" in text
