"""The fuzz suite of the command line (issue 15, docs/input-limits.md section 7).

Hypothesis mutates valid configs (every table: parameters, ``[scenario]``, ``[trajectory]``,
``[disturbance]``), sweep grids and trajectory CSVs, writes random bytes as every kind of file the
command line reads, and draws random argument lists. Every example runs the real ``refgov.cli.main``
in a fresh folder and must end in one of two ways:

- success (status 0) with complete outputs: every ``summary.json`` beside its ``timeseries.csv``
  and four figures, every ``sets.npz`` readable, every export with its three files;
- status 2 with exactly one line on stderr, no traceback, and no output folder created.

Nothing else is allowed (no other status, no second line, no temporary file left). The examples
are derandomised and bounded (``max_examples``), so the suite costs the same in CI every time.
Flights are kept short by ``--max-samples`` (a mutated duration cannot start an hour-long flight)
and fly ungoverned unless the parameters are the defaults (no set design per example). Sweeps
and the demo start a Dask cluster or a process pool per run: their examples stop where the job
would start (a sentinel replaces the cluster connection and ``run_demo``), after every check of
their inputs; their real runs are tested in tests/test_sweep.py and tests/test_interrupts.py.

The examples that found bugs are kept as explicit regression cases at the end of the file.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import functools
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from refgov.cli import main
from refgov.io.results import SUMMARY_KEYS, TIMESERIES_COLUMNS

FUZZ = settings(deadline=None, derandomize=True, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
#: ``REFGOV_FUZZ_EXAMPLES=N`` hunts instead: N random (not derandomised) examples per test.
HUNT = int(os.environ.get("REFGOV_FUZZ_EXAMPLES", "0"))
if HUNT:
    FUZZ = settings(FUZZ, derandomize=False)


def examples(n: int) -> settings:
    """The suite's settings with ``n`` examples (or the hunt's count)."""
    return settings(FUZZ, max_examples=HUNT or n)
#: Flights of the fuzz suite end by 1 s (100 samples of 10 ms), or are refused.
MAX_SAMPLES = ["--max-samples", "100"]
FIGURES = ("path.png", "constraints.png", "references.png", "kappa.png")


class _Reached(BaseException):
    """Raised where a sweep or the demo would start its cluster: every input check passed."""


# ------------------------------------------------------------------ running one example
@contextlib.contextmanager
def _workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="refgov-fuzz-") as tmp:
        previous = os.getcwd()
        os.chdir(tmp)
        try:
            yield Path(tmp)
        finally:
            os.chdir(previous)


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _run(argv: list[str], work: Path) -> tuple[int | None, str, str]:
    """``main(argv)`` with stdout and stderr captured; status None when a sentinel was reached."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except _Reached:
            rc = None
    return rc, out.getvalue(), err.getvalue()


def _check_complete(work: Path) -> None:
    """Every output a success left is whole."""
    for summary_path in work.rglob("summary.json"):
        folder = summary_path.parent
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        assert set(SUMMARY_KEYS) <= set(summary), summary_path
        lines = (folder / "timeseries.csv").read_text(encoding="utf-8").splitlines()
        assert lines[0] == ",".join(TIMESERIES_COLUMNS) and len(lines) == summary["samples"] + 1
        governed = summary["governor"] != "none"  # kappa.png only where a governor ran
        for name in FIGURES if governed else FIGURES[:3]:
            assert (folder / "figures" / name).stat().st_size > 0, folder
    for sets in work.rglob("sets.npz"):
        with np.load(sets, allow_pickle=False) as data:
            assert "Z_H" in data.files
    for manifest in work.rglob("manifest.json"):
        json.loads(manifest.read_text(encoding="utf-8"))
        assert (manifest.parent / "refgov_governor.h").is_file()
        assert (manifest.parent / "refgov_governor.c").is_file()


