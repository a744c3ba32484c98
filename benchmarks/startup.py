"""Start-up time of the CLI: ``hysfuzz --help`` and ``hysfuzz run example1 --mode sampled --T 1``.

Run: python benchmarks/startup.py [--baseline DIR] [--repeat 5] [--importtime]

Each command runs ``--repeat`` times in a fresh interpreter (``python -m hysfuzz ...``) with this source tree on
``PYTHONPATH``; the median wall time is printed beside the targets of issue #27 (0.4 s and 1 s on an idle machine).
``--baseline DIR`` times the same commands with another source tree first (e.g. an export of an older commit:
``git archive <commit> | tar -x -C /tmp/before``) and prints the ratio after / before. ``--importtime`` prints
the ten slowest imports of each command (``python -X importtime``), the way the heavy imports were found.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from _machine import cpu_model

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "hysfuzz --help": (["--help"], 0.4),
    "hysfuzz run example1 --mode sampled --T 1": (["run", "example1", "--mode", "sampled", "--T", "1"], 1.0),
}


def _env(tree: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(tree)}


def time_command(tree: Path, args: list[str], repeat: int) -> float:
    """Median wall time (s) of ``python -m hysfuzz <args>`` with ``tree`` on PYTHONPATH, over ``repeat`` runs."""
    subprocess.run([sys.executable, "-m", "hysfuzz", *args], env=_env(tree), cwd=tree, capture_output=True,
                   check=True)  # warm-up; cwd: `python -m` puts the working folder first on sys.path
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "hysfuzz", *args], env=_env(tree), cwd=tree, capture_output=True,
                       check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def slowest_imports(tree: Path, args: list[str], n: int = 10) -> list[tuple[float, str]]:
    """The ``n`` largest cumulative import times (s) of ``python -X importtime -m hysfuzz <args>``."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "hysfuzz", *args], env=_env(tree), cwd=tree,
                       capture_output=True, text=True, check=True)
    rows = []
    for line in p.stderr.splitlines():
        if line.startswith("import time:") and "|" in line and "cumulative" not in line:
            _, cum, name = line.split("|")
            rows.append((int(cum) * 1e-6, name.strip()))
    return sorted(rows, reverse=True)[:n]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, default=None, help="another source tree to time first")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--importtime", action="store_true")
    ns = ap.parse_args()
    print(f"{cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, Python "
          f"{sys.version.split()[0]}; median of {ns.repeat} runs")
    for label, (args, target) in COMMANDS.items():
        after = time_command(ROOT, args, ns.repeat)
        line = f"{label}: {after:.3f} s (target {target:g} s)"
        if ns.baseline is not None:
            before = time_command(ns.baseline, args, ns.repeat)
            line = f"{label}: before {before:.3f} s, after {after:.3f} s (after / before {after / before:.2f}; " \
                   f"target {target:g} s)"
        print(line)
        if ns.importtime:
            for cum, name in slowest_imports(ROOT, args):
                print(f"    {cum:6.3f} s  {name}")


if __name__ == "__main__":
    main()
