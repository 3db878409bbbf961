"""A fast subset of the real-arm benchmark suite (benchmarks/suite) in the default tests.

Three scenes of the seeded suite, one solved by each stage of ``auto`` (OVF, APF, the
goal-biased RRT), planned with no time limit (deterministic) and replayed by the oracle.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("coal")

import replay_oracle as ro

from ovf_pin import load_scenario, make_planner

SUITE = Path(__file__).resolve().parents[1] / "benchmarks" / "suite"
sys.path.insert(0, str(SUITE))

import generate  # noqa: E402

#: Scene index of the seed-0 suite -> the method of auto's portfolio that solves it.
SUBSET = {14: "ovf", 3: "apf", 16: "rrt_ovf"}


@pytest.mark.parametrize(("index", "method"), sorted(SUBSET.items()))
def test_auto_solves_the_subset_and_the_replay_agrees(index, method, tmp_path):
    """auto (no budget) plans each scene with the expected stage; the oracle finds it clean."""
    path = generate.scene(index, 0, tmp_path)
    assert path is not None
    result = make_planner("auto", load_scenario(path), budget=0.0).plan()
    assert result.success, result.message
    assert result.extras["planned_by"] == method
    report = ro.replay(path, result.trajectory, result.target, max_motion=0.005)
    assert report.penetrations == (), report.summary()
    assert report.ee_error <= 2e-3 + 1e-9
    assert report.base_position_error < 1e-5 and report.base_rotation_error < 1e-4
