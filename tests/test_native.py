"""The compiled lock-step batch (ovf_pin/_native) against Pinocchio's Python bindings.

Every function of ``_batch.Batch`` must give, bit for bit, what the Python calls it replaces
give (``planners/_lockstep.py`` keeps both paths): the lock-step results, and so the maps,
must not depend on whether the batch was compiled. Random states on the planar case 1, the
free-flying 3D demo and the mounted UR5 (meshes, self-collision and satellite pairs).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin import _compile_time, _native, load_scenario
from ovf_pin._native import _recipe
from ovf_pin.geometry import reset_warm_start
from ovf_pin.planners import make_planner
from ovf_pin.planners._lockstep import LockstepField

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [
    "case1",
    ROOT / "scenarios" / "spatial_demo.toml",
    ROOT / "scenarios" / "ur5_satellite.toml",
]


def _native_or_skip():
    try:
        module = _native.load()
    except _native.NativeBuildError as exc:  # OVF_PIN_NATIVE=1 and no build: a failure
        pytest.fail(str(exc))
    if module is None:
        pytest.skip("the native batch is disabled or could not be built here")
    return module


def _engine(source, slots: int) -> LockstepField:
    planner = make_planner("ovf", load_scenario(source))
    engine = LockstepField(planner, slots)
    engine._allocate(slots)
    assert engine._batch is not None
    return engine


def _random_states(engine: LockstepField, rng: np.random.Generator) -> None:
    robot = engine._robot
    q0 = np.asarray(engine.planner.scenario.initial.q, dtype=float)
    for s in range(engine.q.shape[0]):
        engine.q[s] = pin.integrate(robot.model, q0, 0.4 * rng.standard_normal(robot.nv))
        engine.v[s] = rng.standard_normal(robot.nv)
        engine.tau[s] = 5.0 * rng.standard_normal(robot.nv)
        engine.o[s] = 0.01 * rng.standard_normal(robot.nv)
        engine.vs[s] = rng.standard_normal(robot.nv)
        engine.dq[s] = 0.01 * rng.standard_normal(robot.nv)


@pytest.mark.parametrize("source", SOURCES, ids=["case1", "spatial_demo", "ur5"])
def test_frames_equal_the_binding_calls_bit_for_bit(source):
    _native_or_skip()
    slots = 5
    engine = _engine(source, slots)
    _random_states(engine, np.random.default_rng(3))
    act = np.array([0, 2, 3, 4], dtype=np.int64)  # slot 1 idle: must stay untouched
    names = ("mass", "jfull", "ee", "ends", "dist_all", "p1", "p_d", "contact", "best")
    for g in engine._gdata:
        reset_warm_start(g)
    engine._kinematics(act)
    expected = {n: getattr(engine, n).copy() for n in names}
    for n in names:
        getattr(engine, n)[...] = -7  # the native call must write every entry it owns
    engine.contact[...] = -7
    sentinel = {n: getattr(engine, n)[1].copy() for n in names}
    for g in engine._gdata:
        reset_warm_start(g)
    engine._native_frames(act)
    for n in names:
        got, want = getattr(engine, n), expected[n]
        if n == "ends" and not engine._segments:
            continue
        np.testing.assert_array_equal(got[act], want[act], err_msg=n)
        np.testing.assert_array_equal(got[1], sentinel[n], err_msg=f"{n} of the idle slot")
    assert np.isfinite(expected["dist_all"][act]).all()


@pytest.mark.parametrize("source", SOURCES, ids=["case1", "spatial_demo", "ur5"])
def test_rk4_calls_equal_the_binding_calls_bit_for_bit(source):
    _native_or_skip()
    engine = _engine(source, 4)
    _random_states(engine, np.random.default_rng(5))
    model, data = engine._model, engine._robot._data
    batch = engine._batch
    act = np.array([3, 0, 1], dtype=np.int64)
    for a in engine.a:
        a[...] = 0.0
    batch.aba(act)
    for s in act:
        want = pin.aba(model, data, engine.q[s], engine.v[s], engine.tau[s])
        np.testing.assert_array_equal(engine.a[0][s], want)
    assert not engine.a[0][2].any()  # not in act
    for stage in (1, 2, 3):
        engine.jr[...] = 0.0
        batch.stage(act, stage)
        for s in act:
            q_s = pin.integrate(model, engine.q[s], engine.o[s])
            np.testing.assert_array_equal(engine.qs[s], q_s)
            want = pin.aba(model, data, q_s, engine.vs[s], engine.tau[s])
            np.testing.assert_array_equal(engine.a[stage][s], want)
            want = pin.dIntegrate(model, engine.q[s], engine.o[s], pin.ArgumentPosition.ARG1)
            np.testing.assert_array_equal(engine.jr[s], want)
    engine.bad[:] = [False, True, False, False]
    engine.q_next[...] = 0.0
    batch.integrate(act)
    np.testing.assert_array_equal(engine.q_next[1], engine.q[1])  # a bad slot keeps its state
    for s in (0, 3):
        want = pin.integrate(model, engine.q[s], engine.dq[s])
        np.testing.assert_array_equal(engine.q_next[s], want)
    with pytest.raises(RuntimeError, match="stage must be 1, 2 or 3"):
        batch.stage(act, 4)


def test_bad_arrays_are_refused_with_the_array_named():
    _native_or_skip()
    engine = _engine("case1", 3)
    batch = engine._batch
    arrays = engine._bound_arrays(centres=False)
    for name, bad, match in [
        ("tau", engine.tau[:, :2].copy(), "tau: dimension 1"),
        ("q", engine.q.astype(np.float32), "q: expected float64"),
        ("contact", engine.contact.astype(np.int32), "contact: expected int64"),
        ("o", np.zeros((3, 2 * engine.o.shape[1]))[:, ::2], "o: expected a writable C-contig"),
        ("bad", engine.bad.astype(np.int8), "bad: expected a bool array"),
    ]:
        with pytest.raises(ValueError, match=match):
            batch.bind({**arrays, name: bad})
    with pytest.raises(ValueError, match="missing array 'jr'"):
        batch.bind({k: v for k, v in arrays.items() if k != "jr"})
    batch.bind(arrays)
    with pytest.raises(ValueError, match="slot out of range"):
        batch.aba(np.array([7], dtype=np.int64))
    with pytest.raises(ValueError, match="act: expected int64"):
        batch.aba(np.array([0], dtype=np.int32))


def _with_and_without_batch(monkeypatch, method, scenario, targets, slots):
    """(plans with the compiled batch, plans with OVF_PIN_NATIVE=0), asserted equal."""
    fast = make_planner(method, scenario).plan_many(targets, slots=slots)
    monkeypatch.setenv("OVF_PIN_NATIVE", "0")
    engine = LockstepField(make_planner(method, scenario), slots)
    slow = engine.plan_many(targets)
    assert engine._batch is None
    for a, b in zip(fast, slow, strict=True):
        assert (a.status, a.steps, a.message) == (b.status, b.steps, b.message)
        assert a.extras.get("attempts") == b.extras.get("attempts")
        np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
        np.testing.assert_array_equal(a.trajectory.v, b.trajectory.v)
    return fast, slow


def test_lockstep_results_do_not_depend_on_the_native_batch(monkeypatch):
    """The Python loop (OVF_PIN_NATIVE=0) and the compiled batch give the same maps."""
    _native_or_skip()
    scenario = load_scenario("case1")
    rng = np.random.default_rng(11)
    targets = [scenario.default_target] + [
        rng.uniform(scenario.grid.lower, scenario.grid.upper) for _ in range(4)
    ]
    fast, _ = _with_and_without_batch(monkeypatch, "ovf", scenario, targets, 4)
    assert fast[0].steps == 396


def test_mode_and_build_errors_are_explained(monkeypatch, tmp_path):
    """A bad OVF_PIN_NATIVE lists the valid values; a failed first-use build is explained.

    Under 1 it raises, under auto it warns and gives the Python loop.
    """
    monkeypatch.setattr(_native, "_CACHE", {})
    monkeypatch.setattr(_native, "_INSTALLED", tmp_path / "absent" / "_batch.so")
    monkeypatch.setenv("OVF_PIN_NATIVE", "yes")
    with pytest.raises(_native.NativeBuildError, match=r"OVF_PIN_NATIVE='yes'.*auto\|0\|1"):
        _native.load()
    monkeypatch.setenv("CXX", "/nonexistent/c++")
    monkeypatch.setenv("OVF_PIN_NATIVE", "1")
    with pytest.raises(_native.NativeBuildError, match="no C\\+\\+ compiler"):
        _native.load()
    monkeypatch.setenv("OVF_PIN_NATIVE", "auto")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert _native.load() is None  # falls back to the Python loop, and says so
    assert any("Python loop" in str(w.message) for w in seen)
    monkeypatch.setenv("OVF_PIN_NATIVE", "0")
    assert _native.load() is None


# ------------------------------------------------------- the installed module and its record
def _fake_installed(folder: Path, **changes) -> Path:
    """A stand-in installed module (not loadable) with a record that it matches.

    ``changes`` override the record's versions (``pinocchio=``, ``coal=``) or its
    ``source_sha256``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    module = folder / f"_batch{_native._SUFFIX}"
    module.write_bytes(b"\x7fELF stand-in of an installed module" * 100)
    versions = {**_native._running_versions()}
    versions.update({k: v for k, v in changes.items() if k in versions})
    _recipe.write_record(module, versions)
    if "source_sha256" in changes:
        record = _recipe.record_path(module)
        content = json.loads(record.read_text())
        content["source_sha256"] = changes["source_sha256"]
        record.write_text(json.dumps(content))
    return module


