"""The export on an emulated Cortex-M7 (QEMU mps2-an500): same bits as the host, flash, cost.

Needs arm-none-eabi-gcc and qemu-system-arm (``make test`` installs them on Debian); they skip
with that reason where they are missing, and fail instead when ``CI=true``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from refgov.export.verify import (
    build_cortex_m7,
    build_host_replay,
    build_plugin,
    run_cortex_m7,
    run_host_replay,
)

#: The issue's budgets for the minimal float32 export (instructions per refgov_step on a
#: replayed paper-c flight; flash and RAM of the governor).
MEDIAN_INSTRUCTIONS = 30_000
WORST_INSTRUCTIONS = 40_000
MINIMAL_FLASH_BYTES = 128 * 1024
FULL_FLASH_BYTES = 300 * 1024
RAM_BYTES = 4 * 1024
#: The float32 step's stack bound keeps at least 10 % of the RAM budget free, so that another
#: compiler's frames (or another row order) do not take it over.
STACK_BUDGET_BYTES = int(0.9 * RAM_BYTES)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory, cross_tools, host_cc) -> Path:  # noqa: ANN001
    return build_plugin(tmp_path_factory.mktemp("plugin"))


@pytest.fixture(scope="module")
def m7_builds(tmp_path_factory: pytest.TempPathFactory, exports, cross_tools):  # noqa: ANN001, ANN201
    """``m7_builds(lifting, precision)``: the export cross-compiled once for this module (the
    replay, the flash and the stack tests read the same ELF; none writes into its folder)."""
    made: dict[tuple[str, str], object] = {}

    def get(lifting: str, precision: str):  # noqa: ANN202
        if (lifting, precision) not in made:
            folder = tmp_path_factory.mktemp(f"m7-{lifting}-{precision}")
            made[lifting, precision] = build_cortex_m7(exports(lifting, precision), folder)
        return made[lifting, precision]

    return get


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_cortex_m7_replay_is_bit_identical_to_the_host_and_counted(
    precision: str, exports, m7_builds, minimal_paper_c, plugin: Path, tmp_path: Path  # noqa: ANN001
) -> None:
    export = exports("minimal", precision)
    inputs = minimal_paper_c
    build = m7_builds("minimal", precision)
    target, counts = run_cortex_m7(build, export, inputs, tmp_path / "m7", plugin=plugin)
    host = run_host_replay(build_host_replay(export, tmp_path / "host"), export, inputs,
                           tmp_path / "host")
    assert target.tobytes() == host.tobytes()  # v, kappa and the flag, bit for bit
    assert counts is not None and len(counts) == len(inputs)
    assert np.all(counts > 0)
    if precision == "float32":
        assert np.median(counts) <= MEDIAN_INSTRUCTIONS
        assert counts.max() <= WORST_INSTRUCTIONS
        # exact and repeatable: the same inputs count the same again
        _, again = run_cortex_m7(build, export, inputs[:200], tmp_path / "again", plugin=plugin)
        np.testing.assert_array_equal(again, counts[:200])


@pytest.mark.parametrize("lifting, flash", [("minimal", MINIMAL_FLASH_BYTES), ("full", FULL_FLASH_BYTES)])
def test_tables_sit_in_flash_and_the_step_fits_in_ram(lifting: str, flash: int, exports,
                                                      m7_builds) -> None:  # noqa: ANN001
    export = exports(lifting, "float32")
    build = m7_builds(lifting, "float32")
    for name, size in export.manifest["tables"].items():
        kind, symbol_size = build.symbols[name]
        assert kind in "rR", f"{name} is in section type {kind}, not .rodata"
        assert symbol_size == size
    assert build.sections[".rodata"] >= export.manifest["table_bytes"]
    assert build.sections.get(".data", 0) == 0 and build.sections.get(".bss", 0) == 0
    assert build.code_bytes + export.manifest["table_bytes"] <= flash
    assert build.stack_bytes <= STACK_BUDGET_BYTES


def test_the_stack_bound_does_not_hang_on_the_row_order(designs, tmp_path: Path,
                                                        m7_builds) -> None:  # noqa: ANN001
    """The headroom is the slack store's (one byte per row), not a lucky grouping: the full set
    with its rows shuffled (another grouping and other frames) still fits the budget."""
    import dataclasses

    from refgov.export.c import generate_c

    design = designs["full"]
    Z = design.Z
    order = np.random.default_rng(3).permutation(Z.rows)
    shuffled = dataclasses.replace(design, Z=dataclasses.replace(Z, H=Z.H[order], h=Z.h[order]))
    canonical = m7_builds("full", "float32")  # generate_c(design, "float32"), built once
    build = build_cortex_m7(generate_c(shuffled, "float32"), tmp_path / "shuffled")
    assert build.stack_bytes <= STACK_BUDGET_BYTES
    # the slack store is a byte per row and the rest are frames: a change of order moves them
    assert abs(build.stack_bytes - canonical.stack_bytes) <= 512
