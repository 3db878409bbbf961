"""``ovf-pin compile`` (:mod:`ovf_pin.warmup`): the numba kernels compiled ahead of the first plan.

What counts is what a later process does: after the warm-up, plans of every planner family in
a new process compile nothing (their ``compile_time_s`` stays below
``NOTHING_COMPILED_S``), read from numba's cache.
The full check, from an empty cache, runs under the ``slow`` marker (about 2.5 min); the
default suite checks the command on the cache the suite already uses.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from ovf_pin.warmup import compile_kernels

#: Plans a user runs first, through the command line of a new process.
FIRST_PLANS = [
    ["plan", "--json"],
    ["plan", "--method", "apf", "--json"],
    ["plan", "--method", "rrt", "--vertices", "200", "--seed", "0", "--json"],
    ["plan", "ur5_satellite", "--json"],
    ["plan", "ur5_satellite", "--target-rpy-deg", "180", "0", "-90", "--json"],
    ["plan", "panda_satellite", "--method", "rrt", "--vertices", "50", "--seed", "0", "--json"],
    ["plan", "case3", "--set", "attitude=minimize", "--json"],
]


def _ovf_pin(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ovf_pin.cli", *args],
        capture_output=True, text=True, env=env, timeout=900,
    )  # fmt: skip


def _compile_time(out: str) -> float:
    return float(json.loads(out)["compile_time_s"])


#: Compiling any of the kernels takes a tenth of a second or (much) more; numba may count a
#: fraction of a millisecond of bookkeeping as a compilation event when it loads from its
#: cache.
NOTHING_COMPILED_S = 0.02


def test_warm_up_reports_every_job_and_compiles_nothing_on_a_warm_cache():
    """Run twice in one process: the second run loads everything, compiling 0 s."""
    compile_kernels()
    lines: list[str] = []
    report = compile_kernels(progress=lines.append)
    assert [name for name, _ in report.jobs] == [line.split(":")[0].strip() for line in lines]
    assert len(report.jobs) >= 5
    assert report.compile_s == pytest.approx(0.0, abs=1e-9)
    assert report.total_s > 0.0


def test_a_new_process_after_the_warm_up_plans_without_compiling():
    """`ovf-pin compile`, then the default plan in a new process compiles nothing."""
    env = dict(os.environ)
    warm = _ovf_pin(["compile"], env)
    assert warm.returncode == 0, warm.stderr
    assert "compiled in" in warm.stdout
    done = _ovf_pin(["plan", "--json"], env)
    assert done.returncode == 0, done.stderr
    assert _compile_time(done.stdout) < NOTHING_COMPILED_S


@pytest.mark.slow
def test_from_an_empty_cache_the_warm_up_covers_the_first_plans(tmp_path):
    """From an empty numba cache: `ovf-pin compile` compiles, then no first plan compiles."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    warm = _ovf_pin(["compile"], env)
    assert warm.returncode == 0, warm.stderr
    compiled = float(warm.stdout.split("compiled in")[1].split()[0])
    assert compiled > 1.0  # it did compile: the cache was empty
    for args in FIRST_PLANS:
        done = _ovf_pin(args, env)
        assert done.returncode in (0, 1), (args, done.stderr)
        assert _compile_time(done.stdout) < NOTHING_COMPILED_S, args
