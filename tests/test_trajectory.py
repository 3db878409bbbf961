"""Tests of :class:`ovf_pin.trajectory.Trajectory`: retiming, CSV/NPZ files, validation.

The retiming test replays the planned joint path through the zero-momentum relation
v_b = G(θ) θ̇ (eq. 15) with an integrator written here: cubic Hermite interpolation of θ(t)
between the stored states (positions and rates), the base advanced with ``pinocchio.integrate``
(exponential map of the base-frame velocity, midpoint rule, several sub-steps per stored
step). Its final base pose is compared with the planner's, which integrated the full dynamics.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin import FreeFloatingRobot
from ovf_pin.errors import TrajectoryError
from ovf_pin.planners import make_planner
from ovf_pin.scenario import load_scenario
from ovf_pin.trajectory import Trajectory

REPO = Path(__file__).resolve().parents[1]
T_F = 20.0  # t_f [s] of the paper, Section 4.3

# Measured: the replay converges (1 -> 16 sub-steps) to within 8e-8 m and 3.2e-7 rad of the
# planner's final base pose; the rest is the planner's momentum drift (its stored base
# velocities satisfy v_b = G θ̇ to ~1.6e-5 over 0.384 s, i.e. < 6e-6 of pose) plus the
# Hermite interpolation error. 1e-5 keeps a margin of ~30x and is still ~1e-3 of the base
# motion itself (1.3 cm, 0.27 rad), so a wrong velocity scaling or path would show.
REPLAY_TOL = 1e-5
SUBSTEPS = 4


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def scenario():
    return load_scenario("case1")


@pytest.fixture(scope="module")
def planned(scenario) -> Trajectory:
    result = make_planner("ovf", scenario).plan()
    assert result.success, result.message
    return result.trajectory


@pytest.fixture(scope="module")
def retimed(planned) -> Trajectory:
    return planned.time_scaled(T_F)


# ---------------------------------------------------------------------------- reference code
def hermite(t0, t1, y0, y1, d0, d1, tau):
    """Cubic Hermite value and derivative at ``tau`` in [t0, t1]."""
    h = t1 - t0
    s = (tau - t0) / h
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    value = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
    dh00 = 6 * s**2 - 6 * s
    dh10 = 3 * s**2 - 4 * s + 1
    dh01 = -6 * s**2 + 6 * s
    dh11 = 3 * s**2 - 2 * s
    rate = (dh00 * y0 + dh10 * h * d0 + dh01 * y1 + dh11 * h * d1) / h
    return value, rate


def replay_base(robot: FreeFloatingRobot, traj: Trajectory, substeps: int) -> np.ndarray:
    """Final base pose (x, y, yaw) from integrating v_b = G(θ) θ̇ along the joint path."""
    nbq, nb = robot.nbq, robot.nb
    t, q, v = traj.t, traj.q, traj.v
    qc = q[0].copy()
    yaw = math.atan2(qc[3], qc[2])
    for k in range(len(t) - 1):
        args = (t[k], t[k + 1], q[k, nbq:], q[k + 1, nbq:], v[k, nb:], v[k + 1, nb:])
        for i in range(substeps):
            ta = t[k] + (t[k + 1] - t[k]) * i / substeps
            tb = t[k] + (t[k + 1] - t[k]) * (i + 1) / substeps
            theta, rate = hermite(*args, 0.5 * (ta + tb))
            qm = qc.copy()
            qm[nbq:] = theta
            v_b = robot.kinematics(qm).reaction @ rate  # base frame (Pinocchio convention)
            yaw += v_b[2] * (tb - ta)
            qc = pin.integrate(robot.model, qc, np.concatenate([v_b, rate]) * (tb - ta))
            qc[nbq:] = hermite(*args, tb)[0]
    # Unwrapped yaw from the summed rate, checked against the cos/sin pair.
    assert math.cos(yaw) == pytest.approx(qc[2], abs=1e-9)
    assert math.sin(yaw) == pytest.approx(qc[3], abs=1e-9)
    return np.array([qc[0], qc[1], yaw])


def small_trajectory(n: int = 4, **changes) -> dict:
    """Arguments of a valid planar 2-joint Trajectory with ``n`` states, then ``changes``."""
    args = {
        "t": np.linspace(0.0, 1.0, n),
        "q": np.tile([0.0, 0.0, 1.0, 0.0, 0.1, -0.2], (n, 1)),
        "v": np.zeros((n, 5)),
        "ee": np.zeros((n, 2)),
        "joint_names": ("joint1", "joint2"),
        "base_type": "planar",
        "robot_name": "planar_2dof.urdf",
    }
    args.update(changes)
    return args


# ---------------------------------------------------------------------------- retiming
def test_retimed_scales_time_and_velocity_only(planned, retimed):
    """Retiming to t_f keeps every q and ee row, scales t to end at t_f and v by T / t_f."""
    duration = planned.duration
    assert duration > 0.0
    assert len(retimed) == len(planned)
    np.testing.assert_array_equal(retimed.q, planned.q)
    np.testing.assert_array_equal(retimed.ee, planned.ee)
    assert retimed.t[0] == 0.0
    assert retimed.duration == pytest.approx(T_F, rel=1e-14)
    np.testing.assert_allclose(retimed.t, planned.t * (T_F / duration), rtol=1e-14, atol=0)
    np.testing.assert_allclose(retimed.v, planned.v * (duration / T_F), rtol=1e-13, atol=0)
    assert retimed.joint_names == planned.joint_names
    assert retimed.robot_name == planned.robot_name
    # The original is unchanged.
    assert planned.duration == pytest.approx(duration)


def test_retimed_velocities_keep_zero_momentum(scenario, planned, retimed):
    """Retimed base velocities still equal G(θ) θ̇: the zero-momentum relation is linear."""
    robot = scenario.robot
    scale = max(np.max(np.abs(retimed.v)), 1e-300)
    worst = max(
        float(np.max(np.abs(robot.kinematics(q).reaction @ v[robot.nb :] - v[: robot.nb])))
        for q, v in zip(retimed.q, retimed.v, strict=True)
    )
    # Planner's own residual is ~3e-7 of the largest velocity component (RK4 truncation).
    assert worst <= 1e-5 * scale


def test_replay_of_retimed_path_reaches_planned_base_pose(scenario, planned, retimed):
    """Integrating v_b = G θ̇ along the retimed joint path ends at the planned final base pose."""
    final = replay_base(scenario.robot, retimed, SUBSTEPS)
    expected = planned.base_pose[-1]
    assert np.max(np.abs(final - expected)) < REPLAY_TOL
    # The base really moves, far more than the tolerance (Section 4.3: ψ_s ≈ 0.268 rad).
    assert abs(expected[2] - planned.base_pose[0][2]) > 0.2
    assert np.linalg.norm(expected[:2] - planned.base_pose[0][:2]) > 1e-2


def test_replay_is_speed_independent(scenario, planned, retimed):
    """The replayed final base pose of the original and of the retimed path agree to 1e-10."""
    slow = replay_base(scenario.robot, retimed, SUBSTEPS)
    fast = replay_base(scenario.robot, planned, SUBSTEPS)
    np.testing.assert_allclose(slow, fast, rtol=0, atol=1e-10)


def test_retimed_twice_equals_retimed_once(planned):
    """Retiming is a pure time scaling: retiming to 5 s then 20 s equals retiming to 20 s."""
    a = planned.time_scaled(5.0).time_scaled(T_F)
    b = planned.time_scaled(T_F)
    np.testing.assert_allclose(a.t, b.t, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(a.v, b.v, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(a.q, b.q)


@pytest.mark.parametrize("t_f", [0.0, -1.0, float("nan"), float("inf")])
def test_retimed_rejects_bad_time(planned, t_f):
    """retimed() with t_f <= 0, NaN or inf raises TrajectoryError."""
    with pytest.raises(TrajectoryError):
        planned.time_scaled(t_f)


def test_single_state_retimed_stays_at_rest():
    """A one-state trajectory has no path to scale: retiming keeps t and zeroes the velocity."""
    traj = Trajectory(**small_trajectory(1, v=np.ones((1, 5))))
    out = traj.time_scaled(T_F)
    np.testing.assert_array_equal(out.t, [0.0])
    np.testing.assert_array_equal(out.v, np.zeros((1, 5)))


# ---------------------------------------------------------------------------- CSV
def test_csv_header_and_values(scenario, retimed, tmp_path):
    """CSV: comment lines, then t, base_x/y/yaw, joint:<name>, ee_x/y, velocities, rate:<name>.

    The values round-trip.
    """
    robot = scenario.robot
    path = retimed.to_csv(tmp_path / "traj.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    comments = [line for line in lines if line.startswith("#")]
    assert lines[: len(comments)] == comments
    assert "# format_version = 2" in comments
    header = lines[len(comments)].split(",")
    n = robot.n_joints
    joints = [f"joint:{name}" for name in robot.joint_names]
    head = ["t", "base_x", "base_y", "base_yaw", *joints, "ee_x", "ee_y"]
    assert header[: len(head)] == head
    assert len(header) == len(head) + robot.nv
    assert len(set(header)) == len(header)
    rates = header[len(head) + robot.nb :]
    assert rates == [f"rate:{name}" for name in robot.joint_names]

    data = np.loadtxt(path, delimiter=",", skiprows=len(comments) + 1)
    assert data.shape == (len(retimed), len(header))
    q = retimed.q
    np.testing.assert_array_equal(data[:, 0], retimed.t)
    np.testing.assert_array_equal(data[:, 1:3], q[:, :2])
    yaw = np.unwrap(np.arctan2(q[:, 3], q[:, 2]))
    np.testing.assert_allclose(data[:, 3], yaw, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(data[:, 4 : 4 + n], q[:, 4:])
    np.testing.assert_array_equal(data[:, 4 + n : 6 + n], retimed.ee)
    np.testing.assert_array_equal(data[:, 6 + n :], retimed.v)
    assert data[-1, 0] == pytest.approx(T_F, rel=1e-14)


def test_write_picks_format_by_suffix(retimed, tmp_path):
    """write() writes CSV for .csv (any case) and NPZ for .npz; another suffix raises."""
    csv_path = retimed.write(tmp_path / "a.CSV")
    assert csv_path.read_text(encoding="utf-8").startswith("# ovf_pin trajectory\n")
    npz_path = retimed.write(tmp_path / "a.npz")
    np.testing.assert_array_equal(Trajectory.from_npz(npz_path).q, retimed.q)
    for name in ("a.txt", "a.json", "a"):
        with pytest.raises(TrajectoryError, match="csv"):
            retimed.write(tmp_path / name)
        assert not (tmp_path / name).exists()


# ---------------------------------------------------------------------------- NPZ
def assert_same(a: Trajectory, b: Trajectory) -> None:
    """Field-by-field exact equality of two trajectories."""
    for name in ("t", "q", "v", "ee"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(x, y)
    assert a.joint_names == b.joint_names
    assert a.base_type == b.base_type
    assert a.robot_name == b.robot_name


def test_npz_round_trip_exact(scenario, retimed, tmp_path):
    """from_npz(to_npz(x)) equals x exactly, and belongs to the scenario's robot."""
    back = Trajectory.from_npz(retimed.to_npz(tmp_path / "traj.npz"))
    assert_same(back, retimed)
    back.check_robot(scenario.robot)
    back.check_robot(FreeFloatingRobot(REPO / "urdf" / "planar_2dof.urdf", "planar"))


