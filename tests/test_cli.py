"""Tests of the ``ovf-pin`` command line (:func:`ovf_pin.cli.main`), run in-process.

Exit statuses (module docstring of :mod:`ovf_pin.cli`): 0 success, 1 planning failure, 2 invalid
input. Expected numbers come from the paper (target P_T = [1, -0.25] m, ε = 0.002 m, final
state θ = (0.133, -1.85) rad, ψ_s = 0.268 rad, Section 4.3) and from a closed-form planar
forward kinematics written here.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ovf_pin.cli import main
from ovf_pin.scenario import load_scenario
from ovf_pin.trajectory import Trajectory

REPO = Path(__file__).resolve().parents[1]

EPSILON = 0.002  # ε [m], Section 4.3
TARGET = [1.0, -0.25]  # P_T [m], Section 4.3
KEYS = {
    "status",
    "success",
    "method",
    "target",
    "final_ee",
    "final_joints",
    "final_base",
    "gamma",
    "steps",
    "planning_time_s",
    "min_clearance_m",
}


def planar_fk(theta, base) -> np.ndarray:
    """End-effector position: satellite at (x, y, yaw), mount [0.4, 0] m, links 0.6 m."""
    x, y, yaw = base
    px, py, angle = 0.4, 0.0, 0.0
    for th in theta:
        angle += th
        px += 0.6 * math.cos(angle)
        py += 0.6 * math.sin(angle)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * px - s * py, y + s * px + c * py])


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``ovf-pin argv`` in-process; return (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    """Run ``ovf-pin plan --json argv``; check stdout is exactly one JSON object."""
    code, out, err = run(capsys, "plan", "--json", *argv)
    assert "Traceback" not in err
    doc = json.loads(out)  # the whole of stdout is one object
    assert isinstance(doc, dict)
    return code, doc


@pytest.fixture(scope="module")
def case1_json() -> tuple[int, dict]:
    """``plan --json`` on case 1, run once for the module (stdout captured by hand)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["plan", "case1", "--json"])
    return code, json.loads(buf.getvalue())


# ---------------------------------------------------------------------------- success
def test_plan_json_case1(case1_json):
    """``plan --json`` on case 1: one object with the documented keys, success, exit 0."""
    code, doc = case1_json
    assert code == 0
    assert KEYS <= set(doc)
    assert doc["status"] == "success"
    assert doc["success"] is True
    assert doc["method"] == "ovf"
    assert doc["target"] == TARGET
    assert len(doc["final_ee"]) == 2
    assert len(doc["final_joints"]) == 2
    assert len(doc["final_base"]) == 3
    assert all(isinstance(x, float) for x in doc["final_base"])
    assert np.linalg.norm(np.array(doc["final_ee"]) - TARGET) < EPSILON
    assert isinstance(doc["steps"], int) and doc["steps"] > 0
    assert doc["planning_time_s"] >= 0.0
    assert doc["min_clearance_m"] > 0.0  # collision-free against the enlarged obstacles
    assert len(doc["gamma"]) == 3 and set(doc["gamma"]) <= {-1, 1}


def test_plan_json_consistent_with_own_kinematics(case1_json):
    """final_ee equals the closed-form FK of final_joints on the satellite at final_base."""
    _, doc = case1_json
    ee = planar_fk(doc["final_joints"], doc["final_base"])
    np.testing.assert_allclose(doc["final_ee"], ee, rtol=0, atol=1e-9)


def test_plan_json_matches_paper_final_state(case1_json):
    """Final θ and ψ_s are the paper's OVF result, θ=(0.133,-1.85) rad, ψ_s=0.268 rad, ±0.01."""
    _, doc = case1_json
    np.testing.assert_allclose(doc["final_joints"], [0.133, -1.85], rtol=0, atol=0.01)
    assert doc["final_base"][2] == pytest.approx(0.268, abs=0.01)


def test_plan_json_deterministic(capsys):
    """Two runs give byte-identical JSON once planning_time_s is removed."""
    dumps = []
    for _ in range(2):
        code, doc = run_json(capsys)
        assert code == 0
        del doc["planning_time_s"]
        dumps.append(json.dumps(doc, sort_keys=True))
    assert dumps[0] == dumps[1]


def test_plan_human_summary(capsys):
    """Without --json the summary names the method, scenario, status and target."""
    code, out, err = run(capsys, "plan", "case1")
    assert code == 0
    assert err == ""
    assert "OVF on case1: success" in out
    assert "[1.0000, -0.2500]" in out