def _use_installed(monkeypatch, module: Path, how: str = "1") -> list[str]:
    """Point load() at ``module``; the first-use build is replaced by one that records why."""
    reasons: list[str] = []

    def first_use_build(reason: str = "") -> object:
        reasons.append(reason)
        return "built on first use"

    monkeypatch.setattr(_native, "_CACHE", {})
    monkeypatch.setattr(_native, "_INSTALLED", module)
    monkeypatch.setattr(_native, "_build", first_use_build)
    monkeypatch.setenv("OVF_PIN_NATIVE", how)
    return reasons


def test_recorded_versions_are_those_the_running_packages_report():
    """The headers' versions, which a build records, are pinocchio/coal.__version__.

    load() compares the record with the latter: were they to differ, every installed module
    would be rebuilt on first use.
    """
    recipe = _native._running_recipe()
    assert recipe.versions() == _native._running_versions()
    assert recipe.versions()["pinocchio"] == pin.__version__


def test_installed_module_is_loaded_without_a_build(monkeypatch, tmp_path):
    """The installed module, matching its record and the libraries, is loaded as it is.

    load() returns that very file and neither compiles nor writes the cache.
    """
    if not _native._INSTALLED.exists():
        pytest.skip("ovf-pin was installed without the compiled batch (OVF_PIN_NATIVE=0)")
    record = _recipe.read_record(_native._INSTALLED)
    assert record is not None and _recipe.matches_record(_native._INSTALLED, record)
    assert record["versions"] == _native._running_versions()
    monkeypatch.setenv("OVF_PIN_CACHE", str(tmp_path / "cache"))
    reasons = _use_installed(monkeypatch, _native._INSTALLED)
    module = _native.load()
    assert reasons == []
    assert Path(module.__file__) == _native._INSTALLED
    assert not (tmp_path / "cache").exists()


