"""Cost of the collision checks on real arms: meshes vs convex hulls, and the planners' calls.

For the UR5 and the Panda (fingers locked) mounted on a 150 kg satellite among three boxes, in
``urdf`` mode with convex hulls (the default) and with the triangle meshes, and for the
paper's planar 2-DoF case 1 (segments): the median time of one ``pin.computeDistances`` over
every pair, of ``clearance_and_witness`` (what RRT calls per sub-step), of ``proximities``
(per field step) and of ``motion_bound``; and how tight the motion bound is (largest sampled
vertex displacement / bound) on small random motions.

    python benchmarks/bench_geometry.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np
import pinocchio as pin

from ovf_pin import load_scenario
from ovf_pin.geometry import CollisionChecker
from ovf_pin.mounting import Satellite, mount_arm
from ovf_pin.obstacles import Box

BOXES = [
    Box.spatial([0.7, 0.0, 0.9], [0.1, 0.3, 0.3]),
    Box.spatial([-0.5, 0.5, 1.0], [0.2, 0.2, 0.4]),
    Box.spatial([0.0, -0.7, 0.7], [0.3, 0.1, 0.3]),
]


def median_us(fn, configs, repeats: int) -> float:
    """Median over ``repeats`` rounds of the mean time per call [us] over ``configs``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for q in configs:
            fn(q)
        times.append((time.perf_counter() - start) / len(configs))
    return 1e6 * statistics.median(times)


def configs_for(robot, rng, n: int = 20) -> list[np.ndarray]:
    lo = np.maximum(robot.lower_limits, -np.pi)
    hi = np.minimum(robot.upper_limits, np.pi)
    out = []
    for _ in range(n):
        q = robot.configuration(
            [0, 0, 0, 0, 0, 0, 1] if robot.dim == 3 else [0, 0, 0], rng.uniform(lo, hi)
        )
        out.append(q)
    return out


def report(name: str, checker: CollisionChecker, repeats: int, rng) -> dict[str, float]:
    robot = checker.robot
    qs = configs_for(robot, rng)
    model, data = robot.model, robot.model.createData()
    gm = checker.geometry_model
    gd = pin.GeometryData(gm)
    row = {
        "pairs": float(len(gm.collisionPairs)),
        "computeDistances": median_us(
            lambda q: pin.computeDistances(model, data, gm, gd, q), qs, repeats
        ),
        "clearance_and_witness": median_us(checker.clearance_and_witness, qs, repeats),
        "proximities": median_us(checker._proximities, qs, repeats),
    }
    w = [checker.clearance_and_witness(q)[1] for q in qs]
    pairs = list(itertools.pairwise(w))
    start = time.perf_counter()
    for _ in range(repeats):
        for a, b in pairs:
            checker.motion_bound(a, b)
    row["motion_bound"] = 1e6 * (time.perf_counter() - start) / (repeats * len(pairs))
    print(
        f"{name:28s} pairs {int(row['pairs']):4d}"
        f"  computeDistances {row['computeDistances']:9.1f} us"
        f"  clearance_and_witness {row['clearance_and_witness']:9.1f} us"
        f"  proximities {row['proximities']:9.1f} us  motion_bound {row['motion_bound']:6.1f} us"
    )
    return row


def tightness(checker: CollisionChecker, rng, n: int = 50) -> float:
    """Median over small random motions of (largest vertex displacement) / (body bound)."""
    robot = checker.robot
    objs = [o for o in robot.collision_model.geometryObjects if o.parentJoint >= 2]
    body = {j: b for b, j in enumerate(checker.body_joints)}
    ratios = []
    for q in configs_for(robot, rng, n):
        qb = pin.integrate(robot.model, q, 0.02 * rng.normal(size=robot.nv))
        _, wa = checker.clearance_and_witness(q)
        _, wb = checker.clearance_and_witness(qb)
        bounds = checker.body_motion_bounds(wa, wb)
        da, db = robot.model.createData(), robot.model.createData()
        pin.forwardKinematics(robot.model, da, q)
        pin.forwardKinematics(robot.model, db, qb)
        for o in objs:
            if not hasattr(o.geometry, "vertices"):
                continue
            v = np.array(o.geometry.vertices())
            pa, pb = da.oMi[o.parentJoint] * o.placement, db.oMi[o.parentJoint] * o.placement
            moved = np.linalg.norm(
                (v @ pb.rotation.T + pb.translation) - (v @ pa.rotation.T + pa.translation), axis=1
            ).max()
            ratios.append(moved / bounds[body[o.parentJoint]])
    return float(np.median(ratios))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    sat = Satellite(150.0, (0.8, 0.8, 0.8))
    for arm in ("ur5", "panda"):
        robot = mount_arm(arm, sat, mount_xyz=(0.0, 0.0, 0.4))
        hull = report(
            f"{arm} urdf, convex hulls", CollisionChecker(robot, BOXES, 0.02), args.repeats, rng
        )
        mesh = report(
            f"{arm} urdf, meshes",
            CollisionChecker(robot, BOXES, 0.02, convex_hulls=False),
            max(1, args.repeats // 25),
            rng,
        )
        print(
            f"{'':28s} hulls are {mesh['computeDistances'] / hull['computeDistances']:.0f}x faster"
            f" per computeDistances; motion bound tightness (median sampled/bound) "
            f"{tightness(CollisionChecker(robot, BOXES, 0.02), rng):.2f}"
        )
        caps = mount_arm(
            arm, sat, mount_xyz=(0.0, 0.0, 0.4), collision="capsules", capsule_radius=0.05
        )
        report(f"{arm} capsules r=0.05", CollisionChecker(caps, BOXES, 0.02), args.repeats, rng)
    case1 = load_scenario("case1")
    report("case1 planar segments", case1.checker, args.repeats, rng)


if __name__ == "__main__":
    main()
