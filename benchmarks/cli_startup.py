"""Start-up cost of the command line: ``ovf-pin --help`` against ``import pinocchio, coal``.

Runs each command ``--repeats`` times (default 5) as a fresh subprocess, alternating the two,
and prints the ratio of the median wall times first, then both medians. ``--help`` builds the
whole parser (every subcommand, the planners' names) and should cost about what importing
Pinocchio and Coal costs: no numba, matplotlib, meshcat or Ray.

    python benchmarks/cli_startup.py
    python benchmarks/cli_startup.py --repeats 11
"""

from __future__ import annotations

import argparse
import platform
import shutil
import statistics
import subprocess
import sys
import time

from _common import cpu_model


def wall_time(cmd: list[str]) -> float:
    """Wall time [s] of one run of ``cmd`` (its output discarded; it must exit 0)."""
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each command")
    args = parser.parse_args()
    exe = shutil.which("ovf-pin")
    help_cmd = [exe, "--help"] if exe else [sys.executable, "-m", "ovf_pin.cli", "--help"]
    import_cmd = [sys.executable, "-c", "import pinocchio, coal"]
    wall_time(import_cmd)  # warm the file cache (and compile .pyc) before timing either
    wall_time(help_cmd)
    times: dict[str, list[float]] = {"help": [], "import": []}
    for _ in range(args.repeats):
        times["help"].append(wall_time(help_cmd))
        times["import"].append(wall_time(import_cmd))
    help_s = statistics.median(times["help"])
    import_s = statistics.median(times["import"])
    print(f"ratio {help_s / import_s:.2f}  (ovf-pin --help / import pinocchio, coal; medians)")
    label = "ovf-pin --help" if exe else "python -m ovf_pin.cli --help"
    print(f"  {label}: {help_s:.3f} s")
    print(f"  python -c 'import pinocchio, coal': {import_s:.3f} s")
    print(f"  {args.repeats} runs each; {cpu_model()}, Python {platform.python_version()}")


if __name__ == "__main__":
    main()
