"""Nothing listens beyond the loopback (issue 24, item 10): the embedded Dask cluster of a sweep
or a campaign binds its scheduler, its workers and every HTTP server to 127.0.0.1, and the
scheduler's HTTP server answers the health check only (no dashboard, no /info pages)."""

from __future__ import annotations

import ipaddress
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")
pytest.importorskip("distributed")


def _listening(root: int) -> set[tuple[int, str, int]]:
    """``(pid, ip, port)`` of every listening inet socket of ``root`` and its descendants."""
    found: set[tuple[int, str, int]] = set()
    try:
        parent = psutil.Process(root)
        tree = [parent, *parent.children(recursive=True)]
    except psutil.NoSuchProcess:
        return found
    for proc in tree:
        try:
            sockets = proc.net_connections(kind="inet")
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        found.update((proc.pid, s.laddr.ip, s.laddr.port) for s in sockets
                     if s.status == psutil.CONN_LISTEN)
    return found


def _sockets_while_running(argv: list[str], cwd: Path) -> tuple[set[tuple[int, str, int]], str]:
    import refgov

    src = str(Path(refgov.__file__).resolve().parents[1])  # this refgov, whatever the cwd
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join([src, *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.Popen([sys.executable, "-m", "refgov", *argv], cwd=cwd, env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: set[tuple[int, str, int]] = set()
    deadline = time.monotonic() + 300.0
    while proc.poll() is None and time.monotonic() < deadline:
        seen |= _listening(proc.pid)
        time.sleep(0.05)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    return seen, err


@pytest.mark.parametrize("job", ["campaign", "sweep"])
def test_a_campaign_and_a_sweep_listen_on_the_loopback_only(job: str, tmp_path: Path) -> None:
    if job == "campaign":
        (tmp_path / "c.toml").write_text(
            'count = 60\nseed = 5\nduration_s = 6.0\nplants = ["design", "nonlinear"]\n',
            encoding="utf-8")
        argv = ["campaign", "c.toml", "--out", "out", "--workers", "2", "--no-figures"]
    else:
        (tmp_path / "g.toml").write_text(
            "duration_s = 6.0\nwindow_s = 2.0\n[grid]\nradius = [1.0, 1.8, 2.5]\n"
            "rate = [0.5, 0.9, 1.3, 1.7]\n", encoding="utf-8")
        argv = ["sweep", "--grid", "g.toml", "--out", "out", "--workers", "2", "--no-figures"]
    seen, _ = _sockets_while_running(argv, tmp_path)
    assert (tmp_path / "out" / "summary.json").is_file() and not (tmp_path / "out" / "figures").exists()
    # the scheduler (its comm and its HTTP server) and each worker (comm, nanny, HTTP) were seen
    assert len({port for _, _, port in seen}) >= 4, seen
    assert len({pid for pid, _, _ in seen}) >= 2, seen  # the main process and a worker's
    assert all(ipaddress.ip_address(ip).is_loopback for _, ip, _ in seen), seen


def test_the_scheduler_s_http_server_answers_the_health_check_only() -> None:
    from refgov.jobs.batches import LOOPBACK, connect

    with connect(None, 1, None) as (client, address):
        assert address == "local"
        server = client.cluster.scheduler.http_server
        assert server.address == LOOPBACK
        base = f"http://{LOOPBACK}:{server.port}"
        with urllib.request.urlopen(f"{base}/health", timeout=10) as reply:
            assert reply.status == 200 and reply.read() == b"ok"
        # URL paths of the dashboard (joined to the base: they are not files of any machine)
        for page in ("info/main/workers.html", "info/main/exceptions.html", "eventstream",
                     "status", "metrics"):
            with pytest.raises(urllib.error.HTTPError) as info:
                urllib.request.urlopen(f"{base}/{page}", timeout=10)
            assert info.value.code == 404, page