@pytest.mark.parametrize(
    ("changes", "why"),
    [
        ({"pinocchio": "0.0.1"}, r"built against pinocchio 0\.0\.1 and coal .*, this is pin"),
        ({"coal": "0.0.2"}, r"coal 0\.0\.2, this is pinocchio .* and coal "),
        ({"source_sha256": "0" * 64}, "batch.cpp changed since the install built it"),
    ],
    ids=["pinocchio", "coal", "source"],
)
def test_installed_module_for_other_versions_is_built_on_first_use(
    monkeypatch, tmp_path, changes, why
):
    """An installed module built for other libraries or source is built again on first use.

    A record naming other versions (pin upgraded since the install) or another batch.cpp: the
    installed module is not loaded, the first-use build runs and is told why, under 1 and auto.
    """
    module = _fake_installed(tmp_path / "site", **changes)
    for how in ("1", "auto"):
        reasons = _use_installed(monkeypatch, module, how)
        assert _native.load() == "built on first use"
        assert len(reasons) == 1 and re.search(why, reasons[0]), reasons


def test_missing_installed_module_is_built_on_first_use(monkeypatch, tmp_path):
    """Installed with OVF_PIN_NATIVE=0: the first use builds it, saying the install did not."""
    reasons = _use_installed(monkeypatch, tmp_path / f"_batch{_native._SUFFIX}")
    assert _native.load() == "built on first use"
    assert "installed without it: OVF_PIN_NATIVE=0 at install" in reasons[0]


