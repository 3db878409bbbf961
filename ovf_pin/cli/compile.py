"""``ovf-pin compile``: compile the planners' numba kernels now, not at the first plan."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``compile`` subcommand."""
    return sub.add_parser(
        "compile",
        help="compile the numba kernels ahead of the first plan (once, ~2 min)",
        description=(
            "Compile the planners' numba kernels into numba's disk cache by running a short "
            "job of each kind on the bundled scenarios. Later processes load them, so the "
            "first plan starts at once. With a warm cache this only loads them."
        ),
    )


def run(args: argparse.Namespace) -> int:
    """``ovf-pin compile``: compile every kernel, print the time per job (exit 0)."""
    from ovf_pin.warmup import compile_kernels

    print("compiling the numba kernels (loaded from the cache where they are compiled)")
    report = compile_kernels(progress=print)
    print(
        f"compiled in {report.compile_s:.1f} s ({report.total_s:.1f} s with loading); "
        "later runs load them from numba's cache"
    )
    return 0
