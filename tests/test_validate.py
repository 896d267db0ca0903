"""The validators of refgov.base.validate: one message per kind of bad value (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.base.validate import finite_number, number_pair, reject_unknown_keys, unknown_keys


def test_finite_number() -> None:
    assert finite_number("'x'", 2) == 2.0 and finite_number("'x'", np.float32(0.5)) == 0.5
    assert finite_number("'x'", np.int64(3)) == 3.0
    with pytest.raises(ConfigError, match=r"^'x' must be a number, got True\.$"):
        finite_number("'x'", True)
    with pytest.raises(ConfigError, match=r"^'x' must be a number, got np\.True_\.$|^'x' must be a number, got True\.$"):
        finite_number("'x'", np.bool_(True))
    with pytest.raises(ConfigError, match=r"^Parameter 'm' must be a number, got str 'a'\.$"):
        finite_number("Parameter 'm'", "a", show_type=True)
    with pytest.raises(ConfigError, match=r"^'x' must be finite, got inf\.$"):
        finite_number("'x'", float("inf"))
    with pytest.raises(ConfigError, match=r"^'x' must be finite, got nan\.$"):
        finite_number("'x'", np.float64("nan"))


def test_number_pair() -> None:
    assert number_pair("'p'", [1, 2.5]) == (1.0, 2.5)
    for bad in ("ab", [1], [1, 2, 3], {"a": 1}, None):
        with pytest.raises(ConfigError, match=r"^'p' must be two finite numbers, got "):
            number_pair("'p'", bad, what="two finite numbers")
    with pytest.raises(ConfigError, match=r"^'p' must be two finite numbers, got \[1, nan\]\.$"):
        number_pair("'p'", [1, float("nan")], what="two finite numbers")
    with pytest.raises(ConfigError, match=r"^'p\[1\]' must be finite, got inf\.$"):
        number_pair("'p'", (1, float("inf")), item_label=lambda i: f"'p[{i}]'")
    with pytest.raises(ConfigError, match=r"^'p' must be a pair of numbers, got array"):
        number_pair("'p'", np.zeros(2))  # an array only where the caller allows it
    assert number_pair("'p'", np.ones(2), sequences=(np.ndarray,)) == (1.0, 1.0)


def test_unknown_keys() -> None:
    assert unknown_keys({"b": 1, "a": 2, "kind": 3}, ("c",), skip=("kind",)) == ["a", "b"]
    reject_unknown_keys({"a": 1}, {"a", "b"}, "[t] key(s)")
    with pytest.raises(ConfigError, match=r"^Unknown \[t\] key\(s\): x, y\.$"):
        reject_unknown_keys({"y": 1, "x": 2, "a": 3}, {"a"}, "[t] key(s)")
    with pytest.raises(ConfigError, match=r"^Unknown \[t\] keys: x \(known: b, a\)\.$"):
        reject_unknown_keys({"x": 1}, ("b", "a"), "[t] keys", list_known=("b", "a"))
