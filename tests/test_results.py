"""Atomic output files: a failed write leaves neither a partial file nor a temporary one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.io.results import atomic_path, read_csv, to_json, write_csv, write_json


def test_failed_write_leaves_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "summary.json"
    write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("{half")
            raise RuntimeError("interrupted")
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_csv_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(size=(50, 3))
    write_csv(tmp_path / "t.csv", ["a", "b", "c"], data)
    back = read_csv(tmp_path / "t.csv")
    np.testing.assert_allclose(np.column_stack([back["a"], back["b"], back["c"]]), data, rtol=1e-9, atol=0)
    with pytest.raises(ValueError):
        write_csv(tmp_path / "u.csv", ["a"], data)
    assert not (tmp_path / "u.csv").exists()


def test_json_of_numpy_and_non_finite_values() -> None:
    text = to_json({"n": np.int64(3), "x": np.float64(0.5), "bad": float("nan"), "v": np.arange(2)})
    assert json.loads(text) == {"n": 3, "x": 0.5, "bad": None, "v": [0, 1]}


def test_outputs_get_the_mode_of_an_ordinary_file(tmp_path: Path) -> None:
    """The temporary file of an atomic write is private (mkstemp's 0600); the published output
    must be readable as any file the user writes (0666 less the umask), staged or not."""
    import stat

    from refgov.io import results
    from refgov.io.results import staged_outputs, write_text_atomic

    plain = write_text_atomic(tmp_path / "plain.txt", "x")
    with staged_outputs(tmp_path / "out"):
        (tmp_path / "out").mkdir()
        staged = write_text_atomic(tmp_path / "out" / "staged.txt", "y")
    expected = 0o666 & ~results._UMASK
    assert expected != 0o600  # the test means something only under a usual umask
    assert stat.S_IMODE(plain.stat().st_mode) == expected
    assert stat.S_IMODE(staged.stat().st_mode) == expected
