"""Atomic output files: a failed write leaves neither a partial file nor a temporary one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.results import atomic_path, read_csv, to_json, write_csv, write_json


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
