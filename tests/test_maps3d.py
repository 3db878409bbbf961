"""3D effectiveness-map pictures: box cross-sections and one panel per z level."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin import Box

pytest.importorskip("matplotlib")

from ovf_pin.viz.maps import box_section


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_section_of_upright_box_is_its_rectangle():
    """A box turned about z only: every section inside its height is the 2D rectangle."""
    rot = pin.rpy.rpyToMatrix(0.0, 0.0, 0.3)
    box = Box.spatial([0.5, -0.2, 1.0], [0.2, 0.1, 0.4], rot)
    ref = Box.planar([0.5, -0.2], 0.2, 0.1, 0.3)
    for z in (0.81, 1.0, 1.19):
        poly = box_section(box, z)
        assert poly is not None and len(poly) == 4
        assert _area(poly) == pytest.approx(0.02, rel=1e-9)  # counter-clockwise: positive
        for corner in ref.corners():
            assert np.min(np.linalg.norm(poly - corner, axis=1)) < 1e-9
    assert box_section(box, 1.21) is None
    assert box_section(box, 0.79) is None


def test_section_of_tilted_box_matches_sampling():
    """A box tilted about x and y: the section area equals a Monte-Carlo estimate of it."""
    rot = pin.rpy.rpyToMatrix(0.4, -0.3, 0.2)
    box = Box.spatial([0.0, 0.0, 0.0], [0.3, 0.2, 0.5], rot)
    poly = box_section(box, 0.05)
    assert poly is not None and len(poly) >= 4
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.5, 0.5, size=(200_000, 2))
    inside = [box.contains(np.array([x, y, 0.05])) for x, y in xy[:40_000]]
    estimate = np.mean(inside) * 1.0  # sampled square has area 1 m^2
    assert _area(poly) == pytest.approx(estimate, abs=0.006)


def test_plot_map_slices_writes_one_panel_per_z(tmp_path):
    """A 3 x 3 x 2 grid gives a PNG; statuses of each level are drawn."""
    from ovf_pin import load_scenario
    from ovf_pin.viz.maps import plot_map_slices

    sc = load_scenario("spatial_demo")
    axes = [np.linspace(0.8, 1.2, 3), np.linspace(-0.4, 0.4, 3), np.array([0.45, 0.75])]
    mesh = np.meshgrid(*axes, indexing="ij")
    points = np.stack([m.ravel(order="F") for m in mesh], axis=1)
    statuses = ["success"] * 9 + ["collision"] * 9
    path = plot_map_slices(sc, points, statuses, tmp_path / "map.png", title="t")
    assert path.stat().st_size > 10_000


def test_targets_in_the_satellite_body_are_in_pi_gamma(tmp_path):
    """A 3D map counts targets inside the satellite body (initial pose) in Π_Γ (eq. 34).

    Of two targets, one lies in the body and one 2.5 m away (free, out of reach): δ divides
    by the free one only.
    """
    from ovf_pin import TargetGrid, load_scenario
    from ovf_pin.backends import LocalBackend
    from ovf_pin.study import run_map

    sc = load_scenario("spatial_demo")
    body = sc.robot.satellite_box(sc.initial.q)
    assert body is not None
    grid = TargetGrid(np.array([0.0, 0.0, 0.0]), np.array([2.5, 0.01, 0.01]), (2, 1, 1))
    points = grid.points()
    inside = [body.contains(p) for p in points]
    assert inside == [True, False]
    summary = run_map(
        sc, "ovf", tmp_path / "m", grid=grid, backend=LocalBackend(1), progress=False, plot=False
    )
    assert summary["inside_safe_zones"] == 1 and summary["inside_obstacles"] == 1
    assert summary["status_counts"].get("target_in_obstacle", 0) >= 1
    free = 1
    assert summary["delta"] == summary["solved"] / free
