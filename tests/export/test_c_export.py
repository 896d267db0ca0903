"""The generated files: their contract (API, tables, manifest) and ``refgov export c``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.base.errors import ConfigError
from refgov.export import HEADER_NAME, MANIFEST_NAME, SOURCE_NAME, ExportSet, generate_c
from refgov.export.fields import _set_fields

ENTRY_POINT = ("int refgov_step(const refgov_real x[6], const refgov_real v_prev[2],\n"
               "                const refgov_real v_nom[2], refgov_real v[2], refgov_real *kappa);")


@pytest.mark.parametrize("precision, real", [("float32", "float"), ("float64", "double")])
def test_header_keeps_the_entry_point_and_documents_the_call(exports, precision: str,
                                                             real: str) -> None:  # noqa: ANN001
    header = exports("minimal", precision).header
    assert f"typedef {real} refgov_real;" in header
    assert ENTRY_POINT in header
    for words in ("v_x, theta, q, v_y, phi, p", "v_lon, v_lat", "10 ms", "admissible",
                  "fallback beta * v_prev", "SI, angles in rad"):
        assert words in header


def test_source_is_freestanding_c_with_constant_tables_only(exports) -> None:  # noqa: ANN001
    source = exports("full", "float32").source
    includes = re.findall(r'#include\s+[<"]([^>"]+)[>"]', source)
    assert includes == [HEADER_NAME, "math.h"]
    for forbidden in ("malloc", "free(", "printf", "memcpy"):
        assert forbidden not in source
    # file-scope statics are const tables or functions: no global state that changes
    for line in source.splitlines():
        if line.startswith("static ") and "(" not in line.split("=")[0]:
            assert line.startswith("static const "), line
    libm = r"\b(exp|log|pow|sin|cos|tan|fabs|floor|ceil|fmod|frexp|ldexp|hypot)f?\s*\("
    assert not re.search(libm, source)  # sqrt is the only <math.h> function used


def test_manifest_describes_the_export(exports, designs) -> None:  # noqa: ANN001
    for lifting in ("minimal", "full"):
        export = exports(lifting, "float32")
        manifest = export.manifest
        design = designs[lifting]
        assert manifest["rows"] == design.Z.rows and manifest["dim"] == design.Z.dim
        assert (manifest["precision"], manifest["lifting"]) == ("float32", lifting)
        assert manifest["fingerprint"] == design.params.fingerprint()
        # the content digest is the design's, in the manifest and in the header
        assert manifest["set_digest"] == design.Z.digest()
        assert f'#define REFGOV_SET_DIGEST "{design.Z.digest()}"' in export.header
        assert manifest["table_bytes"] == sum(manifest["tables"].values())
        # the weights hold exactly the nonzeros of H, 4 bytes each
        assert manifest["tables"]["refgov_w"] == 4 * int(np.count_nonzero(design.Z.H))
    assert exports("minimal", "float64").manifest["tables"]["refgov_w"] == \
        2 * exports("minimal", "float32").manifest["tables"]["refgov_w"]


def test_tables_hold_the_normalised_rows_in_stored_order(exports, designs) -> None:  # noqa: ANN001
    export = exports("minimal", "float64")
    H, h = designs["minimal"].Z.H, designs["minimal"].Z.h
    norms = np.linalg.norm(H, axis=1)
    np.testing.assert_allclose(export.H, H[export.order] / norms[export.order, None],
                               rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(export.h, h[export.order] / norms[export.order], rtol=0.0,
                               atol=1e-15)
    assert sorted(export.order.tolist()) == list(range(len(H)))
    for group in export.groups:
        rows = export.H[group.start:group.stop]
        outside = np.setdiff1d(np.arange(H.shape[1]), group.columns)
        assert not rows[:, outside].any()
        assert np.all(np.diff(export.thresholds[group.start:group.stop]) >= 0.0)


def test_float32_bounds_are_tightened_and_rounded_down(exports) -> None:  # noqa: ANN001
    export = exports("minimal", "float32")
    assert np.all(export.errors > 0.0)
    assert np.all(export.h_check.astype(np.float32) == export.h_check)
    # h_check <= h - err (checked in float64, which is exact enough at this scale: 1e-16 h << err)
    assert np.all(export.h_check <= export.h - export.errors)
    assert np.all(export.h_search <= export.h_check)
    assert export.box_lower is not None and np.all(export.box_lower < 0.0)


def test_generation_is_deterministic(designs) -> None:  # noqa: ANN001
    first = generate_c(designs["minimal"], "float32")
    second = generate_c(designs["minimal"], "float32")
    assert first.files() == second.files()


def test_adapter_reads_a_set_object_with_the_documented_fields(designs) -> None:  # noqa: ANN001
    design = designs["minimal"]

    class AdmissibleSetLike:
        H, h, exponents = design.Z.H, design.Z.h, design.Z.exponents
        reference_index, decay, lifting = (3, 7), design.params.decay_factor, "minimal"
        box_lower, box_upper = design.box_lower, design.box_upper

        def fingerprint(self) -> str:
            return design.params.fingerprint()

    from_object = generate_c(AdmissibleSetLike(), "float32")
    from_design = generate_c(design, "float32")
    assert from_object.source == from_design.source


def test_bad_sets_and_precision_raise_config_errors(designs) -> None:  # noqa: ANN001
    fields = _set_fields(designs["minimal"])
    with pytest.raises(ConfigError, match="precision"):
        generate_c(fields, "float16")
    cubic = np.vstack([fields.exponents, [[3, 0, 0, 0, 0, 0, 0, 0]]])
    with pytest.raises(ConfigError, match="degree"):
        ExportSet(**{**fields.__dict__, "exponents": cubic,
                     "H": np.hstack([fields.H, np.zeros((fields.H.shape[0], 1))])})
    with pytest.raises(ConfigError, match="finite"):
        ExportSet(**{**fields.__dict__, "h": np.full_like(fields.h, np.nan)})
    with pytest.raises(ConfigError, match="reference_index"):
        ExportSet(**{**fields.__dict__, "reference_index": (3, 3)})


# -- the command line -------------------------------------------------------------------------


def test_export_c_writes_the_three_files(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         exports) -> None:  # noqa: ANN001
    out = tmp_path / "fc"
    assert main(["export", "c", "--out", str(out), "--lifting", "minimal", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {k: exports("minimal", "float32").manifest[k] for k in summary}
    assert sorted(p.name for p in out.iterdir()) == sorted([HEADER_NAME, SOURCE_NAME, MANIFEST_NAME])
    assert (out / SOURCE_NAME).read_text() == exports("minimal", "float32").source
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    for key in ("rows", "dim", "precision", "lifting", "table_bytes", "fingerprint"):
        assert manifest[key] == summary[key]


@pytest.mark.parametrize("args, words", [
    (["--precision", "float16"], "precision"),
    (["--lifting", "tiny"], "lifting"),
])
def test_export_c_bad_options_give_one_line_and_exit_2(args: list[str], words: str, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fc"
    assert main(["export", "c", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert not out.exists()


def test_export_c_unwritable_folder_gives_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["export", "c", "--out", str(blocker / "fc"), "--lifting", "minimal"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert blocker.read_text() == "not a folder"


def test_export_c_writes_nothing_when_a_file_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   exports) -> None:  # noqa: ANN001
    from refgov.export import c as c_module

    out = tmp_path / "fc"
    export = exports("minimal", "float32")
    real_files = export.files()

    class Failing(dict):
        def items(self):  # noqa: ANN202 - the third file fails while being written
            for k, (name, text) in enumerate(real_files.items()):
                if k == 2:
                    raise OSError(28, "No space left on device", str(out / name))
                yield name, text

    monkeypatch.setattr(type(export), "files", lambda self: Failing(real_files))
    with pytest.raises(OSError):
        c_module.write_c_export(export, out)
    assert list(out.iterdir()) == []


def test_export_c_from_sets_npz_matches_designing(tmp_path: Path, designs) -> None:  # noqa: ANN001
    designs["minimal"].save(tmp_path / "sets.npz")
    assert main(["export", "c", "--out", str(tmp_path / "a"), "--lifting", "minimal",
                 "--sets", str(tmp_path / "sets.npz")]) == 0
    assert main(["export", "c", "--out", str(tmp_path / "b"), "--lifting", "minimal"]) == 0
    assert (tmp_path / "a" / SOURCE_NAME).read_text() == (tmp_path / "b" / SOURCE_NAME).read_text()


def test_manifest_and_header_record_what_the_set_is_for(exports, designs) -> None:  # noqa: ANN001
    """Traceable export (issue 24): the vehicle, limits, design, closed loop and frames, from
    the inputs (the parameters' own values, so the same bytes everywhere)."""
    import math

    export = exports("minimal", "float32")
    p = designs["minimal"].params
    m = export.manifest
    assert m["vehicle"] == {"mass_kg": p.m, "J_xx_kg_m2": p.J_xx, "J_yy_kg_m2": p.J_yy,
                            "J_zz_kg_m2": p.J_zz, "arm_m": p.l, "layout": p.layout,
                            "T_max_N": p.T_max, "torque_to_thrust_m": p.rho, "d_x_per_s": p.d_x,
                            "d_y_per_s": p.d_y, "g_mps2": p.g}
    assert m["sample_time_s"] == p.Ts and m["decay"]["factor_per_sample"] == p.decay_factor
    assert m["limits"]["pitch_max_rad"] == p.theta_max and m["limits"]["roll_max_rad"] == p.phi_max
    assert m["limits"]["pitch_max_deg"] == math.degrees(p.theta_max)
    assert m["limits"]["rotor_thrust_N"] == [0.0, p.T_max]
    assert m["design"] == {"kind": "nominal", "disturbance": None}
    assert m["closed_loop"]["gains"] == {"k_p": p.k_p, "k1": p.k1, "k2": p.k2, "k3": p.k3}
    assert "positive theta accelerates +x" in m["frames"]["theta"]
    assert "accelerates -y" in m["frames"]["phi"]
    assert m["parameters"] == p.to_dict()
    header = export.header
    for words in (f"m = {p.m!r} kg", f"T_max = {p.T_max!r} N per rotor", f"Ts = {p.Ts!r} s",
                  f"beta = {p.decay_factor!r} per sample", f"|pitch| <= {math.degrees(p.theta_max)!r} deg",
                  "design   nominal", f"k1 = {p.k1!r}", "positive theta accelerates +x",
                  "positive phi accelerates -y", "the set holds for that loop"):
        assert words in header, words
    json.dumps(m)  # plain JSON values


def test_a_robust_export_says_so_and_for_which_disturbance(tmp_path: Path, designs) -> None:  # noqa: ANN001
    from refgov.export.provenance import quadrotor_provenance
    from refgov.quadrotor.disturbance import DisturbanceSpec

    p = designs["minimal"].params
    spec = DisturbanceSpec.from_mapping({"wind_max": [1.0, 0.5]})
    record = quadrotor_provenance(p, spec)
    assert record["design"] == {"kind": "robust", "disturbance": spec.to_dict()}
    assert quadrotor_provenance(p, None)["design"]["kind"] == "nominal"
    assert quadrotor_provenance(p, DisturbanceSpec())["design"]["kind"] == "nominal"  # no wind
    # the header line, as a robust export writes it
    from refgov.export.provenance import provenance_comment

    text = provenance_comment(record)
    assert "design   robust, [disturbance] wind_max = [1.0, 0.5]" in text
    assert all(len(line) <= 100 for line in text.splitlines())


def test_an_export_from_sets_npz_carries_the_config_s_record(tmp_path: Path, designs) -> None:  # noqa: ANN001
    designs["minimal"].save(tmp_path / "sets.npz")
    assert main(["export", "c", "--out", str(tmp_path / "a"), "--lifting", "minimal",
                 "--sets", str(tmp_path / "sets.npz")]) == 0
    assert main(["export", "c", "--out", str(tmp_path / "b"), "--lifting", "minimal"]) == 0
    a = json.loads((tmp_path / "a" / MANIFEST_NAME).read_text())
    b = json.loads((tmp_path / "b" / MANIFEST_NAME).read_text())
    for key in ("vehicle", "limits", "design", "closed_loop", "frames", "parameters", "sample_time_s"):
        assert a[key] == b[key], key
    assert (tmp_path / "a" / HEADER_NAME).read_text() == (tmp_path / "b" / HEADER_NAME).read_text()


@pytest.mark.parametrize("case", ["other parameters", "other lifting", "no fingerprint", "not npz"])
def test_export_c_refuses_sets_that_do_not_match_the_config(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], designs  # noqa: ANN001
) -> None:
    sets = tmp_path / "sets.npz"
    designs["minimal"].save(sets)
    args = ["--lifting", "minimal"]
    if case == "other parameters":
        config = tmp_path / "c.toml"
        config.write_text("m = 0.7\n")
        args += ["--config", str(config)]
    elif case == "other lifting":
        args = ["--lifting", "full"]
    elif case == "no fingerprint":
        with np.load(sets) as data:
            arrays = {k: data[k] for k in data.files if k != "fingerprint"}
        np.savez(sets, **arrays)
    else:
        sets.write_text("not an archive")
    out = tmp_path / "fc"
    assert main(["export", "c", "--out", str(out), "--sets", str(sets), *args]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not out.exists()


def test_missing_tools_skip_with_the_reason_and_fail_under_ci(monkeypatch: pytest.MonkeyPatch) -> None:
    from export_tool_checks import require_tools

    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="qemu-system-arm.*apt-get"):
        require_tools(["qemu-system-arm"], "the Cortex-M7 check")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        require_tools(["qemu-system-arm"], "the Cortex-M7 check")
    require_tools([], "nothing missing")  # returns


