"""Bad or hostile input gets a clear error, study files survive damage, case by case.

Inputs are built here from the bundled case 1 (paper, Section 4.3) by small textual edits.

Sections are named by what they check: collision meshes that would crash
qhull, URDF and SRDF messages, damaged compiled caches (the C++ module, numba's), map
workers (meshes, temporary folders), the Ray backend's address and jobs, and the identity of
a study that ``--resume`` finishes. Their meshes are small STL files written in the test.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shlex
import signal
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from ovf_pin import FreeFloatingRobot, Scenario, State, load_scenario, make_planner
from ovf_pin.backends import LocalBackend
from ovf_pin.cli import main
from ovf_pin.errors import (
    ConfigurationError,
    ModelError,
    PlanningInputError,
    ScenarioError,
)
from ovf_pin.planners import Status
from ovf_pin.study import read_results, run_map
from ovf_pin.trajectory import Trajectory

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf" / "planar_2dof.urdf"
URDF_TEXT = URDF.read_text(encoding="utf-8")
CASE1_TEXT = (ROOT / "scenarios" / "case1.toml").read_text(encoding="utf-8")
LINK2_MASS = '<mass value="1.5"/>'
LINK2_INERTIA = 'iyy="0.045" iyz="0" izz="0.045"'
JOINT2_AXIS = '<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597283903604"'


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """``ovf-pin argv`` in-process: (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def cli(*argv: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """``ovf-pin argv`` in a subprocess (a crash shows as a negative return code)."""
    return subprocess.run(
        [sys.executable, "-m", "ovf_pin.cli", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


def scenario_file(tmp_path: Path, text: str = CASE1_TEXT, urdf: str | None = None) -> Path:
    """A copy of ``text`` (case 1 by default) beside a copy of the URDF (``urdf`` if given)."""
    (tmp_path / "robot.urdf").write_text(URDF_TEXT if urdf is None else urdf, encoding="utf-8")
    path = tmp_path / "case.toml"
    path.write_text(text.replace("../urdf/planar_2dof.urdf", "robot.urdf"), encoding="utf-8")
    return path


def drop_obstacles(text: str) -> str:
    """Case 1 without its [[obstacles]] tables."""
    return re.sub(r"\[\[obstacles\]\].*?(?=\n\[target\])", "", text, flags=re.S)


def with_grid(text: str, x: tuple[float, float], y: tuple[float, float]) -> str:
    text = re.sub(r"^x = \[.*?\]", f"x = [{x[0]}, {x[1]}]", text, flags=re.M)
    return re.sub(r"^y = \[.*?\]", f"y = [{y[0]}, {y[1]}]", text, flags=re.M)


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


# ------------------------------------------------------------------ 1. URDF with a cycle
def test_urdf_cycle_is_refused_not_a_segfault(tmp_path):
    """A joint link2 -> link1 closing a loop: exit 2 naming the joint, not SIGSEGV (exit 139)."""
    loop = (
        '<joint name="loop" type="revolute"><parent link="link2"/><child link="link1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    path = scenario_file(tmp_path, urdf=URDF_TEXT.replace("</robot>", loop + "</robot>"))
    done = cli("plan", str(path))
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "joint 'loop'" in done.stderr and "loop" in done.stderr
    assert "Traceback" not in done.stderr


# ------------------------------------------------------------------ 2. --json, no obstacles
def test_json_plan_without_obstacles(tmp_path, capsys):
    """No obstacles: clearance is infinite; --json prints valid JSON (null) and exits 0."""
    path = scenario_file(tmp_path, drop_obstacles(CASE1_TEXT))
    code, out, err = run(capsys, "plan", str(path), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["success"] is True
    assert doc["min_clearance_m"] is None
    assert doc["attempts"] and all(a["min_clearance_m"] is None for a in doc["attempts"])


# ------------------------------------------------------------------ 3. bad inertials
BAD_INERTIALS = {
    "nan_mass": (LINK2_MASS, '<mass value="nan"/>', "link 'link2'"),
    "word_mass": (LINK2_MASS, '<mass value="heavy"/>', "link 'link2'"),
    "negative_mass": (LINK2_MASS, '<mass value="-1.5"/>', "link 'link2'"),
    "zero_mass": (LINK2_MASS, '<mass value="0"/>', "link 'link2'"),
    "zero_axis": (JOINT2_AXIS, JOINT2_AXIS.replace("0 0 1", "0 0 0"), "joint 'joint2'"),
    "negative_izz": (LINK2_INERTIA, LINK2_INERTIA.replace('izz="0.045"', 'izz="-0.045"'), "link2"),
}


@pytest.mark.parametrize("case", sorted(BAD_INERTIALS))
def test_bad_inertials_are_refused_at_load(tmp_path, capsys, case):
    """NaN, non-numeric, negative or zero masses, a zero axis, a negative Izz: exit 2 at load.

    Before, each loaded (urdfdom printing at most a warning) and the plan succeeded with
    wrong joints, or ended as unreachable or diverged.
    """
    old, new, where = BAD_INERTIALS[case]
    assert URDF_TEXT.count(old) == 1
    path = scenario_file(tmp_path, urdf=URDF_TEXT.replace(old, new))
    with pytest.raises(ModelError, match=re.escape(where)):
        FreeFloatingRobot(tmp_path / "robot.urdf")
    code, out, err = run(capsys, "plan", str(path))
    assert code == 2 and out == ""
    assert where in err and "robot.urdf" in err


# ------------------------------------------------------------------ 4. no free target
def test_map_with_every_target_in_obstacles(tmp_path, capsys):
    """A grid inside Γ1: δ is undefined, said in the summary and on screen; resume works."""
    pytest.importorskip("matplotlib")
    path = scenario_file(tmp_path, with_grid(CASE1_TEXT, (0.89, 0.91), (-0.22, -0.21)))
    out = tmp_path / "m"
    argv = ["map", str(path), "--grid", "2", "--jobs", "1", "--out", str(out), "--no-progress"]
    code, stdout, err = run(capsys, *argv)
    assert code == 0, err
    assert "δ undefined" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["delta"] is None and summary["delta_real"] is None
    assert "no target" in summary["delta_note"]
    assert summary["status_counts"] == {"target_in_obstacle": 4}
    assert (out / "map.png").stat().st_size > 0
    code, stdout, err = run(capsys, *argv, "--resume")
    assert code == 0, err
    assert "δ undefined" in stdout


# ------------------------------------------------------------------ 5. damaged study files
@pytest.fixture(scope="module")
def small_rrt_map(tmp_path_factory, case1):
    """A finished 3 x 3 RRT map of case 1 (300 vertices), with its tree."""
    out = tmp_path_factory.mktemp("rrt")
    summary = run_map(
        case1,
        "rrt",
        out,
        grid=case1.grid.with_shape(3),
        overrides={"vertices": 300},
        progress=False,
        plot=False,
    )
    return out, summary


def _copy_study(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        if f.is_file() and f.name != ".lock":
            (dst / f.name).write_bytes(f.read_bytes())
    return dst


@pytest.mark.parametrize("damage", ["empty", "torn"])
def test_damaged_manifest_says_what_to_do(tmp_path, capsys, small_rrt_map, damage):
    """A torn or empty manifest.json: exit 2 saying it is damaged and how to rebuild it.

    Following that advice (delete it, --resume) finishes the study without recomputing.
    """
    out = _copy_study(small_rrt_map[0], tmp_path / "s")
    text = (out / "manifest.json").read_text()
    (out / "manifest.json").write_text("" if damage == "empty" else text[: len(text) // 2])
    argv = ["map", "case1", "--method", "rrt", "--vertices", "300", "--grid", "3"]
    argv += ["--out", str(out), "--resume", "--no-progress", "--no-plot"]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert "manifest.json is damaged" in err and "delete manifest.json" in err
    assert "Traceback" not in err
    (out / "manifest.json").unlink()
    code, stdout, err = run(capsys, *argv)
    assert code == 0, err
    assert "(0 computed, 9 resumed)" in stdout
    assert json.loads((out / "manifest.json").read_text()) == json.loads(text)


def test_damaged_tree_is_regrown_or_not_needed(tmp_path, capsys, small_rrt_map):
    """A torn tree.npz is not needed when every result is present, else grown again.

    The same seed gives the same tree and results; stderr says so (before: a bare exit 2).
    """
    ref, _ = small_rrt_map
    out = _copy_study(ref, tmp_path / "s")
    data = (out / "tree.npz").read_bytes()
    (out / "tree.npz").write_bytes(data[: len(data) // 3])
    kw = {"grid": load_scenario("case1").grid.with_shape(3), "overrides": {"vertices": 300}}
    kw.update(resume=True, progress=False, plot=False)
    summary = run_map(load_scenario("case1"), "rrt", out, **kw)
    assert summary["computed_this_run"] == 0
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:-3]))  # three targets to recompute
    summary = run_map(load_scenario("case1"), "rrt", out, **kw)
    assert summary["computed_this_run"] == 3
    assert "tree.npz is damaged" in capsys.readouterr().err
    compared = ("status", "steps", "x", "y", "final_error_m")
    new, old = read_results(out / "results.csv"), read_results(ref / "results.csv")
    assert {i: [r[k] for k in compared] for i, r in new.items()} == {
        i: [r[k] for k in compared] for i, r in old.items()
    }


def test_study_files_are_written_atomically(tmp_path, monkeypatch, case1):
    """A writer that dies mid-file leaves the previous summary.json whole (no torn JSON)."""
    import ovf_pin._atomic as atomic

    out = tmp_path / "s"
    kw = {"grid": case1.grid.with_shape(2), "backend": LocalBackend(1)}
    kw.update(progress=False, plot=False)
    run_map(case1, "apf", out, **kw)
    before = (out / "summary.json").read_bytes()

    def dying_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(atomic.os, "replace", dying_replace)
    with pytest.raises(OSError, match="disk gone"):
        run_map(case1, "apf", out, resume=True, **kw)
    assert (out / "summary.json").read_bytes() == before
    assert not [p for p in out.iterdir() if ".tmp" in p.name]


# ------------------------------------------------------------------ 6. damaged middle row
@pytest.fixture(scope="module")
def small_ovf_map(tmp_path_factory, case1):
    """A finished 3 x 3 OVF map of case 1, in this process."""
    out = tmp_path_factory.mktemp("ovf")
    grid = case1.grid.with_shape(3)
    run_map(case1, "ovf", out, grid=grid, backend=LocalBackend(1), progress=False, plot=False)
    return out


def test_damaged_middle_row_is_reported_and_recomputed(tmp_path, capsys, small_ovf_map):
    """A damaged middle row ``5,,,,`` is reported and recomputed on --resume.

    It does not count as done; only target 5 is recomputed, and the rewritten results.csv
    has no damaged row.
    """
    out = _copy_study(small_ovf_map, tmp_path / "s")
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    assert lines[6].startswith("5,")
    lines[6] = "5,,,,\n"
    (out / "results.csv").write_text("".join(lines))
    assert 5 not in read_results(out / "results.csv")
    argv = ["map", "case1", "--grid", "3", "--jobs", "1", "--out", str(out)]
    code, stdout, err = run(capsys, *argv, "--resume", "--no-progress", "--no-plot")
    assert code == 0, err
    assert "1 damaged row(s)" in err and "line 7" in err
    assert "(1 computed, 8 resumed)" in stdout
    text = (out / "results.csv").read_text()
    assert "5,,,," not in text
    assert text.count("\n") == 10  # header + 9 rows
    ref = read_results(small_ovf_map / "results.csv")
    new = read_results(out / "results.csv")
    assert {i: r["status"] for i, r in new.items()} == {i: r["status"] for i, r in ref.items()}


# ------------------------------------------------------------------ 7. negative seed
@pytest.mark.parametrize("command", ["plan", "map"])
def test_negative_seed(tmp_path, capsys, command):
    """--seed -3 (RRT): exit 2 saying the seed must be >= 0, before any work."""
    argv = [command, "case1", "--method", "rrt", "--seed", "-3", "--vertices", "50"]
    if command == "map":
        argv += ["--grid", "2", "--out", str(tmp_path / "m"), "--no-progress"]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert "--seed" in err and "Traceback" not in err
    assert not (tmp_path / "m").exists()
    with pytest.raises(PlanningInputError, match="seed"):
        make_planner("rrt", load_scenario("case1"), seed=-3)


# ------------------------------------------------------------------ 8. frame count
def test_animation_frames_are_bounded(case1):
    """A trajectory retimed to t_f = 1e9 s or 1e300 s gives at most MAX_FRAMES frames.

    The frame rate drops so the frames still span t_f (before: ~3e10 frames, 224 GiB).
    """
    from ovf_pin.viz.meshcat_view import MAX_FRAMES, _frames

    traj = make_planner("ovf", case1).plan().trajectory
    for t_f in (10.0, 1e9, 1e300):
        frames, rate = _frames(traj.time_scaled(t_f), 30)
        assert 2 <= len(frames) <= MAX_FRAMES
        assert frames[0] == 0 and frames[-1] == len(traj) - 1
        assert (len(frames) - 1) / rate == pytest.approx(t_f, rel=1e-9)
    assert _frames(traj.time_scaled(10.0), 30) == (_frames(traj.time_scaled(10.0), 30)[0], 30.0)


def test_show_with_huge_tf(tmp_path, capsys):
    """``show --tf 1e9`` and a file with t_f = 1e300 export small HTML; a bad --tf is exit 2."""
    pytest.importorskip("meshcat")
    big = tmp_path / "big.csv"
    code, _, err = run(capsys, "plan", "--set", "t_f=1e300", "--out", str(big))
    assert code == 0, err
    assert Trajectory.read(big).duration == pytest.approx(1e300, rel=1e-12)
    for extra in (["--method", "ovf", "--tf", "1e9"], ["--traj", str(big)]):
        html = tmp_path / "v.html"
        code, _, err = run(capsys, "show", *extra, "--html", str(html))
        assert code == 0, err
        assert html.stat().st_size < 50_000_000
    for bad in ("inf", "-1", "0"):
        code, _, err = run(capsys, "show", "--tf", bad, "--html", str(tmp_path / "x.html"))
        assert code == 2 and "t_f" in err


# ------------------------------------------------------------------ 9. huge grid
def test_huge_grid_refused_before_writing(tmp_path, capsys):
    """--grid 100000 (1e10 targets) is exit 2 naming the limit, before anything is written.

    So a rerun without --resume works.
    """
    from ovf_pin.study import MAX_TARGETS

    out = tmp_path / "m"
    code, _, err = run(capsys, "map", "case1", "--grid", "100000", "--out", str(out))
    assert code == 2
    assert f"{MAX_TARGETS:,}" in err and "--grid" in err
    assert not out.exists()
    code, _, err = run(capsys, "map", "case1", "--grid", "2", "--out", str(out), "--no-progress")
    assert code == 0, err


# ------------------------------------------------------------------ 10. not UTF-8
def test_scenario_not_utf8(tmp_path, capsys):
    """A Latin-1 scenario file: ScenarioError naming the file and UTF-8, exit 2."""
    path = scenario_file(tmp_path)
    path.write_bytes(path.read_bytes().replace("Γ1".encode(), b"\xc9\xe9"))
    with pytest.raises(ScenarioError, match=r"case\.toml.*UTF-8"):
        load_scenario(path)
    code, _, err = run(capsys, "plan", str(path))
    assert code == 2 and "UTF-8" in err


# ------------------------------------------------------------------ 11. Ctrl-C
def test_ctrl_c_during_a_map(tmp_path):
    """Ctrl-C (SIGINT to the process group) during a 2-worker map prints no traceback.

    It says the data is intact and prints the --resume command, which then finishes the study.
    """
    out = tmp_path / "m"
    temp = tmp_path / "tmp"  # the workers' temporary folders must be gone after Ctrl-C
    temp.mkdir()
    # 256 targets: at the lock-step speed the map is still running when its first rows are in.
    argv = ["map", "case1", "--grid", "16", "--jobs", "2", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ovf_pin.cli", *argv, "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "TMPDIR": str(temp)},
        # A test run started in the background inherits SIGINT ignored, and Python then
        # keeps ignoring it: give the map Ctrl-C's default action, as in a terminal.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and len(read_results(results)) >= 4:
            break
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.fail("the map run ended before it could be interrupted")
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "intact" in err
    assert list(temp.iterdir()) == []
    command = next(line.strip() for line in err.splitlines() if "--resume" in line)
    parts = shlex.split(command)
    assert parts[:2] == ["ovf-pin", "map"]
    done = cli(*parts[1:], "--no-progress", "--no-plot", timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(read_results(results)) == 256


# ------------------------------------------------------------------ 12. one writer
def test_second_writer_is_refused(tmp_path, case1, capsys):
    """While another process holds the study lock, a map into the same folder is refused."""
    out = tmp_path / "m"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, sys, time; f = open(sys.argv[1], 'a+'); "
            "fcntl.flock(f, fcntl.LOCK_EX); f.write('4242'); f.flush(); print('held', flush=True); "
            "time.sleep(60)",
            str(out / ".lock"),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        argv = ["map", "case1", "--grid", "2", "--out", str(out), "--no-progress", "--resume"]
        code, _, err = run(capsys, *argv)
        assert code == 2
        assert "in use by another ovf-pin map run" in err and "4242" in err
        assert not (out / "results.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    # The lock goes with its holder: the same command now runs.
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    with (out / ".lock").open("a+") as fh:  # and is released at the end of the run
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)


# ------------------------------------------------------------------ 13. API input checks
def test_api_input_checks(case1):
    """Bad API input raises ovf_pin errors, not Boost, C++ or numpy ones.

    ee_frame=None, wrong sizes to kinematics/momentum/rk4_step/center_of_mass, malformed
    State arrays and a complex target.
    """
    with pytest.raises(ModelError, match="ee_frame"):
        FreeFloatingRobot(URDF, ee_frame=None)
    robot = case1.robot
    q, v = case1.initial.q, case1.initial.v
    calls = [
        (lambda: robot.kinematics(q[:3]), "configuration q"),
        (lambda: robot.momentum(q, v[:2]), "velocity v"),
        (lambda: robot.momentum(q[:5], v), "configuration q"),
        (lambda: robot.rk4_step(q, v, np.zeros(3), 0.01), "joint torques u"),
        (lambda: robot.rk4_step(q, v, np.zeros(2), -0.01), "dt"),
        (lambda: robot.rk4_step(q, v[:4], np.zeros(2), 0.01), "velocity v"),
        (lambda: robot.center_of_mass(np.zeros(7)), "configuration q"),
        (lambda: robot.forward_dynamics(q, v, [1.0]), "joint torques u"),
        (lambda: State(np.zeros((2, 3)), np.zeros(3)), "state q"),
        (lambda: State(q, [np.nan, 0, 0, 0, 0]), "state v"),
    ]
    for call, needle in calls:
        with pytest.raises(ConfigurationError, match=re.escape(needle)):
            call()
    with pytest.raises(PlanningInputError, match="real numbers"):
        make_planner("ovf", case1).plan(np.array([1.0 + 0.5j, -0.25]))
    # Right sizes still work, bitwise as before for arrays (the checks return them as given).
    assert robot.kinematics(q).q.tolist() == q.tolist()


# ------------------------------------------------------------------ 14. satellite body
def test_obstacle_on_the_satellite_body_is_refused(tmp_path):
    """An obstacle overlapping the satellite body at the start: ScenarioError naming it.

    The satellite is the URDF's 0.433 m square; the links are clear of the obstacle (the arm
    starts at x >= 0.4 m), so only the body check can refuse it.
    """
    extra = '[[obstacles]]\nname = "debris"\ncenter = [-0.2, 0.2]\nwidth = 0.05\nheight = 0.05\n'
    text = CASE1_TEXT.replace("[target]", extra + "\n[target]")
    with pytest.raises(ScenarioError, match=r"obstacles\[3\].*debris.*satellite body"):
        load_scenario(scenario_file(tmp_path, text))


def test_target_inside_the_satellite_body(case1, capsys):
    """A target inside the satellite body: target_in_obstacle, saying "satellite body"."""
    for method in ("ovf", "apf", "rrt"):
        planner = make_planner(method, case1, **({"vertices": 50} if method == "rrt" else {}))
        result = planner.plan(np.array([0.0, 0.1]))
        assert result.status is Status.TARGET_IN_OBSTACLE
        assert "satellite body" in result.message
    code, out, _ = run(capsys, "plan", "--target", "-0.1", "0.1")
    assert code == 1 and "satellite body" in out


# ------------------------------------------------------------------ 15. cosmetics
def test_clearance_printed_with_4_decimals_and_readme_in_sync(capsys):
    """The clearance has 4 decimals; README's sample output is what `ovf-pin plan` prints.

    The planning time line is not compared.
    """
    code, out, _ = run(capsys, "plan")
    assert code == 0
    assert re.search(r"^  clearance    \d\.\d{4} m \(min to enlarged obstacles\)$", out, re.M)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    sample = re.search(r"```\n(OVF on case1: .*?)```", readme, re.S).group(1).splitlines()
    printed = out.splitlines()
    assert len(sample) == len(printed)
    for a, b in zip(sample, printed, strict=True):
        if not a.lstrip().startswith("planning"):
            assert a == b


def test_spatial_base_line_has_units(capsys):
    """In 3D the final base is a position [m] and roll/pitch/yaw [rad], labelled so."""
    _, out, _ = run(capsys, "plan", "spatial_demo", "--method", "rrt", "--vertices", "200")
    line = next(x for x in out.splitlines() if "final base" in x)
    assert "(x, y [m], yaw [rad])" not in line
    assert "m (x, y, z)" in line and "roll/pitch/yaw" in line and line.endswith("rad")
    assert len(re.findall(r"-?\d+\.\d{4}", line)) == 6


def test_huge_target_no_overflow_warning(capsys):
    """A 1e300 target: unreachable with a finite distance in the message, no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code, out, err = run(capsys, "plan", "--target", "1e300", "1e300")
    assert code == 1
    assert "unreachable" in out and "1.414e+300 m" in out
    assert "inf m" not in out and "Warning" not in err
    done = cli("plan", "--target", "1e300", "0")
    assert done.returncode == 1 and "Warning" not in done.stderr


# ------------------------------------------------------------------ the guard
def test_unexpected_error_asks_for_a_report(monkeypatch, capsys):
    """A bug inside ovf-pin: exit 1, one line asking for a report; --debug shows the trace."""
    import ovf_pin.cli as cli_module

    def broken(args):
        raise RuntimeError("boom")

    monkeypatch.setitem(cli_module._COMMANDS, "plan", broken)
    code, _, err = run(capsys, "plan")
    assert code == 1
    assert "internal error: RuntimeError: boom" in err and "report" in err
    assert "Traceback" not in err
    code, _, err = run(capsys, "--debug", "plan")
    assert code == 1 and "Traceback" in err
    monkeypatch.setenv("OVF_PIN_DEBUG", "1")
    code, _, err = run(capsys, "plan")
    assert code == 1 and "Traceback" in err


# ------------------------------------------------------------------ collision meshes
TETRAHEDRON = [
    ((0, 0, 0), (1, 0, 0), (0, 1, 0)),
    ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
]
NAN, INF = float("nan"), float("inf")
BAD_MESHES = {  # name: (triangles, STL kind, scale, what the message says)
    "flat_plate": (
        [((0, 0, 0), (1, 0, 0), (0, 1, 0)), ((1, 0, 0), (1, 1, 0), (0, 1, 0))],
        "binary",
        "0.1 0.1 0.1",
        "plane",
    ),
    "collinear": (
        [((0, 0, 0), (1, 0, 0), (2, 0, 0)), ((0, 0, 0), (3, 0, 0), (2, 0, 0))],
        "binary",
        "0.1 0.1 0.1",
        "line",
    ),
    "nan_binary": (
        [((0, 0, 0), (NAN, 0, 0), (0, 1, 0)), *TETRAHEDRON],
        "binary",
        "0.1 0.1 0.1",
        "not finite",
    ),
    "inf_binary": (
        [((0, 0, 0), (INF, 0, 0), (0, 1, 0)), *TETRAHEDRON],
        "binary",
        "0.1 0.1 0.1",
        "not finite",
    ),
    "nan_ascii": (
        [((0, 0, 0), (NAN, 0, 0), (0, 1, 0)), *TETRAHEDRON],
        "ascii",
        "0.1 0.1 0.1",
        "not finite",
    ),
    "zero_scale": (TETRAHEDRON, "binary", "0 0 0", "zero factor"),
    "nan_scale": (TETRAHEDRON, "binary", "nan 1 1", "scale"),
}


def write_stl(path: Path, triangles, kind: str = "binary") -> None:
    """An STL file of ``triangles`` (each 3 vertices [file units]), binary or ASCII."""
    if kind == "binary":
        data = bytearray(80) + struct.pack("<I", len(triangles))
        for tri in triangles:
            data += struct.pack("<3f", 0.0, 0.0, 0.0)
            for vertex in tri:
                data += struct.pack("<3f", *vertex)
            data += b"\0\0"
        path.write_bytes(bytes(data))
        return
    lines = ["solid part"]
    for tri in triangles:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {v[0]} {v[1]} {v[2]}" for v in tri]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join([*lines, "endsolid part", ""]), encoding="utf-8")


def mesh_scenario(tmp_path: Path, mesh: str = "part.stl", scale: str = "0.1 0.1 0.1") -> Path:
    """Case 1 with collision = "urdf" and the mesh ``mesh`` (relative path) on both links."""
    collision = (
        f'<collision><geometry><mesh filename="{mesh}" scale="{scale}"/></geometry></collision>'
    )
    urdf = re.sub(r'(<link name="link[12]">)', r"\1" + collision, URDF_TEXT)
    text = CASE1_TEXT.replace(
        'ee_frame = "end_effector"', 'ee_frame = "end_effector"\ncollision = "urdf"'
    )
    return scenario_file(tmp_path, text, urdf=urdf)


def test_good_mesh_scenario_loads(tmp_path):
    """The mesh test set-up itself is sound: a tetrahedron mesh loads and gets its hull."""
    write_stl(tmp_path / "part.stl", TETRAHEDRON)
    scenario = load_scenario(mesh_scenario(tmp_path))
    assert scenario.robot.collision_mode.value == "urdf"
    assert len(scenario.checker.geometry_model.geometryObjects) >= 2


@pytest.mark.parametrize("case", sorted(BAD_MESHES))
def test_degenerate_or_non_finite_mesh_is_refused_not_a_crash(tmp_path, case):
    """Flat, collinear, NaN/inf (binary and ASCII STL), zero or NaN scale: exit 2 naming the mesh.

    The message names the mesh file and its link (before: qhull crashed the process, exit
    -11; the NaN scale was reported as 'no link has collision geometry' under 'obstacles').
    """
    triangles, kind, scale, says = BAD_MESHES[case]
    write_stl(tmp_path / "part.stl", triangles, kind)
    path = mesh_scenario(tmp_path, scale=scale)
    done = cli("plan", str(path), timeout=300)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert says in done.stderr and "link1" in done.stderr, done.stderr
    if "scale" not in case:
        assert "part.stl" in done.stderr, done.stderr
    assert "key 'obstacles'" not in done.stderr and "Traceback" not in done.stderr


def test_native_hull_failure_names_the_mesh(monkeypatch, tmp_path):
    """A failure inside qhull that the checks let through still names the mesh and link."""
    import coal

    write_stl(tmp_path / "part.stl", TETRAHEDRON)
    path = mesh_scenario(tmp_path)

    def fail(self, *args):
        raise RuntimeError("QH6154 qhull precision error")

    monkeypatch.setattr(coal.BVHModelOBBRSS, "buildConvexHull", fail, raising=False)
    monkeypatch.setattr(coal.BVHModelBase, "buildConvexHull", fail, raising=False)
    with pytest.raises(ScenarioError, match=r"part\.stl' of link 'link1'.*QH6154"):
        load_scenario(path)


# ------------------------------------------------------------------ URDF and SRDF messages
def test_urdf_symlink_loop_is_refused(tmp_path):
    """A URDF path that is a symlink loop: exit 2 naming the key and file (was: internal error)."""
    os.symlink(tmp_path / "b.urdf", tmp_path / "a.urdf")
    os.symlink(tmp_path / "a.urdf", tmp_path / "b.urdf")
    path = tmp_path / "case.toml"
    path.write_text(CASE1_TEXT.replace("../urdf/planar_2dof.urdf", "a.urdf"), encoding="utf-8")
    done = cli("plan", str(path))
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "robot.urdf" in done.stderr and "a.urdf" in done.stderr and "loop" in done.stderr


LIMIT2 = (
    '<limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="100" velocity="100"/>'
)
BAD_ATTRIBUTES = {
    "no_velocity": (LIMIT2.replace(' velocity="100"', ""), "'velocity'"),
    "no_effort": (LIMIT2.replace(' effort="100"', ""), "'effort'"),
    "spaces": (LIMIT2.replace('"-2.9670597283903604"', '" -2.9 "'), 'lower="-2.9"'),
}


@pytest.mark.parametrize("case", sorted(BAD_ATTRIBUTES))
def test_urdf_limit_messages_name_the_attribute(tmp_path, capsys, case):
    """A <limit> without velocity or effort, or a number with spaces: exit 2 naming both.

    The message names the joint and the attribute (before: urdfdom's text named neither).
    """
    new, says = BAD_ATTRIBUTES[case]
    assert URDF_TEXT.count(LIMIT2) == 1
    path = scenario_file(tmp_path, urdf=URDF_TEXT.replace(LIMIT2, new))
    code, out, err = run(capsys, "plan", str(path))
    assert code == 2 and out == ""
    assert "joint 'joint2'" in err and says in err, err


UR5_SCENARIO = (ROOT / "tests" / "data" / "ur5_satellite.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    "srdf",
    [
        "<robot name='ur5'><disable_collisions link1='base_link' link2='wrist_9' "
        "reason='Never'/></robot>",
        "<robot name='ur5'><disable_collisions link1='base_link' ",
        "<robot name='ur5'><disable_collisions link1='base_link' reason='x'/></robot>",
    ],
    ids=["unknown_link", "corrupt", "missing_link2"],
)
@pytest.mark.parametrize("collision", ["urdf", "capsules"])
def test_bad_srdf_is_refused(tmp_path, capsys, srdf, collision):
    """An SRDF that is not XML, or names a link the robot lacks: exit 2 naming the file.

    The message names the entry too, whatever the collision mode (before: accepted, and
    ignored outside collision = "urdf").
    """
    (tmp_path / "bad.srdf").write_text(srdf, encoding="utf-8")
    text = re.sub(r"(?m)^collision = .*$", "", UR5_SCENARIO)
    extra = f'srdf = "bad.srdf"\ncollision = "{collision}"\n'
    if collision == "capsules":
        extra += "capsule_radius = 0.03\n"
    text = text.replace("[robot]\n", "[robot]\n" + extra, 1)
    path = tmp_path / "ur5.toml"
    path.write_text(text, encoding="utf-8")
    code, _, err = run(capsys, "plan", str(path))
    assert code == 2, err
    assert "bad.srdf" in err, err
    if "unknown" in srdf or "wrist_9" in srdf:
        assert "wrist_9" in err


def test_map_summary_survives_an_ascii_stdout(tmp_path):
    """PYTHONIOENCODING=ascii: a finished map prints δ and Π_Γ escaped and exits 0.

    Before, printing the summary raised UnicodeEncodeError (exit 1) after the work was done.
    """
    env = {**os.environ, "PYTHONIOENCODING": "ascii", "OVF_PIN_NATIVE": "0"}
    done = cli(
        "map", "case1", "--grid", "2", "--jobs", "1", "--no-plot", "--no-progress",
        "--out", str(tmp_path / "m"), env=env,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "\\u03b4 = " in done.stdout


# ------------------------------------------------------------------ compiled caches
def test_invalid_native_setting_is_refused_with_the_valid_values():
    """OVF_PIN_NATIVE=2: exit 2 listing auto|0|1, before any work (was: an internal error)."""
    done = cli("plan", "case1", env={**os.environ, "OVF_PIN_NATIVE": "2"})
    assert done.returncode == 2, done.stderr
    assert "OVF_PIN_NATIVE" in done.stderr and "auto|0|1" in done.stderr


BUILD_SCRIPT = """
import shutil, subprocess, sys
from ovf_pin import _native

def fake_compiler(cmd, **kw):  # "compiles" by copying the good module to the -o path
    shutil.copyfile(sys.argv[1], cmd[cmd.index("-o") + 1])
    return subprocess.CompletedProcess(cmd, 0, "", "")

_native.subprocess.run = fake_compiler
print(_native._build().__file__)
"""


def test_truncated_native_module_is_rebuilt_not_a_bus_error(tmp_path):
    """A cached compiled module cut in half is detected by its sidecar and rebuilt.

    Before, the truncated module was loaded as it was: SIGBUS (exit 135) on every run.
    """
    from ovf_pin import _native

    module = _native.load()
    if module is None:
        pytest.skip("the compiled batch is not available here")
    good = Path(module.__file__).read_bytes()
    env = {**os.environ, "OVF_PIN_CACHE": str(tmp_path / "cache")}

    def build() -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-c", BUILD_SCRIPT, module.__file__],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )

    done = build()  # fills the empty cache
    assert done.returncode == 0, done.stderr[-2000:]
    target = Path(done.stdout.strip().splitlines()[-1])
    target.write_bytes(good[: len(good) // 2])  # truncated on disk (no process maps it)
    done = build()
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])
    assert "compiling" in done.stderr and target.read_bytes() == good


def _raise_in_numba_cache() -> None:
    """Raise UnpicklingError from a frame that looks like numba's cache loader."""
    code = compile(
        "import pickle\nraise pickle.UnpicklingError('pickle data was truncated')",
        "/site-packages/numba/core/caching.py",
        "exec",
    )
    exec(code, {})


def test_damaged_numba_cache_is_named_and_cleared(tmp_path, monkeypatch, capsys):
    """An UnpicklingError from numba's cache: exit 2 naming the cache, damaged entries deleted.

    Before: "internal error: UnpicklingError" on every run, naming neither file nor folder.
    """
    import pickle

    import ovf_pin.cli as cli_module
    from ovf_pin import _jit_cache

    folder = tmp_path / "__pycache__"
    folder.mkdir()
    for stem in ("good", "bad"):
        (folder / f"{stem}.py311.nbi").write_bytes(
            pickle.dumps("0.68") + pickle.dumps((1.0, {"sig": f"{stem}.py311.1.nbc"}))
        )
        (folder / f"{stem}.py311.1.nbc").write_bytes(pickle.dumps(b"x" * 1000))
    whole = (folder / "bad.py311.1.nbc").read_bytes()
    (folder / "bad.py311.1.nbc").write_bytes(whole[:-40])  # truncated
    assert _jit_cache.damaged_entries(folder) == [folder / "bad.py311.nbi"]

    monkeypatch.setattr(_jit_cache, "cache_folders", lambda: [folder])

    def broken(args):
        _raise_in_numba_cache()

    monkeypatch.setitem(cli_module._COMMANDS, "plan", broken)
    code, _, err = run(capsys, "plan")
    assert code == 2, err
    assert "numba" in err and str(folder) in err and "internal error" not in err
    assert sorted(p.name for p in folder.iterdir()) == ["good.py311.1.nbc", "good.py311.nbi"]
    # Undetectable damage (every file a complete pickle): the message names the folder.
    code, _, err = run(capsys, "plan")
    assert code == 2 and f"delete the *.nbi and *.nbc files in {folder}" in err


# ------------------------------------------------------------------ map workers
def test_map_with_relative_mesh_paths(tmp_path, capsys):
    """A URDF with relative mesh paths maps as it plans, with 1 and 2 workers.

    Before, the worker's copy of the URDF sat alone in a temporary folder: meshes not found.
    """
    write_stl(tmp_path / "part.stl", TETRAHEDRON)
    path = mesh_scenario(tmp_path)
    code, _, err = run(capsys, "plan", str(path))
    assert code in (0, 1), err
    for jobs in ("1", "2"):
        out = tmp_path / f"m{jobs}"
        argv = ["map", str(path), "--grid", "2", "--jobs", jobs, "--out", str(out)]
        code, _, err = run(capsys, *argv, "--no-plot", "--no-progress")
        assert code == 0, err
        assert len(read_results(out / "results.csv")) == 4


def test_map_leaves_no_worker_folders(tmp_path, monkeypatch, case1):
    """A map removes its workers' temporary folders, with 1 and 2 workers.

    Before, one ovf_pin_worker_* per worker stayed in the system temporary directory.
    """
    import tempfile

    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    grid = case1.grid.with_shape(2)
    for jobs in (1, 2):
        run_map(
            case1, "ovf", tmp_path / f"m{jobs}", grid=grid, backend=LocalBackend(jobs),
            progress=False, plot=False,
        )  # fmt: skip
        assert list(temp.iterdir()) == []


# ------------------------------------------------------------------ ray backend
def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_ray_address_where_nothing_listens_fails_fast(tmp_path):
    """--backend ray --address HOST:PORT with no cluster there: exit 2 within seconds.

    Before, Ray retried the connection for more than 590 s.
    """
    start = time.monotonic()
    address = f"127.0.0.1:{_free_port()}"
    done = cli(
        "map", "case1", "--grid", "2", "--backend", "ray", "--address", address,
        "--out", str(tmp_path / "m"), "--no-progress", timeout=60,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert time.monotonic() - start < 30
    assert f"no Ray cluster answers at {address}" in done.stderr
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--jobs", "-1"], "--jobs must be at least 1"),
        (["--jobs", "0"], "--jobs must be at least 1"),
        (["--address", "not a host"], "not a Ray cluster address"),
        (["--address", "10.0.0.5:99999"], "port 1-65535"),
    ],
)
def test_ray_bad_jobs_or_address_exit_2(tmp_path, capsys, args, says):
    """Negative or zero --jobs and a malformed --address: exit 2 naming the option."""
    argv = ["map", "case1", "--grid", "2", "--backend", "ray", *args, "--out", str(tmp_path)]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert says in err, err


def test_ray_connection_wait_is_bounded(monkeypatch):
    """The probe of a Ray address waits at most RAY_CONNECT_TIMEOUT_S, then says it timed out."""
    import socket

    from ovf_pin import backends

    asked = []

    def silent(address, timeout=None):  # a host that never answers
        asked.append((address, timeout))
        raise TimeoutError("timed out")

    monkeypatch.setattr(socket, "create_connection", silent)
    with pytest.raises(backends.OvfPinError, match=r"10\.0\.0\.5:6379 \(timed out"):
        backends.make_backend("ray", None, "10.0.0.5:6379")
    assert asked == [(("10.0.0.5", 6379), backends.RAY_CONNECT_TIMEOUT_S)]
    assert backends.RAY_CONNECT_TIMEOUT_S <= 30


# ------------------------------------------------------------------ study identity
def _tiny_map(capsys, scenario: Path | str, out: Path, *extra: str) -> tuple[int, str]:
    argv = ["map", str(scenario), "--grid", "2", "--jobs", "1", "--out", str(out)]
    code, _, err = run(capsys, *argv, "--no-plot", "--no-progress", *extra)
    return code, err


def test_resume_refuses_an_edited_urdf(tmp_path, capsys):
    """Editing the URDF (a mass) between a run and its --resume: refused, naming the URDF.

    Before, the resume was accepted and the rows came from two different arms.
    """
    path = scenario_file(tmp_path)
    out = tmp_path / "m"
    code, err = _tiny_map(capsys, path, out)
    assert code == 0, err
    rows = (out / "results.csv").read_text().splitlines()
    (out / "results.csv").write_text("\n".join(rows[:3]) + "\n")  # as if killed after 2 rows
    (tmp_path / "robot.urdf").write_text(URDF_TEXT.replace(LINK2_MASS, '<mass value="2.5"/>'))
    code, err = _tiny_map(capsys, path, out, "--resume")
    assert code == 2, err
    assert "URDF" in err and "changed" in err


def test_resume_refuses_edited_mesh_files(tmp_path, capsys):
    """Changing a mesh file's bytes between a run and its --resume is refused by name."""
    write_stl(tmp_path / "part.stl", TETRAHEDRON)
    path = mesh_scenario(tmp_path)
    out = tmp_path / "m"
    code, err = _tiny_map(capsys, path, out)
    assert code == 0, err
    bigger = [tuple(tuple(2 * c for c in v) for v in tri) for tri in TETRAHEDRON]
    write_stl(tmp_path / "part.stl", bigger)
    code, err = _tiny_map(capsys, path, out, "--resume")
    assert code == 2, err
    assert "mesh files" in err


def test_rows_of_another_study_are_never_adopted(tmp_path, capsys):
    """With the manifest deleted, case 3 --resume on a case-1 folder is refused.

    Every row carries its study's id (before: case 1's rows were summarised as case 3).
    """
    out = tmp_path / "m"
    code, err = _tiny_map(capsys, "case1", out)
    assert code == 0, err
    header = (out / "results.csv").read_text().splitlines()[0]
    assert header.split(",")[-1] == "study"
    (out / "manifest.json").unlink()
    code, err = _tiny_map(capsys, "case3", out, "--resume")
    assert code == 2, err
    assert "another study" in err
    assert not (out / "manifest.json").exists() or "case3" not in (out / "summary.json").read_text()
    # The same study with its manifest deleted still resumes (the rows carry its id).
    code, err = _tiny_map(capsys, "case1", out, "--resume")
    assert code == 0, err


NUMBA_MODULE = """
from numba import njit

@njit(cache=True)
def plus_one(x):
    return x + 1.0
"""

NUMBA_CALL = """
import sys
sys.path.insert(0, sys.argv[1])
from ovf_pin import _jit_cache
import kernel
try:
    kernel.plus_one(1.0)
except Exception as exc:
    print("cache error" if _jit_cache._from_numba_cache(exc) else f"other: {exc!r}")
else:
    print("ok")
"""


def test_real_numba_cache_damage_is_recognised(tmp_path):
    """A truncated cache file of a real numba function: recognised as a cache error.

    The entry is found damaged too: the detection follows numba's own loader.
    """
    from ovf_pin import _jit_cache

    (tmp_path / "kernel.py").write_text(NUMBA_MODULE, encoding="utf-8")

    def call() -> str:
        done = subprocess.run(
            [sys.executable, "-c", NUMBA_CALL, str(tmp_path)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.strip()

    assert call() == "ok"  # compiles and writes the cache
    folder = tmp_path / "__pycache__"
    assert _jit_cache.damaged_entries(folder) == []
    data = next(folder.glob("*.nbc"))
    data.write_bytes(data.read_bytes()[:100])
    assert call() == "cache error"
    assert [p.name for p in _jit_cache.damaged_entries(folder)] == [
        p.name for p in folder.glob("*.nbi")
    ]


# ------------------------------------------------------------------ weak inputs, exit 2
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["verify", "--seed", "-1", "--samples", "1", "--no-progress"], "seed"),
        (["verify", "--sigma", "1e300", "--no-progress"], "sigma"),
        (["plan", "--verify", "--samples", "1000000000000", "--no-progress"], "samples"),
        (["plan", "--method", "rrt", "--set", "max_bisections=1000000000000"], "max_bisections"),
        (["plan", "--set", "gamma=" + "[" * 5000 + "]" * 5000], "nests"),
        (["plan", "--set", "g_A1=-10"], "g_A1"),
        (["plan", "--set", "d_v=-1"], "d_v"),
        (["plan", "--set", "g_R2=-1e3"], "g_R2"),
        (["figures", "--vertices", "0"], "--vertices"),
    ],
)
def test_weak_inputs_exit_2_naming_what_to_fix(capsys, tmp_path, argv, needle):
    """Each bad value exits 2 with a message naming the option (no traceback, no planning)."""
    if argv[0] == "figures":
        argv = [*argv, "--out", str(tmp_path / "f")]
    code, _, err = run(capsys, *argv)
    assert code == 2, err
    assert needle in err and "internal error" not in err


def test_deeply_nested_scenario_toml_is_a_scenario_error(tmp_path):
    """5 000 nested TOML arrays in a scenario are a ScenarioError, not a RecursionError."""
    path = tmp_path / "deep.toml"
    path.write_text(CASE1_TEXT + "\nx = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="nest too deeply"):
        load_scenario(path)


def test_robot_and_point_inputs_refused_by_name():
    """FreeFloatingRobot(None), a boolean target, LinkPoint(s=7), capsules without radius."""
    from ovf_pin.model import LinkPoint

    with pytest.raises(ModelError, match="urdf_path"):
        FreeFloatingRobot(None)
    with pytest.raises(PlanningInputError, match="true/false"):
        make_planner("ovf", load_scenario("case1")).plan([True, False])
    with pytest.raises(ConfigurationError, match=r"outside \[0, 1\]"):
        LinkPoint(0, 7.0)
    assert LinkPoint(1, 1.0).s == 1.0
    with pytest.raises(ModelError, match="capsule_radius"):
        FreeFloatingRobot(URDF, collision="capsules")
    text = CASE1_TEXT.replace(
        'ee_frame = "end_effector"', 'ee_frame = "end_effector"\ncollision = "capsules"'
    )
    with pytest.raises(ScenarioError, match="capsule_radius"):
        _scenario_from(text)


def _scenario_from(text: str):
    from ovf_pin.scenario import _scenario_from_text

    return _scenario_from_text(text, ROOT / "scenarios" / "variant.toml")


def test_messages_show_plain_numbers():
    """A numpy number in a message reads -1.0, not np.float64(-1.0)."""
    from ovf_pin._validation import as_nonnegative

    with pytest.raises(ConfigurationError) as info:
        as_nonnegative(np.float64(-1.0), "safe_zone")
    assert "got -1.0" in str(info.value) and "np." not in str(info.value)


def test_starts_no_plan_can_leave_are_refused_at_load(tmp_path):
    """A joint exactly at its limit, lower = upper, 1e300 m coordinates, non-zero momentum.

    Each is a ScenarioError naming the joint or key, instead of a plan that stops at step 0
    or an "initial state is in collision".
    """
    sc = load_scenario("case1")
    robot = sc.robot
    lo = robot.lower_limits
    with pytest.raises(ScenarioError, match=r"joint1 .* exactly at its lower limit"):
        _scenario_from(
            CASE1_TEXT.replace("joints = [0.982, -2.608]", f"joints = [{float(lo[0])!r}, -2.608]")
        )
    with pytest.raises(ScenarioError, match="beyond 1e\\+06 m") as info:
        _scenario_from(
            CASE1_TEXT.replace("base_pose = [0.0, 0.0, 0.0]", "base_pose = [1e300, 0.0, 0.0]")
        )
    assert "collision" not in str(info.value)
    with pytest.raises(ScenarioError, match="zero momentum"):
        Scenario(
            robot=robot,
            initial=robot.state([0.0, 0.0, 0.0], [0.982, -2.608], base_velocity_world=[0.1, 0, 0]),
            obstacles=sc.obstacles,
        )
    moving = robot.state([0.0, 0.0, 0.0], [0.982, -2.608], joint_rates=[0.1, 0.0])
    assert Scenario(robot=robot, initial=moving, obstacles=sc.obstacles).initial is moving
    urdf = tmp_path / "stuck.urdf"
    urdf.write_text(
        URDF_TEXT.replace(
            '<limit lower="-2.9670597283903604" upper="2.9670597283903604"',
            '<limit lower="-2.608" upper="-2.608"',
        ),
        encoding="utf-8",
    )
    stuck = FreeFloatingRobot(urdf)
    with pytest.raises(ScenarioError, match="joint2 has lower limit = upper limit"):
        Scenario(robot=stuck, initial=stuck.state([0.0, 0.0, 0.0], [0.982, -2.608]))


def test_timing_line_without_limits_says_so():
    """No limits: the timing line says there is no time-optimal motion, not "nan s"."""
    from ovf_pin.cli.retiming import timing_lines
    from ovf_pin.retime import JointLimits, retime

    sc = load_scenario("case1")
    result = make_planner("ovf", sc).plan()
    free = JointLimits(np.zeros(2), np.zeros(2), sc.robot.joint_names)
    lines = timing_lines(retime(sc.robot, result.trajectory, 20.0, limits=free))
    assert "nan" not in lines[0] and "no time-optimal motion" in lines[0]
