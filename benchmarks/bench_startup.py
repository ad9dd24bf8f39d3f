"""Start-up time of the entry points' ``--help`` (wall clock, median of repeats).

    python benchmarks/bench_startup.py                    # train.py and evaluate.py, 5 runs
    python benchmarks/bench_startup.py --repeats 9 --repo /other/checkout

Each run is a fresh interpreter (``sys.executable <script> --help`` from the checkout's
root), so the figure includes Python's own start; that start alone (``-c pass``) is
reported beside it. The machine's load average is printed with the figures: on a shared
CPU start-up times grow with the load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def wall_times(args: list[str], cwd: Path, repeats: int) -> list[float]:
    """Seconds of ``repeats`` runs of ``sys.executable *args`` in ``cwd`` (output discarded)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=cwd, stdout=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - start)
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=REPO, help="checkout to measure")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scripts", nargs="+", default=["train.py", "evaluate.py"])
    args = parser.parse_args(argv)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rows = [("python -c pass", wall_times(["-c", "pass"], args.repo, args.repeats))]
    for script in args.scripts:
        rows.append((f"{script} --help", wall_times([script, "--help"], args.repo, args.repeats)))
    for name, times in rows:
        print(
            f"{name:22s} median {statistics.median(times):.2f} s "
            f"(min {min(times):.2f}, max {max(times):.2f}, n={len(times)})"
        )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
