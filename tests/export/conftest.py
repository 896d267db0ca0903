"""Fixtures of the C export's tests: sets, exports, compiled governors and replayed states.

Everything expensive is computed once per session: the two designs (from the suite's set
cache), the governed flights whose states are replayed, and the compiled libraries (cached by
hash under the suite's cache folder).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from export_tool_checks import require_tools

from refgov.export import CExport, generate_c
from refgov.export.build import CGovernor, build_library
from refgov.export.verify import missing_cross_tools
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters


@pytest.fixture(scope="session", autouse=True)
def _session_cache_env(cache_dir):  # noqa: ANN001, ANN202
    """The session fixtures below compile and fly too: keep their caches in the suite's folder."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("REFGOV_CACHE_DIR", str(cache_dir))
        yield


@pytest.fixture(scope="session")
def cross_tools() -> None:
    """arm-none-eabi-gcc, -nm, -size and qemu-system-arm on the PATH."""
    require_tools(missing_cross_tools(), "the Cortex-M7 check")


@pytest.fixture(scope="session")
def valgrind() -> None:
    """valgrind on the PATH."""
    require_tools([] if shutil.which("valgrind") else ["valgrind"], "the instruction count")


@pytest.fixture(scope="session")
def host_cc() -> None:
    """A host C compiler."""
    require_tools([] if shutil.which(os.environ.get("CC") or "cc") else ["cc"], "the C backend")


@pytest.fixture(scope="session")
def designs(cache_dir) -> dict[str, EnvelopeDesign]:  # noqa: ANN001
    """Both liftings for the default parameters."""
    params = QuadrotorParameters()
    return {lifting: design_envelope(params, lifting, cache=cache_dir)
            for lifting in ("full", "minimal")}


@pytest.fixture(scope="session")
def exports(designs) -> Callable[[str, str], CExport]:  # noqa: ANN001
    """``exports(lifting, precision)``: the generated code, made once."""
    made: dict[tuple[str, str], CExport] = {}

    def get(lifting: str, precision: str) -> CExport:
        if (lifting, precision) not in made:
            made[lifting, precision] = generate_c(designs[lifting], precision)
        return made[lifting, precision]

    return get


@pytest.fixture(scope="session")
def compiled(exports, cache_dir, host_cc) -> Callable[[str, str], CGovernor]:  # noqa: ANN001
    """``compiled(lifting, precision)``: the export built with the host cc and loaded."""
    made: dict[tuple[str, str], CGovernor] = {}

    def get(lifting: str, precision: str) -> CGovernor:
        if (lifting, precision) not in made:
            export = exports(lifting, precision)
            made[lifting, precision] = CGovernor(export, build_library(export, cache_dir))
        return made[lifting, precision]

    return get


@dataclass(frozen=True)
class Replay:
    """Governor inputs ``[x (6), v_prev (2), v_nom (2)]`` per row, and where they came from."""

    inputs: np.ndarray
    source: np.ndarray  # "flight" or "random"

    @property
    def x(self) -> np.ndarray:
        return self.inputs[:, :6]

    @property
    def v_prev(self) -> np.ndarray:
        return self.inputs[:, 6:8]

    @property
    def v_nom(self) -> np.ndarray:
        return self.inputs[:, 8:10]


def flight_inputs(design: EnvelopeDesign, scenario: str, backend: str = "auto") -> np.ndarray:
    """``[x, v_prev, v_nom]`` of every step of a governed flight on the design plant."""
    from refgov.jobs.runs import run_scenario

    run = run_scenario(scenario, design.params, design=design, with_ungoverned=False,
                       backend=backend).result
    return np.column_stack([run.s[1:, 2:8], run.v[:-1], run.v_nom[1:]])


@pytest.fixture(scope="session")
def replay(designs, compiled) -> Replay:  # noqa: ANN001
    """At least 10,000 states: governed paper-b and paper-c flights (the Python governor and the
    float32 C backend) and random states around them, inside and outside the set."""
    design = designs["full"]
    flights = [flight_inputs(design, scenario, backend)
               for scenario in ("paper-b", "paper-c") for backend in ("auto", "c-float32")]
    flown = np.vstack(flights)
    rng = np.random.default_rng(12)
    pick = flown[rng.integers(0, len(flown), 2500)]
    scale = np.concatenate([np.abs(flown[:, :6]).max(axis=0), np.abs(flown[:, 6:]).max(axis=0)])
    perturbed = pick + rng.normal(0.0, 0.03, pick.shape) * scale
    shrunk = pick * rng.uniform(0.0, 1.2, (len(pick), 1))
    random_inputs = np.vstack([perturbed, shrunk])
    inputs = np.vstack([flown, random_inputs])
    source = np.array(["flight"] * len(flown) + ["random"] * len(random_inputs))
    return Replay(inputs, source)


@pytest.fixture(scope="session")
def minimal_paper_c(designs, compiled) -> np.ndarray:  # noqa: ANN001
    """The inputs of a paper-c flight governed by the minimal float32 C export."""
    return flight_inputs(designs["minimal"], "paper-c", "c-float32")
