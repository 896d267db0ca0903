"""The one input boundary (refgov.io.inputs, docs/input-limits.md section 1): every kind of file the
command line reads, broken every way a user can break it, gives one ConfigError naming the file."""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from refgov.io import inputs
from refgov.cli import main
from refgov.base.errors import ConfigError
from refgov.io.inputs import read_bytes, read_npz, read_text, read_toml


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("refgov: error:") and "Traceback" not in captured.err
    return lines[0]


# ------------------------------------------------------------------ text
def test_text_is_returned_without_its_byte_order_mark(tmp_path: Path) -> None:
    path = tmp_path / "a.toml"
    path.write_bytes(b"\xef\xbb\xbfT_max = 4.5\n")
    assert read_text(path, "config file") == "T_max = 4.5\n"
    assert read_toml(path) == {"T_max": 4.5}


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"T_max = 4.5\n\x00\x01", "binary file, not text \\(a NUL byte at offset 12\\)"),
        (b"T_max = \x9e\n", "not UTF-8 text \\(byte 0x9e at offset 8\\)"),
        (b"\xff\xfeT\x00", "binary"),  # UTF-16 has NULs: refused as binary, not as mojibake
    ],
)
def test_binary_and_non_utf8_files_are_named_with_the_offset(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "c.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=match) as info:
        read_toml(path, "config file")
    assert str(path) in str(info.value) and "config file" in str(info.value)


def test_missing_files_folders_and_pipes_are_refused_without_reading(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="Cannot read config file .*No such file"):
        read_text(tmp_path / "nope.toml", "config file")
    with pytest.raises(ConfigError, match="is a folder"):
        read_text(tmp_path, "config file")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # reading it would block forever
    with pytest.raises(ConfigError, match="not a regular file"):
        read_text(fifo, "config file")


def test_files_over_the_cap_are_refused_before_they_are_read(tmp_path: Path) -> None:
    path = tmp_path / "big.csv"
    path.write_bytes(b"0,0,0\n" * 100)
    assert len(read_bytes(path, "samples file", limit=600)) == 600
    with pytest.raises(ConfigError, match="holds 600 bytes, more than the 599"):
        read_bytes(path, "samples file", limit=599)


# ------------------------------------------------------------------ TOML
@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("T_max = = 4.5\n", "Malformed TOML in config file"),
        ("a = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
        ("T_max = " + "9" * 5000 + "\n", "Malformed TOML"),  # beyond Python's int conversion
        ("T_max = 9223372036854775808\n", "'T_max' is an integer outside TOML's 64-bit range"),
        ("[scenario]\nstart_offset = [1, -9223372036854775809]\n", "'scenario.start_offset\\[1\\]'"),
    ],
)
def test_malformed_toml_is_one_sentence(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        read_toml(path)


def test_integers_at_the_ends_of_the_64_bit_range_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("a = 9223372036854775807\nb = -9223372036854775808\n", encoding="utf-8")
    assert read_toml(path) == {"a": 2**63 - 1, "b": -(2**63)}


# ------------------------------------------------------------------ npz
def _npz_bytes(**arrays: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def test_npz_arrays_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "s.npz"
    H = np.arange(12.0).reshape(3, 4)
    path.write_bytes(_npz_bytes(H=H, lifting=np.array("full")))
    arrays = read_npz(path, "--sets file")
    np.testing.assert_array_equal(arrays["H"], H)
    assert str(arrays["lifting"]) == "full"


def _with_header(shape: tuple[int, ...]) -> bytes:
    """A one-member archive whose .npy header declares ``shape`` (float64) and holds 8 bytes."""
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": shape})
    member.write(b"\x00" * 8)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("H.npy", member.getvalue())
    return out.getvalue()


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"PK\x03\x04 not really a zip", "not a readable .npz file"),
        (b"\x93NUMPY this is a lone .npy", "not a readable .npz file"),
        (_npz_bytes(H=np.array([{"a": 1}], dtype=object)), "holds Python objects"),
        (_with_header((10**12,)), "declares 8,000,000,000,000 bytes of data, beyond the cap"),
        (_with_header((3,)), "not a readable .npz file"),  # header says 24 bytes, data has 8
    ],
)
def test_hostile_npz_files_never_allocate_or_unpickle(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "s.npz"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=match) as info:
        read_npz(path, "--sets file")
    assert str(path) in str(info.value)