def _outcome(argv: list[str], work: Path, inputs: set[str], *, flies: bool = False) -> int | None:
    """Run and judge one example (see the module docstring); return its status."""
    rc, out, err = _run(argv, work)
    if os.environ.get("REFGOV_FUZZ_LOG"):
        with open(os.environ["REFGOV_FUZZ_LOG"], "a", encoding="utf-8") as log:
            log.write(f"{rc}\t{argv[:2]}\t{err.strip()[:150]}\n")
    assert "Traceback" not in err and "Traceback" not in out, err
    left = _tree(work) - inputs
    assert not [p for p in left if p.endswith(".tmp")], left
    if rc is None:  # a sweep or the demo would have started: nothing written before that
        assert err == "" and left == set(), (err, left)
    elif rc == 0:
        if flies:
            assert any(p.endswith("summary.json") for p in left), (argv, left)
        _check_complete(work)
    else:
        assert rc == 2, (argv, rc, err)
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("refgov: error: "), err
        assert left == set(), (argv, err, left)
    return rc


@pytest.fixture(autouse=True)
def _no_clusters(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep stops where it would connect to Dask; the demo where it would run."""
    import refgov.jobs.batches
    import refgov.jobs.comparison
    import refgov.jobs.report
    import refgov.jobs.robustness
    import refgov.jobs.sweep.engine

    @contextlib.contextmanager
    def reached(*args: Any, **kwargs: Any) -> Iterator[Any]:
        raise _Reached
        yield  # pragma: no cover

    def demo(*args: Any, **kwargs: Any) -> Path:
        raise _Reached

    monkeypatch.setattr(refgov.jobs.sweep.engine, "_connect", reached)
    monkeypatch.setattr(refgov.jobs.batches, "connect", reached)  # a campaign's cluster
    monkeypatch.setattr(refgov.jobs.report, "run_demo", demo)
    monkeypatch.setattr(refgov.jobs.robustness, "run_study", demo)
    monkeypatch.setattr(refgov.jobs.comparison, "comparison_section", demo)


# ------------------------------------------------------------------ TOML documents
def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):  # JSON's escapes of control characters are TOML's too
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def toml_text(doc: dict[str, Any]) -> str:
    """A TOML document: scalars first, then one ``[table]`` per top-level dict."""
    head = [f"{json.dumps(k, ensure_ascii=False)} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k, ensure_ascii=False)}]\n" + "".join(f"{json.dumps(str(kk), ensure_ascii=False)} = {_toml_value(vv)}\n"
                                               for kk, vv in v.items())
              for k, v in doc.items() if isinstance(v, dict)]
    return "\n".join(head) + "\n\n" + "\n".join(tables)


HOSTILE_NUMBERS = [0, -0.0, -1, 1e-300, 5e-324, 1e308, -1e308, 1e30, 2**63 - 1, -(2**63),
                   math.nan, math.inf, -math.inf, 0.3, 1e3, 1e6, 20.0, 1.8, 0.61, 4.5]
scalar = st.one_of(
    st.sampled_from(HOSTILE_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.booleans(),
    st.text(max_size=12),
    st.just(datetime.date(1979, 5, 27)),
)
value = st.recursive(scalar, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                      st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                     max_leaves=8)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path and list index of a document."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((*prefix, i))
            out.extend(_paths(v, (*prefix, i)))
    return out


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for step in path:
        doc = doc[step]
    return doc


def _set(doc: Any, path: tuple[Any, ...], new: Any) -> None:
    _get(doc, path[:-1])[path[-1]] = new


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


@st.composite
def mutated(draw: st.DrawFn, base: dict[str, Any], extra_keys: list[str]) -> str:
    """``base`` after 1-3 structured mutations, as TOML text (sometimes then broken as text)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        kind = draw(st.sampled_from(["perturb"] * 4 + ["replace"] * 3 + ["delete", "add", "table"]))
        if kind == "perturb":  # a plausible change of one number: most of these still fly
            numeric = [p for p in paths if _is_number(_get(doc, p))]
            if numeric:
                path = draw(st.sampled_from(numeric))
                factor = draw(st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, 10.0, -1.0]))
                _set(doc, path, type(_get(doc, path))(_get(doc, path) * factor))
        elif kind in ("replace", "delete") and paths:
            path = draw(st.sampled_from(paths))
            parent = doc
            for step in path[:-1]:
                parent = parent[step]
            if kind == "delete":
                del parent[path[-1]]
            else:
                parent[path[-1]] = draw(value)
        elif kind == "add":
            tables = [k for k, v in doc.items() if isinstance(v, dict)]
            target = doc if not tables or draw(st.booleans()) else doc[draw(st.sampled_from(tables))]
            target[draw(st.sampled_from(extra_keys) | st.text(min_size=1, max_size=8))] = draw(value)
        else:
            doc[draw(st.sampled_from(["scenario", "trajectory", "disturbance", "grid", "random"]))] = \
                draw(st.dictionaries(st.sampled_from(extra_keys), value, max_size=3))
    text = toml_text(doc)
    damage = draw(st.sampled_from(["none"] * 8 + ["duplicate", "truncate"]))
    if damage == "duplicate":  # a table given twice
        tables = [line for line in text.splitlines() if line.startswith("[")]
        if tables:
            text += "\n" + draw(st.sampled_from(tables)) + '\n"x" = 1\n'
    elif damage == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    return text