def test_damaged_installed_module_is_a_named_error_not_a_signal(monkeypatch, tmp_path):
    """A damaged installed module is never loaded nor silently rebuilt.

    Truncated (SIGBUS if mapped) or without its record: NativeBuildError naming the file and
    saying to reinstall under 1; that warning and the Python loop under auto.
    """
    truncated = _fake_installed(tmp_path / "cut")
    truncated.write_bytes(truncated.read_bytes()[:100])
    unrecorded = _fake_installed(tmp_path / "bare")
    _recipe.record_path(unrecorded).unlink()
    for module, what in [(truncated, "not the file its record"), (unrecorded, "no readable")]:
        reasons = _use_installed(monkeypatch, module, "1")
        with pytest.raises(_native.NativeBuildError, match=what) as caught:
            _native.load()
        assert str(module) in str(caught.value) and "reinstall ovf-pin" in str(caught.value)
        reasons = _use_installed(monkeypatch, module, "auto")
        with pytest.warns(RuntimeWarning, match=what):
            assert _native.load() is None
        assert reasons == []


def test_first_use_build_says_why_and_records_its_module(monkeypatch, tmp_path, capsys):
    """The first-use build, end to end but for the compiler, says why in one line.

    The module and its record land in the cache; a second load takes them from there without
    compiling or printing.
    """
    module = _fake_installed(tmp_path / "site", pinocchio="0.0.1")
    monkeypatch.setattr(_native, "_CACHE", {})
    monkeypatch.setattr(_native, "_INSTALLED", module)
    monkeypatch.setenv("OVF_PIN_NATIVE", "1")
    monkeypatch.setenv("OVF_PIN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", sys.executable)  # on PATH; never run (subprocess.run is faked)
    compiled: list[Path] = []

    def fake_compiler(cmd, **kw):
        out = Path(cmd[cmd.index("-o") + 1])
        out.write_bytes(b"compiled module")
        compiled.append(out)
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setattr(_native.subprocess, "run", fake_compiler)
    monkeypatch.setattr(_native, "_load_file", lambda target, remedy: target)
    compiling = _compile_time.total()
    target = _native.load()
    assert _compile_time.total() > compiling  # counted as compilation, not planning
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "compiling the native lock-step batch" in err
    assert "built against pinocchio 0.0.1" in err
    assert target.parent.parent == tmp_path / "cache" and len(compiled) == 1
    record = _recipe.read_record(target)
    assert record is not None and _recipe.matches_record(target, record)
    assert record["versions"] == _native._running_versions()
    monkeypatch.setattr(_native, "_CACHE", {})
    assert _native.load() == target and len(compiled) == 1  # from the cache
    assert capsys.readouterr().err == ""


