"""Issue 9, case by case: bad or hostile input gets a clear error, study files survive damage.

Each test is named after the numbered failure of issue 9 it pins (``test_issue9_NN_...``).
Inputs are built here from the bundled case 1 (paper, Section 4.3) by small textual edits.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shlex
import signal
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
def test_issue9_01_urdf_cycle_is_refused_not_a_segfault(tmp_path):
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
def test_issue9_02_json_plan_without_obstacles(tmp_path, capsys):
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
def test_issue9_03_bad_inertials_are_refused_at_load(tmp_path, capsys, case):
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
def test_issue9_04_map_with_every_target_in_obstacles(tmp_path, capsys):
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
def test_issue9_05_damaged_manifest_says_what_to_do(tmp_path, capsys, small_rrt_map, damage):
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


def test_issue9_05_damaged_tree_is_regrown_or_not_needed(tmp_path, capsys, small_rrt_map):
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


def test_issue9_05_study_files_are_written_atomically(tmp_path, monkeypatch, case1):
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


def test_issue9_06_damaged_middle_row_is_reported_and_recomputed(tmp_path, capsys, small_ovf_map):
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
def test_issue9_07_negative_seed(tmp_path, capsys, command):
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
def test_issue9_08_animation_frames_are_bounded(case1):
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


def test_issue9_08_show_with_huge_tf(tmp_path, capsys):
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
def test_issue9_09_huge_grid_refused_before_writing(tmp_path, capsys):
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
def test_issue9_10_scenario_not_utf8(tmp_path, capsys):
    """A Latin-1 scenario file: ScenarioError naming the file and UTF-8, exit 2."""
    path = scenario_file(tmp_path)
    path.write_bytes(path.read_bytes().replace("Γ1".encode(), b"\xc9\xe9"))
    with pytest.raises(ScenarioError, match=r"case\.toml.*UTF-8"):
        load_scenario(path)
    code, _, err = run(capsys, "plan", str(path))
    assert code == 2 and "UTF-8" in err


# ------------------------------------------------------------------ 11. Ctrl-C
def test_issue9_11_ctrl_c_during_a_map(tmp_path):
    """Ctrl-C (SIGINT to the process group) during a 2-worker map prints no traceback.

    It says the data is intact and prints the --resume command, which then finishes the study.
    """
    out = tmp_path / "m"
    # 256 targets: at the lock-step speed the map is still running when its first rows are in.
    argv = ["map", "case1", "--grid", "16", "--jobs", "2", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ovf_pin.cli", *argv, "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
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
    command = next(line.strip() for line in err.splitlines() if "--resume" in line)
    parts = shlex.split(command)
    assert parts[:2] == ["ovf-pin", "map"]
    done = cli(*parts[1:], "--no-progress", "--no-plot", timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(read_results(results)) == 256


# ------------------------------------------------------------------ 12. one writer
def test_issue9_12_second_writer_is_refused(tmp_path, case1, capsys):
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
def test_issue9_13_api_input_checks(case1):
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
def test_issue9_14_obstacle_on_the_satellite_body_is_refused(tmp_path):
    """An obstacle overlapping the satellite body at the start: ScenarioError naming it.

    The satellite is the URDF's 0.433 m square; the links are clear of the obstacle (the arm
    starts at x >= 0.4 m), so only the body check can refuse it.
    """
    extra = '[[obstacles]]\nname = "debris"\ncenter = [-0.2, 0.2]\nwidth = 0.05\nheight = 0.05\n'
    text = CASE1_TEXT.replace("[target]", extra + "\n[target]")
    with pytest.raises(ScenarioError, match=r"obstacles\[3\].*debris.*satellite body"):
        load_scenario(scenario_file(tmp_path, text))


def test_issue9_14_target_inside_the_satellite_body(case1, capsys):
    """A target inside the satellite body: target_in_obstacle, saying "satellite body"."""
    for method in ("ovf", "apf", "rrt"):
        planner = make_planner(method, case1, **({"vertices": 50} if method == "rrt" else {}))
        result = planner.plan(np.array([0.0, 0.1]))
        assert result.status is Status.TARGET_IN_OBSTACLE
        assert "satellite body" in result.message
    code, out, _ = run(capsys, "plan", "--target", "-0.1", "0.1")
    assert code == 1 and "satellite body" in out


# ------------------------------------------------------------------ 15. cosmetics
def test_issue9_15_clearance_printed_with_4_decimals_and_readme_in_sync(capsys):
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


def test_issue9_15_spatial_base_line_has_units(capsys):
    """In 3D the final base is a position [m] and roll/pitch/yaw [rad], labelled so."""
    _, out, _ = run(capsys, "plan", "spatial_demo", "--method", "rrt", "--vertices", "200")
    line = next(x for x in out.splitlines() if "final base" in x)
    assert "(x, y [m], yaw [rad])" not in line
    assert "m (x, y, z)" in line and "roll/pitch/yaw" in line and line.endswith("rad")
    assert len(re.findall(r"-?\d+\.\d{4}", line)) == 6


def test_issue9_15_huge_target_no_overflow_warning(capsys):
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
    from ovf_pin.cli_extra import timing_lines
    from ovf_pin.retime import JointLimits, retime

    sc = load_scenario("case1")
    result = make_planner("ovf", sc).plan()
    free = JointLimits(np.zeros(2), np.zeros(2), sc.robot.joint_names)
    lines = timing_lines(retime(sc.robot, result.trajectory, 20.0, limits=free))
    assert "nan" not in lines[0] and "no time-optimal motion" in lines[0]
