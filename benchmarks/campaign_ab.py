"""Campaign throughput, one source tree against another, in one run: flights/s and their ratio.

Each campaign runs in its own process (``PYTHONPATH=<tree>/src``), the two trees alternating
case by case and round by round, so that both see the same load on a shared machine: the
ratios within the run are the numbers to read. The cases (the default campaign file's
random cases, 20 s governed flights, ``implementation = "compiled"``):

- 1,000 design-plant flights on 2 workers, and on 1 (the 1 -> 2 worker scaling);
- 300 nonlinear-plant flights on 2 workers.

Flights/s is the campaign summary's (flights over the time from the first task submitted to
the last row journaled). The load average (``os.getloadavg``) is printed beside each row.

    python benchmarks/campaign_ab.py --old OLD_TREE [--rounds 2] [--quick] [--only design]

``--old`` is a checkout of the code to compare against (e.g. ``git worktree add OLD_TREE
main``, any folder outside this one); the new tree is this one.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

NEW = Path(__file__).resolve().parents[1]

#: (label, plant, flights, workers)
CASES = (("design, 2 workers", "design", 1000, 2), ("design, 1 worker", "design", 1000, 1),
         ("nonlinear, 2 workers", "nonlinear", 300, 2))

_CHILD = """
import json, os, sys, tempfile
for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(name, "1")

def main():
    from refgov.jobs.campaign import CampaignSpec, run_campaign
    plant, count, workers = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    spec = CampaignSpec.from_mapping({"count": count, "seed": 2026, "duration_s": 20.0,
                                      "plants": [plant], "implementation": "compiled"})
    with tempfile.TemporaryDirectory() as out:
        s = run_campaign(spec, out, workers=workers, progress=False, figures=False).summary
    assert s["completed_flights"] == count and not s["failed_flights"], s["errors"]
    print(json.dumps({"flights_per_second": count / s["flight_seconds"],
                      "load": os.getloadavg()[0]}))

if __name__ == "__main__":
    main()
"""


def _run(tree: Path, plant: str, count: int, workers: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-c", _CHILD, plant, str(count), str(workers)],
                         env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, required=True, help="the source tree to compare against")
    parser.add_argument("--rounds", type=int, default=2, help="times each case runs on each tree")
    parser.add_argument("--quick", action="store_true", help="a tenth of the flights")
    parser.add_argument("--only", choices=["design", "nonlinear"], help="only that plant's cases")
    args = parser.parse_args(argv)
    cases = [c for c in CASES if args.only is None or c[1] == args.only]
    trees = {"old": args.old.resolve(), "new": NEW}
    scale = 0.1 if args.quick else 1.0
    results: dict[tuple[str, str], list[float]] = {}
    for r in range(args.rounds):
        for label, plant, count, workers in cases:
            n = max(20, int(count * scale))
            for name in (("old", "new") if r % 2 == 0 else ("new", "old")):
                got = _run(trees[name], plant, n, workers)
                results.setdefault((label, name), []).append(got["flights_per_second"])
                print(f"round {r + 1}  {label:22s} {n:5d} flights  {name}: "
                      f"{got['flights_per_second']:6.1f} flights/s  (load {got['load']:.1f})", flush=True)
    print("\ncase                     old flights/s   new flights/s   new/old (median of rounds)")
    for label, *_ in cases:
        old, new = statistics.median(results[(label, "old")]), statistics.median(results[(label, "new")])
        print(f"{label:22s}   {old:13.1f}   {new:13.1f}   {new / old:6.2f}x")
    for name in ("old", "new") if args.only != "nonlinear" else ():
        two = statistics.median(results[("design, 2 workers", name)])
        one = statistics.median(results[("design, 1 worker", name)])
        print(f"1 -> 2 worker scaling ({name}): {two / one:.2f}x")


if __name__ == "__main__":
    main()
