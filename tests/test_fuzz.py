"""Property-based fuzzing of the input boundary: scenario files, URDFs, meshes and SRDFs.

Random malformed scenario files (mutated values, deleted and unknown keys, raw byte damage)
and URDF fragments (mutated attributes, dropped or duplicated elements, truncation) are fed
to :func:`ovf_pin.load_scenario` and to ``ovf-pin plan``. The property: the loader either
returns a scenario or raises an :class:`~ovf_pin.errors.OvfPinError`; the CLI exits 2 with an
``ovf-pin: error:`` message when the loader refuses, and otherwise 0, 1 or 2 — never a
traceback, an internal error, or a signal (the subprocess cases check the signal).

Collision meshes of every shape class (solid, thin, flat, collinear, a point, NaN/inf) get a
convex hull or a ModelError, never a crash of qhull; SRDF pairs with arbitrary link names are
accepted only when both name links of the robot.

Plans run APF with ``k_step = 5`` so a mutated but valid scenario costs milliseconds.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ovf_pin import load_scenario
from ovf_pin.cli import main
from ovf_pin.errors import OvfPinError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
URDF_TEXT = (ROOT / "urdf" / "planar_2dof.urdf").read_text(encoding="utf-8")
CASE1_TEXT = (ROOT / "scenarios" / "case1.toml").read_text(encoding="utf-8")
CASE1 = tomllib.loads(CASE1_TEXT)
PLAN = ["--method", "apf", "--set", "k_step=5"]
FUZZ = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


# ---------------------------------------------------------------------- TOML out
def toml_value(value: Any) -> str:
    """``value`` as a TOML value (inline tables and arrays, so any nesting fits on one line)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are TOML basic-string escapes
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def toml_dump(doc: dict[str, Any]) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items())


def paths_of(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path in a parsed document (dict keys and list indices)."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        out.append((*prefix, key))
        if isinstance(value, (dict, list)):
            out.extend(paths_of(value, (*prefix, key)))
    return out


def deep_copy(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: deep_copy(v) for k, v in node.items()}
    if isinstance(node, list):
        return [deep_copy(v) for v in node]
    return node


# ---------------------------------------------------------------------- strategies
numbers = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e300, 0.5, 64, 2**63]),
)
text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=6)
scalars = st.one_of(numbers, st.booleans(), text)
plausible = st.one_of(  # near-valid values, so that some mutated scenarios load and plan
    st.floats(-2.0, 2.0),
    st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=4),
    st.sampled_from(["planar", "free_flyer", "end_effector", "link1", "robot.urdf"]),
)
junk = st.recursive(
    st.one_of(scalars, plausible),
    lambda inner: st.one_of(
        st.lists(inner, max_size=8),
        st.dictionaries(st.sampled_from(["x", "n", "urdf", "center", "k"]), inner, max_size=3),
    ),
    max_leaves=10,
)
PATHS = paths_of(CASE1)
DEEP_PATHS = [p for p in PATHS if len(p) > 1]  # inside tables: where most mistakes happen


@st.composite
def mutated_scenarios(draw) -> str:
    """case1 with 1-3 values replaced by junk, keys deleted, or unknown keys added."""
    doc = deep_copy(CASE1)
    doc["robot"]["urdf"] = "robot.urdf"
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(DEEP_PATHS) | st.sampled_from(PATHS))
        parent = doc
        try:
            for key in path[:-1]:
                parent = parent[key]
            op = draw(st.sampled_from(["set", "set", "set", "delete", "add"]))
            if op == "delete":
                del parent[path[-1]]
            elif op == "add" and isinstance(parent, dict):
                parent[draw(st.sampled_from(["extra", "n", "grid", "angle", "z"]))] = draw(junk)
            else:
                parent[path[-1]] = draw(junk)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced the path
    return toml_dump(doc)


@st.composite
def damaged_texts(draw) -> bytes:
    """case1's bytes truncated, with bytes flipped or inserted, or non-UTF-8 ones."""
    data = bytearray(CASE1_TEXT.replace("../urdf/planar_2dof.urdf", "robot.urdf").encode())
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["cut", "flip", "insert"]))
        at = draw(st.integers(0, len(data) - 1))
        if op == "cut":
            del data[at:]
            if not data:
                break
        elif op == "flip":
            data[at] = draw(st.integers(32, 126) | st.integers(0, 255))
        else:
            data[at:at] = draw(st.binary(min_size=1, max_size=6))
    return bytes(data)