def test_apf_lock_step_without_the_batch_gives_the_same_plans(monkeypatch):
    """APF on the UR5's meshes (P_G from the arm objects): Python loop = compiled batch."""
    _native_or_skip()
    scenario = load_scenario(ROOT / "scenarios" / "ur5_satellite.toml")
    targets = [scenario.default_target, scenario.default_target + np.array([0.05, -0.05, 0.02])]
    _with_and_without_batch(monkeypatch, "apf", scenario, targets, 2)


# ---------------------------------------------------------------------- the RRT edge
def _both_paths(kernel, edge):
    """(compiled, Python sub-steps) growth of one edge, each from a fresh GJK warm start.

    Coal starts each GJK from the previous query's result on the same GeometryData (1e-13 m
    with meshes), so both growths start from the same state of the kernel's distance data.
    """
    from ovf_pin.planners.rrt.edges import certified_edge

    reset_warm_start(kernel._gdata)
    compiled = certified_edge(kernel, *edge)
    calls, kernel._calls = kernel._calls, None
    try:
        reset_warm_start(kernel._gdata)
        python = certified_edge(kernel, *edge)
    finally:
        kernel._calls = calls
    return compiled, python


def _assert_same_edge(a, b) -> None:
    assert (a is None) == (b is None)
    if a is not None:
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("source", SOURCES, ids=["case1", "spatial_demo", "ur5"])
def test_compiled_rrt_edges_equal_the_python_substeps(source):
    """``_rrt_kernel.grow_edge`` (C++ calls by address) = ``EdgeKernel.substep`` bit for bit.

    Random edges from random clear states, long enough to take several sub-steps (with a
    fine resolution), some of them rejected; every output is compared exactly. On the UR5
    (meshes, satellite and self pairs) the certificate is the checker's per-pair one and the
    points are its witnesses.
    """
    _native_or_skip()
    scenario = load_scenario(source)
    planner = make_planner("rrt", scenario, resolution=0.02, max_bisections=3)
    kernel = planner._kernel()
    assert kernel._calls is not None
    assert kernel._generic == (scenario.robot.satellite is not None)
    robot, o = scenario.robot, planner.options
    rng = np.random.default_rng(3)
    q0 = np.asarray(scenario.initial.q, dtype=float)
    edges = []
    while len(edges) < 60:
        q = q0.copy()
        q[robot.nbq :] += 0.6 * rng.standard_normal(robot.n_joints)
        clear, pts = kernel.clearance_and_points(q)
        if clear <= 0.0:
            continue
        joints_to = q[robot.nbq :] + 0.4 * rng.standard_normal(robot.n_joints)
        length = float(np.linalg.norm(joints_to - q[robot.nbq :]))
        g = kernel.reaction(q[robot.nbq :])
        edges.append((q, g, clear, pts, joints_to, length, o.resolution, o.max_bisections))
    done = 0
    for edge in edges:
        compiled, python = _both_paths(kernel, edge)
        _assert_same_edge(compiled, python)
        done += python is not None
    assert 5 < done < len(edges)  # both outcomes are exercised