def test_forced_gamma(capsys):
    """``--set 'gamma=[-1,1,1]'`` makes OVF use that γ set (the JSON gamma equals it)."""
    code, doc = run_json(capsys, "--set", "gamma=[-1,1,1]")
    assert code == 0, doc["message"]
    assert doc["gamma"] == [-1, 1, 1]
    assert [a["label"] for a in doc["attempts"]] == [[-1, 1, 1]]  # only that set was tried


# ---------------------------------------------------------------------------- output files
def _csv_rows(path: Path) -> np.ndarray:
    """The numbers of a trajectory CSV: its ``#`` lines and header row skipped."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    return np.loadtxt(lines[1:], delimiter=",", ndmin=2)


def test_out_csv_retimed(capsys, tmp_path):
    """``--out x.csv --tf 20`` writes a CSV whose last time is 20 s and reports the file."""
    path = tmp_path / "x.csv"
    code, doc = run_json(capsys, "--out", str(path), "--tf", "20")
    assert code == 0
    assert Path(doc["trajectory_file"]) == path
    data = _csv_rows(path)
    assert data[0, 0] == 0.0
    assert data[-1, 0] == pytest.approx(20.0, abs=1e-12)
    # The rest-to-rest retiming within the URDF limits: TOPP-RA's grid holds every
    # planned state plus refinements; the base is re-propagated along the joint path, so the
    # end effector agrees with the planner's to the resolution of its 1 ms states.
    assert len(data) >= doc["steps"] + 1
    assert doc["timing"]["status"] == "ok" and doc["timing"]["rest_to_rest"]
    np.testing.assert_allclose(data[[0, -1], -2:], 0.0, atol=0)  # joint rates at both ends
    np.testing.assert_allclose(data[-1, 6:8], doc["final_ee"], rtol=0, atol=1e-5)


def test_out_csv_other_tf(capsys, tmp_path):
    """``--tf 7.5`` retimes the written trajectory to end at 7.5 s."""
    path = tmp_path / "y.csv"
    code, _ = run_json(capsys, "--out", str(path), "--tf", "7.5")
    assert code == 0
    assert _csv_rows(path)[-1, 0] == pytest.approx(7.5, abs=1e-12)


def test_out_npz_readable(capsys, tmp_path):
    """``--out x.npz`` writes a file Trajectory.from_npz reads, of case 1's robot, t_f = 20 s."""
    path = tmp_path / "x.npz"
    code, doc = run_json(capsys, "--out", str(path))
    assert code == 0
    traj = Trajectory.from_npz(path)
    traj.check_robot(load_scenario("case1").robot)
    assert traj.duration == pytest.approx(20.0, abs=1e-12)  # the paper's default t_f
    np.testing.assert_allclose(traj.ee[-1], doc["final_ee"], rtol=0, atol=1e-5)  # re-propagated
    np.testing.assert_allclose(traj.base_pose[-1], doc["final_base"], rtol=0, atol=1e-5)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--target", "nan", "0"], "finite"),
        (["--target", "1", "2", "3"], "length"),
        (["--target", "1"], "length"),
        (["--set", "nosuch=1"], "valid"),
        (["--set", "k_step"], "KEY=VALUE"),
        (["--set", "k_step=abc"], "k_step"),
        (["--set", "gamma=[1,1]"], "gamma"),
        (["--tf", "0"], "t_f"),
        (["--tf", "nan"], "t_f"),
        (["--out", "plan.txt"], ".csv"),
    ],
    ids=[
        "nan_target",
        "target3",
        "target1",
        "unknown_option",
        "set_no_value",
        "set_bad_type",
        "gamma_length",
        "tf_zero",
        "tf_nan",
        "out_suffix",
    ],
)
def test_bad_input_exit_2(capsys, tmp_path, monkeypatch, argv, needle):
    """Invalid input exits with code 2 and a one-line message on stderr, no traceback."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "plan", *argv)
    assert code == 2
    assert err.startswith("ovf-pin: error:")
    assert needle in err
    assert "Traceback" not in err
    assert out == ""


def test_unknown_option_lists_valid_options(capsys):
    """``--set nosuch=1`` names the bad key and lists the valid options."""
    code, _, err = run(capsys, "plan", "--set", "nosuch=1")
    assert code == 2
    assert "nosuch" in err
    for option in ("k_step", "g_A1", "gamma", "epsilon"):
        assert option in err


def test_missing_scenario_exit_2(capsys, tmp_path):
    """A missing scenario file exits with 2 and names the file and the bundled scenarios."""
    missing = tmp_path / "nowhere.toml"
    code, out, err = run(capsys, "plan", str(missing))
    assert code == 2
    assert "nowhere.toml" in err
    assert "case1" in err
    assert out == ""


def test_broken_scenario_exit_2(capsys, tmp_path):
    """A scenario file with an error exits with 2 and names the offending key."""
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\ncolour = 1\n', encoding="utf-8")
    code, _, err = run(capsys, "plan", str(bad))
    assert code == 2
    assert "bad.toml" in err and "colour" in err


def test_argparse_errors_exit_2(capsys):
    """A non-numeric target or an unknown method is an argparse usage error (exit 2)."""
    for argv in (["plan", "--target", "one", "0"], ["plan", "--method", "nope"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        assert "usage" in capsys.readouterr().err


def test_unwritable_out_exit_2(capsys, tmp_path):
    """``--out`` in a missing directory exits with 2 and a message, not a traceback."""
    path = tmp_path / "no_such_dir" / "x.csv"
    try:
        code, _, err = run(capsys, "plan", "--out", str(path))
    except Exception as exc:  # the point of the test is which exception escapes
        pytest.fail(f"main raised {type(exc).__name__}: {exc}")
    assert code == 2
    assert "no_such_dir" in err
    assert not path.parent.exists()
    blocker = tmp_path / "taken.csv"
    blocker.mkdir()  # a directory where the file should go
    code, _, err = run(capsys, "plan", "--out", str(blocker))
    assert code == 2
    assert "taken.csv" in err


@pytest.mark.parametrize("gamma", ["[1.5,1,1]", "[true,-1,1]"])
def test_non_integer_gamma_rejected(capsys, gamma):
    """γ entries must be the integers ±1: 1.5 or true are invalid input (exit 2)."""
    code, out, err = run(capsys, "plan", "--json", "--set", f"gamma={gamma}", "--set", "k_step=1")
    assert code == 2, f"accepted gamma={gamma}: {out[:200]}"
    assert "gamma" in err


# ---------------------------------------------------------------------------- failures
def test_target_in_obstacle(capsys):
    """A target at the centre of Γ1 exits with 1 and status target_in_obstacle, no trajectory."""
    code, doc = run_json(capsys, "--target", "0.9", "-0.215")
    assert code == 1
    assert doc["status"] == "target_in_obstacle"
    assert doc["success"] is False
    assert doc["steps"] == 0
    assert doc["final_ee"] is None
    assert doc["target"] == [0.9, -0.215]


def test_target_in_safe_zone(capsys):
    """A target outside Γ1 but within its safe zone (0.02 m per face) is target_in_obstacle."""
    # Γ1 spans x in [0.87, 0.93]; the enlarged box spans [0.85, 0.95].
    code, doc = run_json(capsys, "--target", "0.94", "-0.215")
    assert code == 1
    assert doc["status"] == "target_in_obstacle"
    code, doc = run_json(capsys, "--target", "0.96", "-0.215", "--set", "k_step=1")
    assert doc["status"] == "max_steps"  # outside: planning starts (and stops after 1 step)


def test_unreachable_target(capsys):
    """Target [3, 0] m (beyond the 1.6 m the arm spans from the satellite) fails fast, exit 1."""
    code, doc = run_json(capsys, "--target", "3", "0")
    assert code == 1
    assert doc["status"] == "unreachable"
    assert doc["success"] is False
    assert doc["steps"] == 0
    assert doc["planning_time_s"] < 0.5


def test_unreachable_human_output(capsys):
    """A failure without --json prints the status and reason on stdout, exit 1."""
    code, out, err = run(capsys, "plan", "--target", "3", "0")
    assert code == 1
    assert "unreachable" in out
    assert "Traceback" not in err
    assert "nothing was integrated" in out and "error 0.00e+00" not in out


# ---------------------------------------------------------------------------- console script
def test_console_script_help():
    """The installed ``ovf-pin --help`` runs and documents the plan command."""
    exe = Path(sys.executable).parent / "ovf-pin"
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "ovf_pin.cli"]
    proc = subprocess.run([*cmd, "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "plan" in proc.stdout
    assert "usage: ovf-pin" in proc.stdout
    proc = subprocess.run([*cmd, "plan", "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    for flag in ("--target", "--json", "--out", "--tf", "--set", "--method"):
        assert flag in proc.stdout


# ---------------------------------------------------------------------- what --json describes
@pytest.mark.parametrize(
    "argv",
    [
        ("case1",),
        ("case1", "--method", "apf", "--target", "0.9", "0.3"),
        ("case1", "--method", "rrt", "--vertices", "20000", "--seed", "0"),
        ("spatial_demo",),
    ],
    ids=["ovf", "apf", "rrt", "ovf-3d"],
)
def test_json_figures_are_those_of_the_written_file(capsys, tmp_path, argv):
    """Final ee, error, joints, base and clearance in --json are recomputed from the file.

    The planner's own path's figures are beside them under ``planner_path``. The recomputation
    reads the CSV back and uses the scenario's forward kinematics and collision checker.
    """
    out_file = tmp_path / "plan.csv"
    code, out, _ = run(capsys, "plan", *argv, "--json", "--out", str(out_file))
    doc = json.loads(out)
    assert code == 0 and doc["success"], doc["message"]
    assert doc["trajectory_file"] == str(out_file)
    scenario = load_scenario(argv[0])
    traj = Trajectory.read(out_file)
    ee = scenario.robot.ee_position(traj.q[-1])
    target = np.array(doc["target"])
    np.testing.assert_allclose(doc["final_ee"], ee, atol=1e-12)
    assert doc["final_error_m"] == pytest.approx(np.linalg.norm(ee - target), abs=1e-12)
    np.testing.assert_allclose(doc["final_joints"], traj.joints[-1], atol=1e-12)
    np.testing.assert_allclose(doc["final_base"], traj.base_pose[-1], atol=1e-12)
    clearance = min(scenario.checker.min_clearance(q) for q in traj.q)
    assert doc["min_clearance_m"] == pytest.approx(clearance, abs=1e-9)
    assert doc["trajectory_rows"] == len(traj)
    assert doc["trajectory_duration_s"] == pytest.approx(traj.duration)
    assert set(doc["planner_path"]) == {
        "final_ee",
        "final_error_m",
        "final_joints",
        "final_base",
        "min_clearance_m",
        "attitude_final_deg",
        "attitude_max_deg",
    }


def test_a_failure_prints_no_gamma_none(capsys):
    """An OVF failure says how many γ sets were tried; APF prints no γ line at all."""
    code, out, _ = run(capsys, "plan", "case1", "--set", "k_step=5")
    assert code == 1 and "gamma None" not in out
    assert "none succeeded (8 γ set(s) tried; the closest run had [" in out
    code, out, _ = run(capsys, "plan", "case1", "--method", "apf")
    assert code == 1 and "gamma" not in out


@pytest.mark.parametrize(
    ("name", "slug"),
    [
        ("/tmp/abs", "tmp_abs"),
        ("../up", "up"),
        ("a/b/c", "a_b_c"),
        ("two\nlines", "two_lines"),
        ("nul\x00byte", "nul_byte"),
        ("..", "scenario"),
        ("", "scenario"),
        ("case1", "case1"),
    ],
)
def test_scenario_name_slug(name, slug):
    """A scenario name becomes a folder slug without separators, parents or control bytes."""
    from ovf_pin.cli.map import name_slug

    assert name_slug(name) == slug


def test_map_folder_stays_under_maps(capsys, tmp_path, monkeypatch):
    """A scenario named "../../escape/x" maps into ./maps/escape_x_ovf_1, not outside it."""
    text = (REPO / "scenarios" / "case1.toml").read_text(encoding="utf-8")
    text = text.replace('name = "case1"', 'name = "../../escape/x"')
    text = text.replace('"../urdf/', f'"{REPO}/urdf/')
    (tmp_path / "run").mkdir()
    path = tmp_path / "run" / "odd.toml"
    path.write_text(text, encoding="utf-8")
    monkeypatch.chdir(tmp_path / "run")
    code = main(["map", str(path), "--grid", "1", "--jobs", "1", "--no-progress", "--no-plot"])
    capsys.readouterr()
    assert code == 0
    assert (tmp_path / "run" / "maps" / "escape_x_ovf_1" / "summary.json").is_file()
    assert not (tmp_path / "escape").exists()


def test_help_imports_no_numba():
    """Building the parser and every ``--help`` load none of numba, matplotlib, meshcat, Ray.

    The same check sees numba once a planner module is imported, so it can fail.
    """
    code = (
        "import contextlib, io, sys\n"
        "from ovf_pin.cli import build_parser, main\n"
        "build_parser()\n"
        "for argv in ([], ['plan'], ['verify'], ['map'], ['show'], ['figures']):\n"
        "    with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "        main([*argv, '--help'])\n"
        "heavy = ('numba', 'matplotlib', 'meshcat', 'ray', 'toppra')\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
        "import ovf_pin.planners.ovf\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines() == ["", "True"]