def test_simulate_backend_c_flies_with_the_compiled_export(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], host_cc  # noqa: ANN001
) -> None:
    assert main(["simulate", "paper-a", "--backend", "c", "--lifting", "minimal", "--json",
                 "--no-figures", "--out", str(tmp_path / "c")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["governor"] == "rg-exact-c" and summary["violations"] == 0


@pytest.mark.parametrize("args, words", [
    (["--backend", "fortran"], "backend"),
    (["--backend", "c", "--kappa", "bisection"], "exact"),
])
def test_simulate_bad_backend_gives_one_line_and_exit_2(
    args: list[str], words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["simulate", "paper-a", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert not out.exists()


def test_a_tilt_loop_export_says_its_state_is_the_tilt_coordinates(designs) -> None:  # noqa: ANN001
    """A set designed for the tilt loop takes [v_x, t_x, t_x', ...], not Euler angles and body
    rates: the manifest and the header say so (an embedded user feeding Euler angles would be
    outside the guarantee)."""
    from refgov.export.provenance import provenance_comment, quadrotor_provenance
    from refgov.quadrotor.disturbance import DisturbanceSpec

    p = designs["minimal"].params
    spec = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0, speed_max_mps=3.0)
    record = quadrotor_provenance(p, spec)
    assert record["closed_loop"]["inner_loop"] == "tilt"
    assert "tilt" in record["closed_loop"]["assumes"] and "t_x" in record["frames"]["x"]
    text = provenance_comment(record)
    assert "NOT Euler angles" in text and "positive theta accelerates +x" not in text
    assert all(len(line) <= 100 for line in text.splitlines())
    paper = quadrotor_provenance(p, DisturbanceSpec(wind_max=(1.0, 1.0)))
    assert paper["closed_loop"]["inner_loop"] == "paper" and "theta" in paper["frames"]["x"]