ATTRIBUTES = list(re.finditer(r'(\w+)="([^"]*)"', URDF_TEXT))
ELEMENTS = list(
    re.finditer(r"<(inertial|joint|link|limit|axis|origin|mass|inertia)\b[^>]*/?>", URDF_TEXT)
)
attribute_values = st.one_of(
    st.sampled_from(
        [
            "nan",
            "inf",
            "-1",
            "0",
            "",
            "heavy",
            "1e400",
            "0 0 0",
            "1 2",
            "link1",
            "link2",
            "satellite",
            "nowhere",
            "continuous",
            "floating",
            "-1e300",
            " 1  0 0 ",
            "fixed",
        ]
    ),
    numbers.map(str),
    st.text(alphabet="0123456789.-e xyz", max_size=12),
)


@st.composite
def mutated_urdfs(draw) -> str:
    """planar_2dof.urdf with attributes replaced, elements dropped or doubled, or cut short."""
    text = URDF_TEXT
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["attr", "attr", "attr", "drop", "double", "cut"]))
        if op == "attr":
            m = draw(st.sampled_from(ATTRIBUTES))
            new = f'{m.group(1)}="{draw(attribute_values)}"'
            text = text.replace(m.group(0), new, 1)
        elif op in ("drop", "double"):
            m = draw(st.sampled_from(ELEMENTS))
            text = text.replace(m.group(0), "" if op == "drop" else m.group(0) * 2, 1)
        else:
            text = text[: draw(st.integers(0, len(text)))]
    return text


# ---------------------------------------------------------------------- the property
def check_input(folder: Path, scenario: bytes, urdf: str = URDF_TEXT) -> None:
    """The loader refuses with an OvfPinError or loads; the CLI exits 0/1/2, 2 when refused."""
    (folder / "robot.urdf").write_text(urdf, encoding="utf-8")
    path = folder / "case.toml"
    path.write_bytes(scenario)
    try:
        load_scenario(path)
        refused = False
    except OvfPinError as exc:
        assert str(exc), "an error without a message"
        refused = True
    code, err = _run_cli(["plan", str(path), *PLAN])
    event("refused by the loader" if refused else f"loaded, plan exit {code}")
    assert "Traceback" not in err and "internal error" not in err, err
    if refused:
        assert code == 2, err
        assert err.startswith("ovf-pin: error:") and len(err.strip()) > len("ovf-pin: error:")
    else:
        assert code in (0, 1, 2), err
        if code == 2:
            assert err.startswith("ovf-pin: error:")


def _run_cli(argv: list[str]) -> tuple[int, str]:
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


@FUZZ
@given(text=mutated_scenarios())
def test_fuzz_scenario_values(text):
    """Scenario files with junk values, deleted keys or unknown keys: a clear error or a plan."""
    with tempfile.TemporaryDirectory() as folder:
        check_input(Path(folder), text.encode("utf-8", errors="surrogatepass"))


@FUZZ
@given(data=damaged_texts())
def test_fuzz_scenario_bytes(data):
    """Scenario files cut short, with flipped or inserted bytes, or not UTF-8."""
    with tempfile.TemporaryDirectory() as folder:
        check_input(Path(folder), data)


@FUZZ
@given(urdf=mutated_urdfs())
def test_fuzz_urdf_fragments(urdf):
    """URDFs with mutated attributes, dropped or doubled elements, or cut short."""
    scenario = CASE1_TEXT.replace("../urdf/planar_2dof.urdf", "robot.urdf").encode()
    with tempfile.TemporaryDirectory() as folder:
        check_input(Path(folder), scenario, urdf)


# ---------------------------------------------------------------------- subprocess
LOOP = (
    '<joint name="loop" type="revolute"><parent link="link2"/><child link="satellite"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
)
SUBPROCESS_CASES = {
    "cycle_to_root": (CASE1_TEXT, URDF_TEXT.replace("</robot>", LOOP)),
    "nan_mass": (CASE1_TEXT, URDF_TEXT.replace('<mass value="4.5"/>', '<mass value="nan"/>')),
    "empty_urdf": (CASE1_TEXT, ""),
    "robot_only": (CASE1_TEXT, "<robot name='r'/>"),
    "binary_scenario": ("\x00\xff\xfe garbage", URDF_TEXT),
    "truncated_scenario": (CASE1_TEXT[:500], URDF_TEXT),
}