# ------------------------------------------------------------------ every reader of the CLI
GARBAGE = bytes(range(256)) * 4


def test_a_binary_config_file_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's first case: a binary file passed as --config (UnicodeDecodeError on main)."""
    config = tmp_path / "photo.toml"
    config.write_bytes(GARBAGE)
    for argv in (["simulate", "paper-a"], ["design"], ["demo"], ["sweep"], ["export", "c"]):
        out = tmp_path / "out"
        assert main([*argv, "--config", str(config), "--out", str(out)]) == 2
        line = _one_error_line(capsys)
        assert "config file" in line and str(config) in line and "binary" in line
        assert not out.exists()


def test_every_other_file_the_cli_reads_goes_through_the_boundary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(GARBAGE)
    out = tmp_path / "out"
    # --grid
    assert main(["sweep", "--grid", str(garbage), "--out", str(out)]) == 2
    assert "sweep grid file" in _one_error_line(capsys)
    # --sets
    assert main(["export", "c", "--sets", str(garbage), "--out", str(out)]) == 2
    assert "--sets file" in _one_error_line(capsys)
    # a [trajectory] samples file
    config = tmp_path / "c.toml"
    config.write_text('[trajectory]\nkind = "samples"\nfile = "garbage.bin"\n', encoding="utf-8")
    assert main(["simulate", "custom", "--no-governor", "--config", str(config), "--out", str(out)]) == 2
    assert "samples file" in _one_error_line(capsys)
    # a sweep journal that is not a refgov journal
    out.mkdir()
    (out / "journal.jsonl").write_bytes(GARBAGE)
    assert main(["sweep", "--out", str(out)]) == 2
    assert "journal" in _one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["journal.jsonl"]


def test_a_corrupt_cached_set_is_recomputed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from refgov.quadrotor.design import design_cache_key, design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters

    params = QuadrotorParameters()
    key = design_cache_key(params, "minimal", None)
    (tmp_path / f"envelope-{key}.npz").write_bytes(_with_header((10**12,)))
    design = design_envelope(params, "minimal", cache=tmp_path)
    assert not design.from_cache and design.Z.rows > 0
    again = design_envelope(params, "minimal", cache=tmp_path)  # the bad entry was replaced
    assert again.from_cache and again.Z.rows == design.Z.rows


def test_the_journal_reader_counts_records_of_the_wrong_shape_as_torn(tmp_path: Path) -> None:
    from refgov.jobs.journaled import read_journal

    path = tmp_path / "journal.jsonl"
    path.write_text(
        '{"id": "a", "row": {"id": "a", "x": 1.0, "y": null}}\n'
        '{"id": "b", "row": {"x": "text"}}\n'        # not a number: not refgov's
        '{"id": "c", "row": {"x": true}}\n'          # a bool is no measurement either
        + '{"id": "d", "row": ' + "[" * 5000 + "]" * 5000 + "}\n",  # nested too deeply
        encoding="utf-8",
    )
    rows, bad = read_journal(path)
    assert list(rows) == ["a"] and bad == 3


def test_the_boundary_is_the_only_reader(tmp_path: Path) -> None:
    """No module of the package opens a user's file by itself: the readers are inputs.py's."""
    package = Path(inputs.__file__).parents[1]
    allowed = {"inputs.py", "cache.py", "results.py"}  # cache: its own sources; results: read_csv
    offenders = []
    for path in package.rglob("*.py"):
        if path.name in allowed or "export" in path.parts:  # export: files it generated itself
            continue
        text = path.read_text(encoding="utf-8")
        # a module may hash its own source (the compiled kernels' cache keys)
        for own in ("Path(__file__).read_bytes()", "Path(_numba_kernels.__file__).read_bytes()",
                    "Path(_compiled_kernels.__file__).read_bytes()",
                    "Path(_compiled_judging.__file__).read_bytes()"):
            text = text.replace(own, "")
        for needle in ("np.load(", "tomllib.load", ".read_bytes()", "open(p, encoding"):
            if needle in text:
                offenders.append(f"{path.relative_to(package)}: {needle}")
    assert offenders == []