def test_mesh_edge_through_an_obstacle_is_rejected_by_both_paths():
    """A UR5 edge whose ends are clear but whose motion crosses a box: rejected, compiled or not.

    The edge is grown in one sub-step without bisection (resolution above its length), so
    only the certificate stands between it and the box; with the default resolution and
    bisections both paths reject it too. A clear edge nearby is accepted by both, equal.
    """
    _native_or_skip()
    scenario = load_scenario(ROOT / "scenarios" / "ur5_satellite.toml")
    robot, checker = scenario.robot, scenario.checker
    planner = make_planner("rrt", scenario)
    kernel = planner._kernel()
    assert kernel._calls is not None and kernel._generic
    rng = np.random.default_rng(4)
    q0 = np.asarray(scenario.initial.q, dtype=float)
    theta0 = q0[robot.nbq :]
    for _ in range(400):  # an edge from the initial state whose middle is in contact
        joints_to = theta0 + 0.8 * rng.standard_normal(robot.n_joints)
        path = [robot.propagate(q0, theta0 + t * (joints_to - theta0))[0] for t in (0.5, 1.0)]
        if checker.all_clearance(path[1]) > 0.0 and checker.all_clearance(path[0]) < 0.0:
            break
    else:
        pytest.fail("no edge through an obstacle found")
    length = float(np.linalg.norm(joints_to - theta0))
    clear, pts = kernel.clearance_and_points(q0)
    g = kernel.reaction(theta0)
    start = (q0, g, clear, pts, joints_to, length)
    o = planner.options
    for resolution, bisections in ((2.0 * length, 0), (o.resolution, o.max_bisections)):
        compiled, python = _both_paths(kernel, (*start, resolution, bisections))
        assert compiled is None and python is None
    short = theta0 + 0.05 * (joints_to - theta0)  # the first 5 %, clear of the box
    edge = (q0, g, clear, pts, short, 0.05 * length, o.resolution, o.max_bisections)
    compiled, python = _both_paths(kernel, edge)
    assert compiled is not None
    _assert_same_edge(compiled, python)


@pytest.mark.parametrize(
    ("source", "vertices", "rebuild"),
    [(SOURCES[0], 2100, 300), (SOURCES[1], 2100, 300), (SOURCES[2], 1100, 150)],
    ids=["case1", "spatial_demo", "ur5"],
)
def test_rrt_tree_does_not_depend_on_the_native_calls(monkeypatch, source, vertices, rebuild):
    """The same seed grows the same tree with the compiled loop and the Python one.

    The KD-tree is rebuilt every ``rebuild`` vertices here, so the compiled loop also returns
    to Python in the middle of sample blocks and starts again from re-queried KD answers;
    progress is reported at the same counts. On the UR5 (meshes) every edge is certified by
    the checker's per-pair certificate, compiled or from Python.
    """
    from ovf_pin.planners.rrt import nearest

    _native_or_skip()
    monkeypatch.setattr(nearest, "_REBUILD_EVERY", rebuild)
    scenario = load_scenario(source)
    reports: dict[str, list[int]] = {"compiled": [], "python": []}
    fast = make_planner("rrt", scenario, vertices=vertices, seed=2, goal_bias=0.0)
    assert fast._kernel()._calls is not None
    compiled = fast.build(progress=reports["compiled"].append)
    monkeypatch.setenv("OVF_PIN_NATIVE", "0")
    monkeypatch.setattr(_native, "_CACHE", {})
    slow = make_planner("rrt", scenario, vertices=vertices, seed=2, goal_bias=0.0)
    assert slow._kernel()._calls is None
    python = slow.build(progress=reports["python"].append)
    assert reports["compiled"] == reports["python"] == list(range(1000, vertices, 1000))
    assert (compiled.samples, compiled.rejected) == (python.samples, python.rejected)
    assert compiled.rejected > 0
    for name in ("parent", "joints", "q", "ee", "cost"):
        assert np.array_equal(getattr(compiled, name), getattr(python, name)), name


def test_rrt_calls_reject_a_model_they_cannot_drive():
    """A continuous joint (2 coordinates, 1 velocity) after the base: a clear ValueError."""
    module = _native_or_skip()
    model = pin.Model()
    base = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(base, pin.Inertia.Random(), pin.SE3.Identity())
    arm = model.addJoint(base, pin.JointModelRUBZ(), pin.SE3.Identity(), "arm")
    model.appendBodyToJoint(arm, pin.Inertia.Random(), pin.SE3.Identity())
    gmodel = pin.GeometryModel()
    with pytest.raises(ValueError, match="as many coordinates as velocities"):
        module.RrtCalls(
            model, model.createData(), model.createData(), gmodel, pin.GeometryData(gmodel)
        )