BASE_CONFIG: dict[str, Any] = {
    "T_max": 4.5, "theta_max_deg": 25.0, "m": 0.61, "d_x": 0.544, "d_y": 0.236, "beta": 0.98,
    "scenario": {"start_offset": [0.5, 0.5], "start_velocity": [0.0, 0.0], "duration": 0.3},
    "trajectory": {"kind": "circle", "radius": 1.8, "rate": 1.0, "center": [0.0, 0.0], "phase": 0.0},
    "disturbance": {"wind_max": [1.0, 1.0], "model_mismatch": "none", "rate_max_deg_s": 220.0,
                    "intersample_points": 4},
}
CONFIG_KEYS = ["kind", "radius", "rate", "scale", "points", "times", "speed", "file", "smoothing",
               "rate_start", "rate_end", "ramp_duration", "start_offset", "duration", "wind_max",
               "coning_max", "k1", "Ts", "layout", "reference_decay", "angle_margin_deg", "A_aero"]
#: The base config with each kind of [trajectory] (mutations then apply to any of them).
CONFIG_BASES = [BASE_CONFIG] + [{**BASE_CONFIG, "trajectory": path} for path in (
    {"kind": "ramp", "radius": 1.0, "rate_start": 0.5, "rate_end": 2.0, "ramp_duration": 1.0},
    {"kind": "lemniscate", "scale": 2.5, "rate": 1.0},
    {"kind": "waypoints", "points": [[0, 0], [1, 0], [1, 1]], "speed": 2.0},
    {"kind": "waypoints", "points": [[0, 0], [1, 0]], "times": [0.0, 0.5]},
)]


@examples(25)
@given(text=st.sampled_from(CONFIG_BASES).flatmap(lambda base: mutated(base, CONFIG_KEYS)),
       scenario=st.sampled_from(["custom", "paper-a", "stop"]),
       plant=st.sampled_from(["design", "nonlinear"]))
def test_mutated_configs(text: str, scenario: str, plant: str) -> None:
    with _workdir() as work:
        (work / "c.toml").write_text(text, encoding="utf-8")
        _outcome(["simulate", scenario, "--no-governor", "--plant", plant, "--config", "c.toml",
                  "--out", "out", *MAX_SAMPLES], work, {"c.toml"}, flies=True)


@examples(10)
@given(text=mutated({k: v for k, v in BASE_CONFIG.items() if k in ("scenario", "trajectory")},
                    ["start_offset", "start_velocity", "duration", "radius", "rate", "kind"]))
