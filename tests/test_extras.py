"""refgov alone (no extras) designs sets, governs and flies; a missing extra is one clear line."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from refgov.base.errors import ConfigError
from refgov.base.extras import EXTRAS, available, require

OPTIONAL = sorted({m for modules in EXTRAS.values() for m in modules} | {"dask", "control"})


def _run_without_extras(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter in which every optional module fails to import."""
    prelude = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in OPTIONAL)
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=300)


def test_the_core_needs_no_extra() -> None:
    proc = _run_without_extras(
        """
        import numpy as np
        import refgov
        params = refgov.QuadrotorParameters()
        design = refgov.design_envelope(params, "minimal", cache=False)
        governor = refgov.PolynomialReferenceGovernor.from_set(design.Z)
        assert governor.backend == "numpy"
        scenario = refgov.get_scenario("paper-b")
        result = refgov.simulate(params, scenario.trajectory(), scenario.initial_state(params), 2.0,
                                 refgov.EnvelopeGovernor(design))
        assert result.summary_metrics()["violations"] == 0
        loaded = [m for m in sys.modules if m.split(".")[0] in ("matplotlib", "typer", "rich", "dask")
                  and sys.modules[m] is not None]
        assert not loaded, loaded
        print("ok")
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_the_command_without_its_extra_says_so_in_one_line() -> None:
    proc = _run_without_extras("from refgov.__main__ import main; raise SystemExit(main(['--help']))")
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "refgov[cli]" in proc.stderr


def test_require_names_the_extra() -> None:
    assert require("numpy", "core", "x").__name__ == "numpy"
    assert not available("refgov_no_such_module")
    with pytest.raises(ConfigError, match=r"pip install 'refgov\[plots\]'"):
        require("refgov_no_such_module", "plots", "Drawing figures")


def test_announce_compiling_says_it_once_when_numba_has_no_cache(tmp_path, capsys) -> None:  # noqa: ANN001
    """One line on stderr for a dispatcher with no compiled version and no cache index; none
    for one already compiled, for one whose index exists, or a second time for the same name."""
    from types import SimpleNamespace

    from refgov.base import extras

    def dispatcher(signatures: list, index: str) -> SimpleNamespace:
        cache = SimpleNamespace(_cache_file=SimpleNamespace(_index_path=index))
        return SimpleNamespace(signatures=signatures, _cache=cache)

    index = tmp_path / "kernel.nbi"
    compiled, cached = dispatcher(["sig"], str(tmp_path / "none")), dispatcher([], str(index))
    index.write_text("")
    assert not extras.announce_compiling("the test kernels", compiled, cached)
    assert capsys.readouterr().err == ""
    cold = dispatcher([], str(tmp_path / "missing.nbi"))
    assert extras.announce_compiling("the test kernels", compiled, cold)
    assert extras.announce_compiling("the test kernels", cold)  # still cold, but said already
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["refgov: compiling the test kernels with numba (first run only, then cached; "
                     "a few seconds)"]


def test_the_warm_up_without_numba_says_there_is_nothing_to_compile(monkeypatch, capsys) -> None:  # noqa: ANN001
    from refgov.jobs import warm

    monkeypatch.setattr(warm, "available", lambda module: False)
    assert warm.main() == 0
    assert capsys.readouterr().out == "refgov: numba is not installed (refgov[fast]): nothing to compile\n"


def test_the_warm_up_compiles_the_governor_s_step_in_the_foreground(monkeypatch, capsys) -> None:  # noqa: ANN001
    """make's warm-up is there to fill numba's cache before it ends: no governor it builds may
    hand its step to a background child (which make would not wait for)."""
    import os

    from refgov.core.governors import _background_compile
    from refgov.jobs import warm

    seen = []
    # unset ("" counts as unset) and restored afterwards: main() sets it for its process
    monkeypatch.setenv(_background_compile.FOREGROUND_VARIABLE, "")
    monkeypatch.setattr(warm, "available", lambda module: True)
    monkeypatch.setattr(warm, "warm", lambda: seen.append(
        (os.environ.get(_background_compile.FOREGROUND_VARIABLE),
         _background_compile.compile_in_background())) or 0.0)
    assert warm.main() == 0
    assert seen == [("1", None)]
    assert capsys.readouterr().out.startswith("refgov: numba kernels compiled and cached")


def test_every_compiled_source_reruns_the_make_warm_up() -> None:
    """Each file with a numba kernel is a prerequisite of the Makefile's warm-up stamp (with the
    warm-up itself), so that editing one refills numba's cache at the next make demo/test."""
    import glob
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    makefile = (root / "Makefile").read_text()
    block = re.search(r"^KERNEL_SOURCES := (.*?)(?<!\\)\n", makefile, re.M | re.S)
    assert block is not None
    words = block.group(1).replace("\\\n", " ").replace("$(wildcard", " ").replace(")", " ").split()
    listed = {Path(p).as_posix() for w in words for p in glob.glob(str(root / w))}
    kernels = {p.as_posix() for p in (root / "src" / "refgov").rglob("*.py")
               if re.search(r"^\s*@njit", p.read_text(), re.M)}
    assert kernels and kernels <= listed
    assert (root / "src" / "refgov" / "jobs" / "warm.py").as_posix() in listed
