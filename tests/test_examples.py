"""The examples run headless with small sizes and do what they say."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, *args: str, cwd: Path) -> str:
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_plan_case1(tmp_path):
    """OVF succeeds, APF stalls, RRT answers; the OVF trajectory file is written."""
    out = _run("plan_case1.py", "--vertices", "3000", "--out", "t.csv", cwd=tmp_path)
    assert "ovf: success" in out
    assert "apf: local_minimum" in out
    assert "rrt:" in out
    text = (tmp_path / "t.csv").read_text()
    assert text.startswith("# ovf_pin trajectory")
    assert "\nt,base_x,base_y,base_yaw,joint:joint1," in text


def test_custom_arm(tmp_path):
    """A 3-DoF planar arm built in code plans with OVF."""
    out = _run("custom_arm.py", "--vertices", "2000", cwd=tmp_path)
    assert "ovf: success" in out


def test_small_map(tmp_path):
    """A 3 x 3 map writes its summary and map."""
    pytest.importorskip("matplotlib")
    out = _run("small_map.py", "--grid", "3", "--out", "m", "--jobs", "1", cwd=tmp_path)
    assert "δ =" in out
    assert (tmp_path / "m" / "summary.json").exists()


def test_export_view(tmp_path):
    """The animated case-1 scene is written as HTML."""
    out = _run("export_view.py", "--out", "v.html", cwd=tmp_path)
    assert "success" in out
    assert (tmp_path / "v.html").stat().st_size > 500_000


def test_mount_arm(tmp_path):
    """A UR5 from example-robot-data mounts on a satellite; the zero-momentum velocity has none."""
    import importlib.metadata

    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip('example-robot-data is not installed (pip install "ovf-pin[all]")')
    out = _run("mount_arm.py", "--arm", "ur5", "--vertices", "300", cwd=tmp_path)
    assert "6 joints" in out
    momentum = float(out.split("momentum at zero-momentum base velocity:")[1].split()[0])
    assert momentum < 1e-12
    assert "rrt:" in out


def test_readme_python_example_writes_a_rest_to_rest_file(tmp_path):
    """The README's "From Python" example writes a plan that starts and ends at rest.

    Its joint rates are zero in the first and last rows and within the URDF's velocity limits.
    """
    import re

    import numpy as np

    from ovf_pin import FreeFloatingRobot
    from ovf_pin.retime import JointLimits
    from ovf_pin.trajectory import Trajectory

    root = EXAMPLES.parent
    readme = (root / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## From Python") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "rest_to_rest" in code
    code = code.replace('"urdf/', f'"{root}/urdf/').replace('"plan.csv"', f'"{tmp_path}/plan.csv"')
    exec(compile(code, "README.md", "exec"), {})  # the README's own code
    traj = Trajectory.read(tmp_path / "plan.csv")
    assert traj.status == "success"
    assert traj.duration == pytest.approx(20.0, rel=1e-12)
    rates = traj.joint_rates
    np.testing.assert_array_equal(rates[[0, -1]], 0.0)
    robot = FreeFloatingRobot(root / "urdf" / "planar_2dof.urdf", base="planar")
    limits = JointLimits.from_robot(robot).velocity
    assert np.all(np.abs(rates) <= np.where(np.isfinite(limits), limits, np.inf) * (1 + 1e-9))


def test_readme_setup_commands_are_what_ci_runs():
    """The README's two set-up commands are, line for line, the commands `.ci/run` runs.

    `.ci/run` installs as the README says and runs its test command; this keeps them in step.
    """
    import re

    root = EXAMPLES.parent
    readme = (root / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Set-up") : readme.index("\n## ", readme.index("## Set-up"))]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ['pip install -e ".[all]" && ovf-pin compile && ovf-pin plan', "pytest"]
    ci = [line.strip() for line in (root / ".ci" / "run").read_text(encoding="utf-8").splitlines()]
    for command in commands:
        assert command in ci, f"{command!r} is not a line of .ci/run"