def test_mutated_scenarios_governed(text: str) -> None:
    """Default parameters, so the governor's sets come from the cache: the governed start too."""
    with _workdir() as work:
        (work / "c.toml").write_text(text, encoding="utf-8")
        _outcome(["simulate", "custom", "--config", "c.toml", "--out", "out", *MAX_SAMPLES], work,
                 {"c.toml"}, flies=True)


BASE_GRID: dict[str, Any] = {
    "duration_s": 0.5, "window_s": 0.2, "tracked_tolerance": 0.05, "kappa_method": "exact",
    "lifting": "full",
    "grid": {"radius": [1.0, 1.8], "rate": {"start": 0.5, "stop": 1.0, "num": 2}, "mass": [0.61],
             "d_x": [0.544], "offset": [[0.0, 0.0], [0.5, 0.5]]},
}
BASE_RANDOM: dict[str, Any] = {
    "duration_s": 0.5, "window_s": 0.2,
    "random": {"count": 3, "seed": 1, "radius_range": [1.0, 2.5], "rate_range": [0.5, 2.5],
               "offset_range": [0.0, 0.5], "mass": [0.61, 0.8]},
}
GRID_KEYS = ["radius", "rate", "mass", "d_x", "d_y", "offset", "count", "seed", "num", "start",
             "stop", "duration_s", "window_s", "random", "grid"]


@examples(40)
@given(text=st.one_of(mutated(BASE_GRID, GRID_KEYS), mutated(BASE_RANDOM, GRID_KEYS)))
def test_mutated_grids(text: str) -> None:
    with _workdir() as work:
        (work / "g.toml").write_text(text, encoding="utf-8")
        _outcome(["sweep", "--grid", "g.toml", "--out", "out"], work, {"g.toml"})


BASE_CAMPAIGN: dict[str, Any] = {
    "count": 3, "seed": 1, "duration_s": 0.5, "plants": ["design", "nonlinear"],
    "designs": ["nominal", "none", {"wind_max": [1.0, 1.0]}], "kappa_method": ["exact", "bisection"],
    "vehicles": {"mass": [0.61, 0.7]},
    "trajectory": {"kinds": ["circle", "waypoints"], "circle": {"radius": [1.0, 2.5], "rate": 1.0},
                   "waypoints": {"points": [3, 4], "extent": [1.0, 2.0], "speed": [0.5, 2.0]}},
    "start": {"offset": [0.0, 0.5], "velocity": 0.2},
    "wind": {"kinds": ["none", "constant", "sine"], "constant": [0.0, 2.0],
             "sine": {"amplitude": [0.0, 2.0], "period": [2.0, 10.0]}},
}
CAMPAIGN_KEYS = ["count", "seed", "duration_s", "plants", "designs", "radius", "rate", "offset",
                 "velocity", "kinds", "constant", "steps", "dryden", "distribution", "low", "high",
                 "values", "mass", "wind_max", "implementation", "lifting"]


@examples(40)
@given(text=mutated(BASE_CAMPAIGN, CAMPAIGN_KEYS))
def test_mutated_campaigns(text: str) -> None:
    """A campaign stops where its cluster would start: every check of the file is before it."""
    with _workdir() as work:
        (work / "camp.toml").write_text(text, encoding="utf-8")
        _outcome(["campaign", "camp.toml", "--out", "out", "--max-samples", "1000"], work,
                 {"camp.toml"})


def _csv_rows() -> list[list[str]]:
    t = np.arange(0.0, 1.01, 0.1)
    return [["t", "x", "y"]] + [[f"{a:g}", f"{math.cos(a):.6f}", f"{math.sin(a):.6f}"] for a in t]