def test_to_npz_returns_the_written_path(retimed, tmp_path):
    """to_npz() returns the path of the file it wrote, also without a .npz suffix."""
    written = retimed.to_npz(tmp_path / "traj.bin")
    assert written.is_file(), f"to_npz returned {written}, files: {sorted(tmp_path.iterdir())}"
    assert_same(Trajectory.from_npz(written), retimed)


def test_from_npz_rejects_other_files(tmp_path):
    """A foreign npz, a text file, a missing file raise TrajectoryError."""
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.arange(3))
    text = tmp_path / "garbage.npz"
    text.write_text("this is not a numpy file\n", encoding="utf-8")
    for path in (foreign, text, tmp_path / "missing.npz"):
        with pytest.raises(TrajectoryError):
            Trajectory.from_npz(path)


def test_from_npz_rejects_inconsistent_arrays(retimed, tmp_path):
    """An npz with all keys but arrays of mismatched length raises TrajectoryError."""
    path = tmp_path / "bad.npz"
    np.savez(
        path,
        format_version=1,
        t=retimed.t[:-1],
        q=retimed.q,
        v=retimed.v,
        ee=retimed.ee,
        joint_names=np.array(retimed.joint_names),
        base_type=retimed.base_type,
        robot_name=retimed.robot_name,
    )
    with pytest.raises(TrajectoryError):
        Trajectory.from_npz(path)


