"""Effectiveness maps: δ, incremental results, resume after SIGKILL, backends agree."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ovf_pin import load_scenario
from ovf_pin.backends import LocalBackend, RayBackend
from ovf_pin.errors import OvfPinError
from ovf_pin.study import read_results, run_map, summarize

COMPARED = ("status", "steps", "total_steps", "gamma", "final_error_m", "x", "y")


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


def _rows(out: Path) -> dict[int, dict[str, str]]:
    return read_results(out / "results.csv")


def _same_results(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for i in a:
        assert {k: a[i][k] for k in COMPARED} == {k: b[i][k] for k in COMPARED}, i


@pytest.fixture(scope="module")
def reference_map(tmp_path_factory, case1):
    """An uninterrupted 6 x 6 OVF map of case 1 in this process (jobs = 1)."""
    out = tmp_path_factory.mktemp("ref")
    grid = case1.grid.with_shape(6)
    summary = run_map(
        case1, "ovf", out, grid=grid, backend=LocalBackend(1), progress=False, plot=False
    )
    return out, summary


def test_summary_counts_delta_by_hand(reference_map):
    """δ = solved / (targets - inside), for real and enlarged obstacles, from the rows."""
    out, summary = reference_map
    rows = _rows(out)
    assert len(rows) == 36 == summary["targets"]
    solved = sum(r["status"] == "success" for r in rows.values())
    inside = sum(r["in_obstacle"] == "1" for r in rows.values())
    inside_big = sum(r["in_safe_zone"] == "1" for r in rows.values())
    assert summary["delta"] == pytest.approx(solved / (36 - inside_big))
    assert summary["delta_real"] == pytest.approx(solved / (36 - inside))
    assert sum(summary["status_counts"].values()) == 36
    # Every target in a safe zone is reported as such by the planner, and none else.
    for r in rows.values():
        assert (r["status"] == "target_in_obstacle") == (r["in_safe_zone"] == "1")
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["delta"] == summary["delta"]
    assert on_disk["machine"]["versions"]["ovf_pin"]
    assert sorted(rows) == list(range(36))


def test_pool_gives_same_statuses(tmp_path, case1, reference_map):
    """Two worker processes give the same result for every target as one in-process run."""
    ref, _ = reference_map
    summary = run_map(
        case1,
        "ovf",
        tmp_path,
        grid=case1.grid.with_shape(6),
        backend=LocalBackend(2),
        progress=False,
        plot=False,
    )
    assert summary["jobs"] == 2
    _same_results(_rows(ref), _rows(tmp_path))


def test_ray_backend_gives_same_statuses(tmp_path, case1, reference_map):
    """A local Ray instance gives the same result for every target as the local backend."""
    pytest.importorskip("ray", reason='Ray is in the "dist" extra: pip install "ovf-pin[dist]"')
    ref, _ = reference_map
    summary = run_map(
        case1,
        "ovf",
        tmp_path,
        grid=case1.grid.with_shape(6),
        backend=RayBackend(jobs=2),
        progress=False,
        plot=False,
    )
    assert summary["backend"] == "ray"
    _same_results(_rows(ref), _rows(tmp_path))


def test_existing_study_needs_resume_and_must_match(tmp_path, case1, reference_map):
    """A study directory is not overwritten; --resume refuses a different study."""
    ref, _ = reference_map
    grid = case1.grid.with_shape(6)
    with pytest.raises(OvfPinError, match="--resume"):
        run_map(case1, "ovf", ref, grid=grid, backend=LocalBackend(1), progress=False)
    with pytest.raises(OvfPinError, match="different study"):
        run_map(
            case1,
            "ovf",
            ref,
            grid=case1.grid.with_shape(5),
            backend=LocalBackend(1),
            resume=True,
            progress=False,
        )
    with pytest.raises(OvfPinError, match="different study"):
        run_map(
            case1,
            "ovf",
            ref,
            grid=grid,
            backend=LocalBackend(1),
            resume=True,
            overrides={"k_step": 100},
            progress=False,
        )
    # Resuming a finished study computes nothing and gives the same summary.
    again = run_map(
        case1,
        "ovf",
        ref,
        grid=grid,
        backend=LocalBackend(1),
        resume=True,
        progress=False,
        plot=False,
    )
    assert again["computed_this_run"] == 0
    assert again["resumed_with"] == 36


def test_read_results_skips_torn_last_line(tmp_path, reference_map):
    """A line cut by a kill is ignored; complete rows are kept."""
    ref, _ = reference_map
    text = (ref / "results.csv").read_text()
    torn = tmp_path / "results.csv"
    torn.write_text(text[: len(text) - 7])
    rows = read_results(torn)
    assert len(rows) == 35
    assert summarize(rows, 36)["finished"] == 35


def test_sigkill_then_resume_equals_uninterrupted(tmp_path, reference_map):
    """Kill a map run with SIGKILL part-way, resume it: same results, nothing recomputed."""
    ref, _ = reference_map
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "ovf_pin.cli",
        "map",
        "case1",
        "--grid",
        "6",
        "--jobs",
        "1",
        "--out",
        str(out),
        "--no-progress",
        "--no-plot",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and len(read_results(results)) >= 8:
            break
        if proc.poll() is not None:
            pytest.fail("the map run ended before it could be killed")
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_results(results)
    assert 8 <= len(before) < 36
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed_with"] == len(before)
    assert summary["computed_this_run"] == 36 - len(before)
    after = _rows(out)
    # Rows finished before the kill are kept as they were (timings included): not recomputed.
    for i, row in before.items():
        assert after[i] == row
    _same_results(_rows(ref), after)


def test_rrt_map_reuses_one_tree(tmp_path, case1):
    """RRT answers every target from one tree, saved once and reused on resume."""
    grid = case1.grid.with_shape(4)
    s1 = run_map(
        case1,
        "rrt",
        tmp_path,
        grid=grid,
        overrides={"vertices": 3000},
        progress=False,
        plot=False,
    )
    assert s1["tree_vertices"] == 3000
    tree = tmp_path / "tree.npz"
    stamp = tree.stat().st_mtime_ns
    rows = _rows(tmp_path)
    # Drop two rows: resume recomputes them from the saved tree, identically.
    text = (tmp_path / "results.csv").read_text().splitlines(keepends=True)
    (tmp_path / "results.csv").write_text("".join(text[:-2]))
    s2 = run_map(
        case1,
        "rrt",
        tmp_path,
        grid=grid,
        overrides={"vertices": 3000},
        resume=True,
        progress=False,
        plot=False,
    )
    assert s2["computed_this_run"] == 2
    assert tree.stat().st_mtime_ns == stamp
    _same_results(rows, _rows(tmp_path))


def test_cli_map_end_to_end(tmp_path):
    """`ovf-pin map` on a 4 x 4 grid writes results, summary and the map PNG."""
    pytest.importorskip("matplotlib", reason='the map PNG needs "ovf-pin[viz]"')
    from ovf_pin.cli import main

    out = tmp_path / "m"
    code = main(["map", "case1", "--grid", "4", "--out", str(out), "--no-progress"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["targets"] == 16
    assert 0.0 < summary["delta"] < 1.0
    png = out / "map.png"
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_map_bad_input(tmp_path, capsys):
    """Bad --grid, --jobs, --backend options give exit code 2 with a message."""
    from ovf_pin.cli import main

    assert main(["map", "case1", "--grid", "0", "--out", str(tmp_path / "a")]) == 2
    assert "--grid" in capsys.readouterr().err
    assert main(["map", "case1", "--jobs", "0", "--out", str(tmp_path / "b")]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["map", "case1", "--address", "auto", "--out", str(tmp_path / "c")]) == 2
    assert "ray backend" in capsys.readouterr().err