@st.composite
def mutated_csv(draw: st.DrawFn) -> bytes:
    rows = _csv_rows()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["nudge"] * 4 + ["field", "field", "drop_field", "add_field",
                                     "swap", "drop_row", "dup_row", "blank", "header"]))
        i = draw(st.integers(1, len(rows) - 1)) if len(rows) > 1 else 0
        if kind == "nudge" and len(rows[i]) == 3:  # a plausible change of x or y: still a path
            with contextlib.suppress(ValueError):
                rows[i][draw(st.sampled_from([1, 2]))] = f"{float(rows[i][1]) * draw(st.sampled_from([0.5, 2.0, -1.0, 1e3])):g}"
        elif kind == "field" and rows[i]:
            rows[i][draw(st.integers(0, len(rows[i]) - 1))] = draw(st.sampled_from(
                ["nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "", " ", "x", "0x10", "1_0",
                 "١", "1e999", "--1", "0"]) | st.text(max_size=6).filter(lambda s: "\n" not in s and "\r" not in s))
        elif kind == "drop_field" and rows[i]:
            rows[i].pop()
        elif kind == "add_field":
            rows[i].append("0")
        elif kind == "swap" and len(rows) > 2:
            rows[1], rows[i] = rows[i], rows[1]
        elif kind == "drop_row" and len(rows) > 1:
            del rows[draw(st.integers(1, len(rows) - 1)):]
        elif kind == "dup_row":
            rows.insert(i, list(rows[i]))
        elif kind == "blank":
            rows.insert(i, [])
        else:
            rows.insert(i, ["t", "x", "y"])
    text = "\n".join(",".join(r) for r in rows) + "\n"
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8-sig", "latin-1", "utf-16"]))
    data = text.encode(encoding, errors="replace")
    if draw(st.booleans()) and draw(st.booleans()):
        data = data.replace(b"\n", b"\r\n")
    return data


@examples(15)
@given(data=mutated_csv(), smoothing=st.sampled_from([0.0, 0.0, 0.1, 1e300]))
def test_mutated_trajectory_csvs(data: bytes, smoothing: float) -> None:
    with _workdir() as work:
        (work / "path.csv").write_bytes(data)
        (work / "c.toml").write_text(
            f'[scenario]\nduration = 0.5\n[trajectory]\nkind = "samples"\nfile = "path.csv"\n'
            f"smoothing = {smoothing!r}\n", encoding="utf-8")
        _outcome(["simulate", "custom", "--no-governor", "--config", "c.toml", "--out", "out",
                  *MAX_SAMPLES], work, {"path.csv", "c.toml"}, flies=True)


FILE_ARGS = {
    "config": (["simulate", "paper-a", "--no-governor", *MAX_SAMPLES, "--config"], "c.toml"),
    "grid": (["sweep", "--out", "out", "--grid"], "g.toml"),
    "campaign": (["campaign", "--out", "out"], "camp.toml"),
    "sets": (["export", "c", "--out", "out", "--sets"], "s.npz"),
    "samples": (["simulate", "custom", "--no-governor", "--config", "t.toml", "--out", "out",
                 *MAX_SAMPLES, "--json", "--seed"], "path.csv"),
}


@examples(40)
@given(kind=st.sampled_from(sorted(FILE_ARGS) + ["journal"]),
       data=st.one_of(st.binary(max_size=600), st.text(max_size=200).map(str.encode),
                      st.sampled_from([b"", b"\xef\xbb\xbf", b"PK\x03\x04", b"\x93NUMPY\x01\x00"])))
def test_random_bytes_as_every_file(kind: str, data: bytes) -> None:
    with _workdir() as work:
        inputs = set()
        if kind == "journal":  # a sweep folder whose journal is random bytes
            (work / "out").mkdir()
            (work / "out" / "journal.jsonl").write_bytes(data)
            inputs = {"out", "out/journal.jsonl"}
            argv = ["sweep", "--out", "out"]
        elif kind == "samples":
            (work / "t.toml").write_text('[scenario]\nduration = 0.5\n[trajectory]\nkind = "samples"\n'
                                         'file = "path.csv"\n', encoding="utf-8")
            (work / "path.csv").write_bytes(data)
            inputs = {"t.toml", "path.csv"}
            argv = FILE_ARGS[kind][0] + ["0"]
        else:
            prefix, name = FILE_ARGS[kind]
            (work / name).write_bytes(data)
            inputs = {name}
            argv = prefix + [name] + (["--out", "out"] if kind == "config" else [])
        _outcome(argv, work, inputs)


