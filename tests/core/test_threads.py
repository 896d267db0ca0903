"""refgov.base.threads: one BLAS thread by default for refgov's processes and inside the design."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from refgov.base import threads


def test_the_command_line_defaults_to_one_blas_thread_and_keeps_a_users_choice(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    threads.single_blas_thread_by_default()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    assert os.environ["MKL_NUM_THREADS"] == "3"


def test_one_blas_thread_limits_numpys_blas_inside_the_block_only():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    code = (
        "import numpy, threadpoolctl\n"
        "from refgov.base.threads import one_blas_thread\n"
        "def n(): return max(p['num_threads'] for p in threadpoolctl.threadpool_info()"
        " if p['user_api'] == 'blas')\n"
        "with threadpoolctl.threadpool_limits(2, user_api='blas'):\n"
        "    before = n()\n"
        "    with one_blas_thread():\n"
        "        inside = n()\n"
        "    print(before, inside, n())\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in threads.BLAS_THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True).stdout.split()
    assert threadpoolctl is not None and out[1] == "1" and out[0] == out[2]


def test_the_design_is_computed_on_one_blas_thread(monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from refgov.quadrotor import design
    from refgov.quadrotor.parameters import QuadrotorParameters

    seen = []

    class Stop(Exception):
        pass

    def record(*args, **kwargs):
        seen.append(max(p["num_threads"] for p in threadpoolctl.threadpool_info()
                        if p["user_api"] == "blas"))
        raise Stop

    monkeypatch.setattr(design, "compute_envelope_design", record)
    with threadpoolctl.threadpool_limits(2, user_api="blas"), pytest.raises(Stop):
        design.design_envelope(QuadrotorParameters(), "minimal", cache=False)
    assert seen == [1]
