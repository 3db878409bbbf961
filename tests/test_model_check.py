"""Model validation (:mod:`ovf_pin.model_check`): the URDF before Pinocchio, the model after.

Each rule is exercised by a one-attribute edit of the bundled planar_2dof.urdf; every
bundled URDF passes both checks.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin.errors import ModelError
from ovf_pin.model_check import check_model, check_urdf_file, check_urdf_text

ROOT = Path(__file__).resolve().parent.parent
URDFS = sorted((ROOT / "urdf").glob("*.urdf"))
TEXT = (ROOT / "urdf" / "planar_2dof.urdf").read_text(encoding="utf-8")
LIMIT2 = '<limit lower="-2.9670597283903604" upper="2.9670597283903604"'


def edited(old: str, new: str) -> str:
    assert TEXT.count(old) == 1, old
    return TEXT.replace(old, new)


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.name)
def test_bundled_urdfs_pass_both_checks(path):
    """The URDFs shipped with ovf_pin are valid trees with physical inertias."""
    check_urdf_file(path)
    check_model(pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()), str(path))


EDITS = {
    "xml": (TEXT[:200], "cannot parse URDF"),
    "root_element": (TEXT.replace("<robot ", "<robt ").replace("</robot>", "</robt>"), "<robt>"),
    "unknown_parent": (edited('<parent link="link1"/>', '<parent link="arm"/>'), "'arm'"),
    "self_joint": (edited('<child link="link2"/>', '<child link="link1"/>'), "to itself"),
    "two_roots": (edited("</robot>", '<link name="loose"/></robot>'), "2 root links"),
    "duplicate_link": (edited('<link name="end_effector"/>', '<link name="link2"/>'), "twice"),
    "mass_word": (edited('<mass value="4.5"/>', '<mass value="heavy"/>'), "link 'link1'"),
    "mass_inf": (edited('<mass value="4.5"/>', '<mass value="1e400"/>'), "finite"),
    "mass_missing": (edited('<mass value="4.5"/>', ""), "no <mass>"),
    "inertia_triangle": (
        edited('ixx="0.001" ixy="0" ixz="0" iyy="0.135"', 'ixx="0.001" ixy="0" ixz="0" iyy="0.01"'),
        "triangle inequality",
    ),
    "inertia_indefinite": (
        edited(
            'ixx="0.001" ixy="0" ixz="0" iyy="0.135"', 'ixx="0.001" ixy="0.1" ixz="0" iyy="0.135"'
        ),
        "negative principal moment",
    ),
    "axis_nan": (TEXT.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 nan 1"/>', 1), "joint1"),
    "axis_two_numbers": (TEXT.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', 1), "3 numbers"),
    "limits_reversed": (edited(LIMIT2, '<limit lower="1" upper="-1"'), "lower exceeds upper"),
    "limit_missing": (re.sub(r"<limit [^>]*lower=\"-2.96[^>]*/>", "", TEXT), "needs <limit"),
    "limit_inf": (edited(LIMIT2, '<limit lower="-inf" upper="2.9"'), "finite"),
    "origin_words": (
        TEXT.replace('<origin xyz="0.4 0 0"', '<origin xyz="0.4 zero 0"', 1),
        "joint1",
    ),
    "joint_type": (edited('name="joint2" type="revolute"', 'name="joint2" type="hinge"'), "hinge"),
    "mimic": (
        edited(
            '<axis xyz="0 0 1"/>\n    ' + LIMIT2,
            '<mimic joint="ghost"/><axis xyz="0 0 1"/>' + LIMIT2,
        ),
        "ghost",
    ),
    "box_size": (edited('<box size="0.433 0.433 0.1"/>', '<box size="0.433 0 0.1"/>'), "positive"),
}


@pytest.mark.parametrize("name", sorted(EDITS))
def test_urdf_rule_violations_name_the_place(name):
    """Each broken rule raises ModelError naming the source and what is wrong."""
    text, needle = EDITS[name]
    with pytest.raises(ModelError, match=re.escape(needle)) as info:
        check_urdf_text(text, "arm.urdf")
    assert str(info.value).startswith(("arm.urdf", "cannot parse URDF arm.urdf"))


def test_cycle_is_refused_before_pinocchio():
    """link1 -> link2 -> link1 beside the satellite: a cycle, no link has a second parent."""
    text = TEXT.replace(
        "</robot>",
        '<link name="a"/><link name="b"/>'
        '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
        '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>',
    )
    with pytest.raises(ModelError, match=r"cycle"):
        check_urdf_text(text, "loop.urdf")


def test_non_utf8_urdf(tmp_path):
    """A URDF that is not UTF-8 text: ModelError saying so, naming the file."""
    path = tmp_path / "latin.urdf"
    path.write_bytes(TEXT.encode().replace(b"satellite-manipulator", b"sat\xe9llite"))
    with pytest.raises(ModelError, match=r"latin\.urdf.*UTF-8"):
        check_urdf_file(path)


def _model() -> pin.Model:
    return pin.buildModelFromUrdf(str(ROOT / "urdf" / "planar_2dof.urdf"), pin.JointModelPlanar())


def test_check_model_on_models_built_in_code():
    """pin.Model objects with bad inertias or limits, or a joint moving no mass, are refused."""
    model = _model()
    check_model(model, "ok")
    bad = _model()
    bad.inertias[3] = pin.Inertia(-1.0, np.zeros(3), np.eye(3))
    with pytest.raises(ModelError, match=r"joint 'joint2'.*mass"):
        check_model(bad, "code")
    bad = _model()
    bad.inertias[3] = pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 1.0, 3.0]))
    with pytest.raises(ModelError, match="triangle inequality"):
        check_model(bad, "code")
    bad = _model()
    bad.upperPositionLimit[4] = bad.lowerPositionLimit[4] - 1.0
    with pytest.raises(ModelError, match="lower limit"):
        check_model(bad, "code")
    bad = _model()
    bad.inertias[3] = pin.Inertia.Zero()  # link2 massless: joint2 moves nothing
    with pytest.raises(ModelError, match=r"joint 'joint2': moves no mass"):
        check_model(bad, "code")


def _robots_dir() -> Path | None:
    import sys

    hits = list(
        Path(sys.prefix).glob(
            "lib/python*/site-packages/cmeel.prefix/share/example-robot-data/robots"
        )
    )
    return hits[0] if hits else None


@pytest.mark.parametrize(
    "relative",
    ["panda_description/urdf/panda.urdf", "ur_description/urdf/ur5_robot.urdf"],
)
def test_third_party_arms_pass(relative):
    """Real arm URDFs (example-robot-data) pass, massless frame links included."""
    robots = _robots_dir()
    if robots is None:
        pytest.skip("example-robot-data is not installed")
    path = robots / relative
    check_urdf_file(path)
    check_model(pin.buildModelFromUrdf(str(path)), str(path))


def test_massless_frame_link_and_triangle_switch():
    """Mass 0 with zero inertia is a frame link; mass 0 with an inertia is refused.

    The triangle inequality can be switched off for third-party URDFs.
    """
    frame = edited(
        '<link name="end_effector"/>',
        '<link name="end_effector"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0"'
        ' iyy="0" iyz="0" izz="0"/></inertial></link>',
    )
    check_urdf_text(frame)
    with pytest.raises(ModelError, match="mass is 0 kg but the inertia is not zero"):
        check_urdf_text(edited('<mass value="4.5"/>', '<mass value="0"/>'))
    flat = edited(
        'ixx="0.001" ixy="0" ixz="0" iyy="0.135"', 'ixx="0.001" ixy="0" ixz="0" iyy="0.01"'
    )
    check_urdf_text(flat, triangle=False)