@functools.lru_cache(maxsize=1)
def _sets_npz() -> dict[str, np.ndarray]:
    """The arrays of a valid minimal-lifting sets.npz (refgov design --out)."""
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sets.npz"
        design_envelope(QuadrotorParameters(), "minimal", cache=True).save(path)
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}


NPZ_FIELDS = ["Z_H", "Z_h", "Z_exponents", "Z_box_lower", "Z_box_upper", "reference_index", "decay",
              "lifting", "fingerprint", "state_names"]


@examples(20)
@given(field=st.sampled_from(NPZ_FIELDS),
       change=st.sampled_from(["drop", "nan", "inf", "strings", "ravel", "transpose", "head", "empty",
                               "negate", "scale", "float", "3d", "bool"]),
       precision=st.sampled_from(["float32", "float64"]))
def test_mutated_sets_files(field: str, change: str, precision: str) -> None:
    """One array of a valid --sets file changed: export c refuses it in one line or exports."""
    arrays = dict(_sets_npz())
    a = np.asarray(arrays[field])
    numeric = np.issubdtype(a.dtype, np.number)
    if change == "drop":
        del arrays[field]
    elif change in ("nan", "inf") and numeric and a.size:
        b = a.astype(float).copy()
        b.flat[0] = math.nan if change == "nan" else math.inf
        arrays[field] = b
    elif change == "strings":
        arrays[field] = np.array(["a", "b"])
    elif change == "ravel":
        arrays[field] = a.ravel()
    elif change == "transpose":
        arrays[field] = a.T
    elif change == "head":
        arrays[field] = a.ravel()[:2]
    elif change == "empty":
        arrays[field] = np.zeros((0,) + a.shape[1:], dtype=a.dtype)
    elif change == "negate" and numeric:
        arrays[field] = -a
    elif change == "scale" and numeric:
        arrays[field] = a * 1e300
    elif change == "float" and numeric:
        arrays[field] = a.astype(float) + 0.5
    elif change == "3d":
        arrays[field] = a[None, ...]
    elif change == "bool":
        arrays[field] = np.ones(a.shape, dtype=bool)
    with _workdir() as work:
        np.savez(work / "s.npz", **arrays)
        _outcome(["export", "c", "--sets", "s.npz", "--lifting", "minimal", "--precision", precision,
                  "--out", "out"], work, {"s.npz"})


VOCABULARY = [
    "simulate", "design", "demo", "sweep", "export", "c", "--help", "--version", "--list",
    "paper-a", "paper-c", "stop", "custom", "square", "--config", "short.toml", "bin.toml",
    "missing.toml", "--out", "out", "--json", "--no-governor", "--no-cache", "--plant", "design",
    "nonlinear", "rotorpy", "moon", "--kappa", "exact", "bisection", "--lifting", "full", "minimal",
    "--wind", "constant:1,1", "dryden:0.5", "steps:2", "sine:1,2", "sine:1,0", "dryden:1e300",
    "constant:nan,0", "gusty:", "--seed", "-1", "3", "99999999999999999999", "--max-samples", "0",
    "10", "1e3", "--grid", "grid.toml", "--workers", "0", "2", "--scheduler", "tcp://x:1", "--sets",
    "--precision", "float32", "float64", "--backend", "numpy", "auto", "c", "--plants", "",
    "nonlinear,moon", "--", "-", "-x", "--out=", "é", "campaign", "robust", "compare", "camp.toml",
    "--flights", "-3", "--quick", "--no-price", "--no-sweep", "--no-robust", "--governor", "cg",
    "linear-rg", "clamp", "none", "--campaign", "--flight", "paper-c-design-nominal-0",
]