@pytest.mark.parametrize("case", sorted(SUBPROCESS_CASES))
def test_malformed_inputs_in_a_subprocess(tmp_path, case):
    """Exit code 2 and a message in a real process: no signal (e.g. SIGSEGV), no traceback."""
    scenario, urdf = SUBPROCESS_CASES[case]
    (tmp_path / "robot.urdf").write_text(urdf, encoding="utf-8")
    path = tmp_path / "case.toml"
    path.write_bytes(
        scenario.replace("../urdf/planar_2dof.urdf", "robot.urdf").encode("latin-1", "replace")
        if case == "binary_scenario"
        else scenario.replace("../urdf/planar_2dof.urdf", "robot.urdf").encode()
    )
    done = subprocess.run(
        [sys.executable, "-m", "ovf_pin.cli", "plan", str(path), *PLAN],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert done.stderr.startswith("ovf-pin: error:")
    assert "Traceback" not in done.stderr


# ---------------------------------------------------------------------- meshes and names
@st.composite
def hull_point_sets(draw) -> Any:
    """Point clouds (k, 3) [m]: solid, thin, lines, points, NaN/inf; 1 mm to 1 km across.

    Thin: slabs and one point off a plane, 1 to 1e-16 of the size thick.
    """
    import numpy as np

    n = draw(st.integers(1, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1.0, 1.0, (n, 3))
    kind = draw(st.sampled_from(["solid", "slab", "one_off", "line", "point", "nonfinite"]))
    thin = 10.0 ** -draw(st.integers(0, 16))
    if kind == "slab":
        points[:, 2] *= thin
    elif kind == "one_off":
        points[:, 2] = 0.0
        points[0, 2] = thin
    elif kind == "line":
        points[:, 1:] *= thin
    elif kind == "point":
        points[:] = points[0]
    elif kind == "nonfinite":
        points[draw(st.integers(0, n - 1)), draw(st.integers(0, 2))] = draw(
            st.sampled_from([math.nan, math.inf, -math.inf])
        )
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    event(kind)
    return points @ rotation.T * 10.0 ** draw(st.integers(-3, 3))


@FUZZ
@given(points=hull_point_sets())
def test_fuzz_mesh_hulls(points):
    """A collision mesh of any shape gets a convex hull or a ModelError, never a crash.

    Coal's qhull crashes the process on flat, collinear and non-finite meshes: the check in
    front of it (ovf_pin.meshes.check_hull_points) must refuse each of them.
    """
    import coal
    import numpy as np

    from ovf_pin.errors import ModelError
    from ovf_pin.geometry.shapes import _convex_hull

    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(0, len(points))
    mesh.addVertices(np.ascontiguousarray(points))
    if len(points) >= 3:
        mesh.addTriangles(np.array([[i, i + 1, i + 2] for i in range(len(points) - 2)]))
    mesh.endModel()
    try:
        hull = _convex_hull(mesh, "fuzzed mesh")
    except ModelError as exc:
        assert "fuzzed mesh" in str(exc)
        event("refused")
    else:
        assert hull.num_points >= 4
        event("hull")


LINKS = ["satellite", "link1", "link2", "end_effector"]


@FUZZ
@given(
    names=st.lists(
        st.one_of(st.sampled_from(LINKS), st.text(alphabet="abcdefgijklmn_12 ", max_size=10)),
        min_size=2,
        max_size=6,
    )
)
def test_fuzz_srdf_link_names(names):
    """SRDF pairs with any link names: accepted when both name links, else refused by name."""
    from xml.sax.saxutils import quoteattr

    from ovf_pin.errors import ModelError
    from ovf_pin.model_check import check_srdf_file

    pairs = list(zip(names[::2], names[1::2], strict=False))
    entries = "".join(
        f"<disable_collisions link1={quoteattr(a)} link2={quoteattr(b)} reason='Never'/>"
        for a, b in pairs
    )
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "robot.srdf"
        path.write_text(f"<robot name='r'>{entries}</robot>", encoding="utf-8")
        bad = [n for a, b in pairs for n in (a, b) if n not in LINKS]
        if not bad:
            check_srdf_file(path, LINKS)
            return
        with pytest.raises(ModelError) as info:
            check_srdf_file(path, LINKS)
        assert "robot.srdf" in str(info.value) and (repr(bad[0]) in str(info.value) or not bad[0])
