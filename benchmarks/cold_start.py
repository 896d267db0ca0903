"""The cold start: a command on a fresh numba cache against the same command warm, and what compiles.

``python benchmarks/cold_start.py`` runs ``refgov simulate paper-c`` and ``refgov simulate paper-c
--plant nonlinear``, each first on an empty ``NUMBA_CACHE_DIR`` (what a new user without ``make``'s
warm-up meets) and then twice on that cache, now warm, one after the other (the ratio is taken
within the run: the machine may be loaded). Each command runs in its own process under numba's
compile events, which give the seconds each compiled function took (exclusive of the functions
it compiled in turn; CPU seconds, less sensitive to the machine's load than wall seconds, beside
the wall ones). The design's own cache is filled first, so only numba's cache is cold.

Prints one table per command: wall seconds fresh, warm (the faster of two) and their ratio
(goal: fresh <= 2x warm), then every function that compiled in the fresh run's process, and how
long after it the background child had cached the governor's step (a fresh run steps in NumPy
while a child compiles it, ``refgov.core.governors._background_compile``); the warm runs wait
for that.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: The commands of the issue's row: the default design plant, and the rigid body.
COMMANDS = {
    "simulate paper-c": ["simulate", "paper-c"],
    "simulate paper-c --plant nonlinear": ["simulate", "paper-c", "--plant", "nonlinear"],
}


def _child(out: str, argv: list[str]) -> int:
    """Run the command line in this process with numba's compile events recorded into ``out``."""
    from numba.core import event

    stack: list[list[Any]] = []  # [name, wall start, cpu start, wall of callees, cpu of callees]
    compiled: list[tuple[str, float, float]] = []

    class Recorder(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            func = ev.data["dispatcher"].py_func
            stack.append([f"{func.__module__}.{func.__qualname__}", time.perf_counter(),
                          time.process_time(), 0.0, 0.0])

        def on_end(self, ev: event.Event) -> None:
            name, wall0, cpu0, inner_wall, inner_cpu = stack.pop()
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
            if stack:
                stack[-1][3] += wall
                stack[-1][4] += cpu
            compiled.append((name, wall - inner_wall, cpu - inner_cpu))

    event.register("numba:compile", Recorder())
    from refgov.__main__ import main

    try:
        return main(argv)
    finally:
        Path(out).write_text(json.dumps(compiled))


def _run(argv: list[str], cache: Path, out: Path, env: dict[str, str]) -> tuple[float, list[Any]]:
    record = out.with_suffix(".json")
    start = time.perf_counter()
    subprocess.run([sys.executable, __file__, "--child", str(record), "--", *argv, "--out",
                    str(out)], env=dict(env, NUMBA_CACHE_DIR=str(cache)), check=True,
                   capture_output=True)
    return time.perf_counter() - start, json.loads(record.read_text())


def _wait_for_step(cache: Path, timeout: float = 600.0) -> float | None:
    """Seconds until the governor's step is in ``cache`` (numba writes a function's index after
    its machine code): a fresh run leaves a child compiling it. 0.0 if it was there already."""
    def cached() -> bool:
        return any(cache.glob("**/_numba_kernels.grouped_step_exact-*.nbi"))

    if cached():
        return 0.0
    start = time.perf_counter()
    while not cached():
        if time.perf_counter() - start > timeout:
            raise RuntimeError(f"the governor's step was not cached {timeout:.0f} s after a fresh run")
        time.sleep(0.1)
    return time.perf_counter() - start


def measure(commands: dict[str, list[str]] | None = None) -> dict[str, dict[str, Any]]:
    """Fresh and warm wall seconds of each command, and what compiled on the fresh run.

    Returns
    -------
    dict
        Per command: ``fresh``, ``warm`` (the faster of two warm runs), ``warm_runs``,
        ``compiled`` (name -> [count, exclusive wall s, exclusive cpu s]) and ``background``
        (seconds after the fresh run until its background child had cached the governor's step;
        0.0 when it was cached already: by the run itself, or by a child that finished first).
        The warm runs start once the step is cached.
    """
    commands = COMMANDS if commands is None else commands
    env = dict(os.environ, MPLBACKEND="Agg")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        # the design cache, so that only numba's is cold below (its own numba cache, thrown away)
        subprocess.run([sys.executable, "-m", "refgov", "design"], check=True, capture_output=True,
                       env=dict(env, NUMBA_CACHE_DIR=str(root / "numba-design")))
        for i, (label, argv) in enumerate(commands.items()):
            cache = root / f"numba-{i}"
            fresh, events = _run(argv, cache, root / f"fresh-{i}", env)
            background = _wait_for_step(cache)
            warm = [_run(argv, cache, root / f"warm-{i}-{k}", env)[0] for k in range(2)]
            table: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0, 0.0])
            for name, wall, cpu in events:
                entry = table[name]
                entry[0] += 1
                entry[1] += wall
                entry[2] += cpu
            results[label] = {"fresh": fresh, "warm": min(warm), "warm_runs": warm,
                              "compiled": dict(table), "background": background}
    return results


def main(argv: list[str] | None = None) -> dict[str, dict[str, Any]]:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--child"]:
        sys.exit(_child(args[1], args[3:]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args(args)
    results = measure()
    for label, r in results.items():
        print(f"\n`refgov {label}`: fresh {r['fresh']:.1f} s, warm {r['warm']:.1f} s "
              f"(runs {', '.join(f'{w:.1f}' for w in r['warm_runs'])}) = "
              f"{r['fresh'] / r['warm']:.2f}x warm (goal <= 2x)")
        print(f"  {'compiled on the fresh run (exclusive of its callees)':58s} {'wall s':>7s} "
              f"{'cpu s':>7s}")
        for name, (count, wall, cpu) in sorted(r["compiled"].items(), key=lambda kv: -kv[1][2]):
            if cpu >= 0.05:
                print(f"  {name + (f' (x{count})' if count > 1 else ''):58s} {wall:7.2f} {cpu:7.2f}")
        if not any(name.endswith("grouped_step_exact") for name in r["compiled"]):
            when = (f"{r['background']:.1f} s after the fresh run ended" if r["background"]
                    else "before the fresh run ended")
            print(f"  the governor's step, compiled in a background child: cached {when}")
        total = sum(v[2] for v in r["compiled"].values())
        print(f"  {'all of them':58s} {sum(v[1] for v in r['compiled'].values()):7.2f} {total:7.2f}")
    return results


if __name__ == "__main__":
    main()