@examples(60)
@given(command=st.sampled_from([[], ["simulate"], ["simulate"], ["design"], ["export"],
                                 ["export", "c"], ["sweep"], ["demo"], ["campaign"], ["robust"],
                                 ["compare"]]),
       tokens=st.lists(st.sampled_from(VOCABULARY) | st.text(max_size=8).filter(lambda s: "\x00" not in s),
                       max_size=8))
def test_random_argument_lists(command: list[str], tokens: list[str]) -> None:
    argv = command + tokens
    with _workdir() as work:
        (work / "short.toml").write_text("[scenario]\nduration = 0.3\n", encoding="utf-8")
        (work / "bin.toml").write_bytes(bytes(range(256)))
        (work / "grid.toml").write_text("duration_s = 0.5\nwindow_s = 0.2\n[grid]\nradius = [1.0]\n"
                                        "rate = [1.0]\n", encoding="utf-8")
        (work / "camp.toml").write_text("count = 2\nduration_s = 0.5\n", encoding="utf-8")
        inputs = {"short.toml", "bin.toml", "grid.toml", "camp.toml"}
        if argv[:1] == ["simulate"]:
            if "--backend" in argv:  # the C backends compile: not here
                argv = [a for a in argv if a != "c"]
            # short flights, so that the options after the cap (winds, plants) are reached too
            argv += ([] if "--config" in argv else ["--config", "short.toml"]) + MAX_SAMPLES
        _outcome(argv, work, inputs)


# ------------------------------------------------------------------ regressions found by the fuzz suite
REGRESSIONS: dict[str, tuple[dict[str, str], list[str]]] = {
    # `refgov` and `refgov export` alone printed their help, then "refgov: error: " (empty), status 2
    "no arguments": ({}, []),
    "a group without its command": ({}, ["export"]),
    # TypeError: unhashable type: 'list' (the kind looked up in a dict)
    "a list as the trajectory's kind": (
        {"c.toml": '[trajectory]\nkind = []\n'}, ["simulate", "custom", "--config", "c.toml"]),
    # ValueError from numpy's seed sequence: a negative random.seed
    "a negative sweep seed": (
        {"g.toml": "[random]\ncount = 3\nseed = -1\n"}, ["sweep", "--grid", "g.toml", "--out", "out"]),
    # a NumPy overflow warning line, then the error (or a traceback from SciPy for dryden)
    "a wind of 1e300 m/s": ({}, ["simulate", "paper-a", "--wind", "dryden:1e300", "--out", "out"]),
}


@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regressions_found_by_fuzzing(name: str) -> None:
    files, argv = REGRESSIONS[name]
    with _workdir() as work:
        for file, text in files.items():
            (work / file).write_text(text, encoding="utf-8")
        _outcome(argv, work, set(files))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("Z_box_lower", lambda a: a[:2]),                    # IndexError in the box lookup
        ("Z_H", lambda a: np.array(["a", "b"])),             # ValueError: string to float
        ("reference_index", lambda a: np.array([np.nan, 7.0])),  # ValueError: int(nan)
        ("decay", lambda a: np.array([0.98, 0.5, 1.0])),     # TypeError: float() of three numbers
        ("Z_box_lower", lambda a: a * 1e300),                # ValueError: below every float32
        ("reference_index", lambda a: a[None]),              # TypeError: int() of a row
    ],
    ids=["short box", "strings", "nan index", "three decays", "huge box", "2-D index"],
)
def test_regressions_of_sets_files(field: str, value: Any) -> None:
    """Found by test_mutated_sets_files (and by hand before it): each was a traceback."""
    arrays = dict(_sets_npz())
    arrays[field] = value(arrays[field])
    with _workdir() as work:
        np.savez(work / "s.npz", **arrays)
        assert _outcome(["export", "c", "--sets", "s.npz", "--lifting", "minimal", "--out", "out"],
                        work, {"s.npz"}) == 2