@pytest.mark.parametrize("kind", ["truncated", "empty"])
def test_from_npz_rejects_damaged_files(retimed, tmp_path, kind):
    """A truncated or empty .npz raises TrajectoryError, not a zipfile/EOF error."""
    good = retimed.to_npz(tmp_path / "good.npz").read_bytes()
    bad = tmp_path / f"{kind}.npz"
    bad.write_bytes(good[: len(good) // 2] if kind == "truncated" else b"")
    try:
        Trajectory.from_npz(bad)
    except TrajectoryError:
        pass
    except Exception as exc:  # the point of the test is which exception escapes
        pytest.fail(f"{kind} file raised {type(exc).__name__}: {exc}")
    else:
        pytest.fail(f"{kind} file was read as a trajectory")


def test_check_robot_rejects_other_robot(retimed):
    """check_robot raises TrajectoryError for the spatial 3-DoF robot."""
    other = FreeFloatingRobot(REPO / "urdf" / "spatial_3dof.urdf", "free_flyer", ee_frame="tool")
    with pytest.raises(TrajectoryError, match="spatial_3dof"):
        retimed.check_robot(other)


def test_check_robot_rejects_renamed_joints(retimed, tmp_path):
    """check_robot raises for a planar robot whose joints have other names."""
    text = (REPO / "urdf" / "planar_2dof.urdf").read_text(encoding="utf-8")
    text = text.replace('"joint1"', '"shoulder"').replace('"joint2"', '"elbow"')
    urdf = tmp_path / "renamed.urdf"
    urdf.write_text(text, encoding="utf-8")
    robot = FreeFloatingRobot(urdf, "planar")
    assert robot.joint_names == ("shoulder", "elbow")
    with pytest.raises(TrajectoryError):
        retimed.check_robot(robot)


# ---------------------------------------------------------------------------- validation
def test_valid_small_trajectory_accepted():
    """The reference small trajectory used below is itself valid (the tests start valid)."""
    traj = Trajectory(**small_trajectory())
    assert len(traj) == 4
    assert traj.duration == 1.0
    np.testing.assert_array_equal(traj.joints[0], [0.1, -0.2])


@pytest.mark.parametrize(
    "changes",
    [
        {"t": np.linspace(0.0, 1.0, 3)},
        {"q": np.zeros((3, 6))},
        {"v": np.zeros((5, 5))},
        {"ee": np.zeros((2, 2))},
        {"q": np.zeros((4, 7))},  # wrong number of columns for a planar base, 2 joints
        {"t": np.zeros((4, 1))},
        {"t": np.array([])},
    ],
    ids=["t", "q", "v", "ee", "q_columns", "t_2d", "empty"],
)
def test_mismatched_arrays_rejected(changes):
    """Arrays of mismatched length or shape raise TrajectoryError."""
    with pytest.raises(TrajectoryError):
        Trajectory(**small_trajectory(**changes))


@pytest.mark.parametrize(
    "t",
    [[0.0, 0.5, 0.5, 1.0], [0.0, 0.6, 0.4, 1.0], [1.0, 0.7, 0.3, 0.0]],
    ids=["repeated", "decreasing_step", "reversed"],
)
def test_non_increasing_time_rejected(t):
    """Times that do not increase strictly raise TrajectoryError."""
    with pytest.raises(TrajectoryError):
        Trajectory(**small_trajectory(t=np.array(t)))


@pytest.mark.parametrize(
    "t",
    [[0.0, math.nan, 2.0, 3.0], [0.0, 1.0, 2.0, math.inf]],
    ids=["nan", "inf_last"],
)
def test_non_finite_time_rejected(t):
    """A NaN or infinite time is not a valid strictly increasing time: TrajectoryError."""
    with pytest.raises(TrajectoryError):
        Trajectory(**small_trajectory(t=np.array(t)))


# ---------------------------------------------------------------------------- files, v2
def _named(names, **changes):
    """A small planar trajectory whose joints have the given names (distinct values)."""
    n = len(names)
    k = 4
    q = np.zeros((k, 4 + n))
    q[:, 2] = 1.0
    q[:, 4:] = np.arange(k * n).reshape(k, n) * 0.01 + 0.1
    v = np.zeros((k, 3 + n))
    v[:, 3:] = -np.arange(k * n).reshape(k, n) * 0.02
    args = {
        "t": np.linspace(0.0, 1.0, k),
        "q": q,
        "v": v,
        "ee": np.arange(2 * k).reshape(k, 2) * 0.5,
        "joint_names": tuple(names),
        "base_type": "planar",
        "robot_name": "odd.urdf",
    }
    args.update(changes)
    return Trajectory(**args)


@pytest.mark.parametrize(
    "names",
    [
        ("ee_x", "base_wz"),
        ("a_rate", "t"),
        ("base_yaw", "ee_y_rate"),
        ("joint:1", "rate:joint:1"),
        ("with,comma", 'quote"d'),
    ],
)
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_any_joint_name_round_trips(tmp_path, names, suffix):
    """Joints named like fixed columns (ee_x, base_wz, *_rate, t) round-trip exactly.

    Every array and name is read back from its own column.
    """
    traj = _named(names, status="success", message="ok")
    back = Trajectory.read(traj.write(tmp_path / f"odd{suffix}"))
    assert back.joint_names == traj.joint_names
    for name in ("t", "q", "v", "ee"):
        np.testing.assert_allclose(getattr(back, name), getattr(traj, name), rtol=0, atol=1e-15)
    assert (back.status, back.message, back.robot_name) == ("success", "ok", "odd.urdf")


def _v1_csv(traj: Trajectory, path: Path) -> Path:
    """A CSV as format version 1 wrote it: no comments, bare joint names, <name>_rate."""
    import csv

    nb = traj.v.shape[1] - traj.n_joints
    base_vel = (
        ["base_vx_local", "base_vy_local", "base_wz"]
        if nb == 3
        else [f"base_{c}_local" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
    )
    header = [
        "t",
        *traj.base_columns(),
        *traj.joint_names,
        *traj.ee_columns(),
        *base_vel,
        *(f"{name}_rate" for name in traj.joint_names),
    ]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for row in traj.table():
            writer.writerow([repr(float(x)) for x in row])
    return path


def test_version1_csv_still_read_by_position(tmp_path, retimed):
    """Files of format version 1 are read (status unknown), even with a joint named ee_x."""
    back = Trajectory.read(_v1_csv(retimed, tmp_path / "old.csv"))
    np.testing.assert_allclose(back.q, retimed.q, rtol=0, atol=1e-14)  # yaw -> cos, sin
    np.testing.assert_array_equal(back.v, retimed.v)
    assert back.status is None and back.succeeded is None
    odd = _named(("ee_x", "x_rate"))
    back = Trajectory.read(_v1_csv(odd, tmp_path / "odd.csv"))
    assert back.joint_names == ("ee_x", "x_rate")
    np.testing.assert_allclose(back.joints, odd.joints, atol=1e-15)
    np.testing.assert_array_equal(back.ee, odd.ee)
    np.testing.assert_array_equal(back.joint_rates, odd.joint_rates)


def test_failed_plan_file_says_its_status(scenario, tmp_path):
    """APF's case-1 plan stops in a local minimum: its trajectory and files carry that status."""
    result = make_planner("apf", scenario).plan()
    assert not result.success
    traj = result.trajectory
    assert traj.status == result.status.value and traj.succeeded is False
    assert traj.message == result.message
    for suffix in (".csv", ".npz"):
        back = Trajectory.read(traj.write(tmp_path / f"apf{suffix}"))
        assert back.status == result.status.value
        assert back.message == result.message
    text = (tmp_path / "apf.csv").read_text(encoding="utf-8")
    assert f'# status = "{result.status.value}"' in text


def _replace_in(path: Path, old: str, new: str) -> Path:
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def test_reader_refuses_damaged_csv(tmp_path):
    """Damaged CSV files raise TrajectoryError with a message saying what is wrong.

    Missing ee columns, complex values, format_version 99, 1e308 joints, a truncated line and
    an empty file; a UTF-8 BOM is accepted.
    """
    good = _named(("joint1", "joint2"))
    lines = good.to_csv(tmp_path / "good.csv").read_text(encoding="utf-8").splitlines(True)
    header_at = next(i for i, line in enumerate(lines) if not line.startswith("#"))

    def variant(name, text):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    head = lines[header_at].rstrip("\n").split(",")
    no_ee = [i for i, c in enumerate(head) if not c.startswith("ee_")]
    cut = [
        ",".join(ln.rstrip("\n").split(",")[i] for i in no_ee) + "\n" for ln in lines[header_at:]
    ]
    cases = {
        "no_ee.csv": ("".join(lines[:header_at] + cut), "end-effector"),
        "complex.csv": (
            "".join(lines).replace(lines[-1].split(",")[5], "(1+2j)", 1),
            "not a real number",
        ),
        "v99.csv": ("".join(lines).replace("format_version = 2", "format_version = 99"), "99"),
        "huge.csv": (
            "".join(lines[:-1]) + lines[-1].replace(lines[-1].split(",")[4], "1e308"),
            "beyond 1e\\+09",
        ),
        "truncated.csv": ("".join(lines)[:-12], "truncated"),
        "empty.csv": ("", "empty"),
    }
    for name, (text, match) in cases.items():
        with pytest.raises(TrajectoryError, match=match):
            Trajectory.read(variant(name, text))
    # A UTF-8 byte-order mark is accepted.
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + "".join(lines).encode("utf-8"))
    np.testing.assert_allclose(Trajectory.read(bom).q, good.q, atol=1e-15)


def test_reader_refuses_damaged_npz(tmp_path):
    """NPZ: complex arrays, format_version 99, a missing ee array are refused by name."""
    good = _named(("joint1", "joint2"))
    fields = {
        "format_version": 2,
        "t": good.t,
        "q": good.q,
        "v": good.v,
        "ee": good.ee,
        "joint_names": np.array(good.joint_names),
        "base_type": good.base_type,
        "robot_name": good.robot_name,
    }
    cases = {
        "complex": ({"q": good.q + 1j}, "complex"),
        "v99": ({"format_version": 99}, "format_version 99"),
        "no_ee": ({"ee": None}, "ee"),
        "huge": ({"q": np.where(good.q == good.q[0, 4], 1e308, good.q)}, "1e\\+308"),
    }
    for name, (change, match) in cases.items():
        doc = {**fields, **change}
        doc = {k: v for k, v in doc.items() if v is not None}
        path = tmp_path / f"{name}.npz"
        np.savez(path, **doc)
        with pytest.raises(TrajectoryError, match=match):
            Trajectory.read(path)


@pytest.mark.parametrize("rot", [(0.0, 0.0), (2.0, 0.0), (0.6, 0.7)])
def test_non_unit_planar_orientation_refused(tmp_path, rot):
    """A planar base orientation (cos ψ, sin ψ) that is not a unit vector is refused.

    In memory and from an NPZ file.
    """
    q = np.tile([0.0, 0.0, *rot, 0.1, -0.2], (4, 1))
    with pytest.raises(TrajectoryError, match="unit vector"):
        Trajectory(**small_trajectory(q=q))
    path = tmp_path / "rot.npz"
    good = Trajectory(**small_trajectory())
    np.savez(
        path,
        format_version=2,
        t=good.t,
        q=q,
        v=good.v,
        ee=good.ee,
        joint_names=np.array(good.joint_names),
        base_type="planar",
        robot_name="planar_2dof.urdf",
    )
    with pytest.raises(TrajectoryError, match="unit vector"):
        Trajectory.read(path)


def test_time_scaled_refuses_a_t_f_that_overflows_the_rates(planned, tmp_path):
    """t_f = 1e-320 s would give infinite rates (that read() then refused): refused at once."""
    with pytest.raises(TrajectoryError, match="too short"):
        planned.time_scaled(1e-320)
    fine = planned.time_scaled(1e-3)
    assert np.all(np.isfinite(Trajectory.read(fine.write(tmp_path / "fast.npz")).v))
