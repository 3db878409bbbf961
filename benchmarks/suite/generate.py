"""Generate the real-arm benchmark suite: scenario files of arms on satellites, from seeds.

Every serial arm of example-robot-data (``tests/arm_scenes.py``), mounted on the top (+z) or a
side (+x) face of a satellite of 10 to 1 000 kg (log-uniform; the cube's side grows with the
cube root of the mass), 2 to 5 boxes, a target that the arm reaches by a joint motion of norm
0.6-1.2 rad, and a box on the straight line from the hand to the target in most scenes (so
that the straight line is blocked). Scene k is a function of (seed, k) alone.

    python benchmarks/suite/generate.py [--scenes 60] [--seed 0] [--out benchmarks/suite/scenes]

The files hold absolute paths to the installed example-robot-data; regenerate them on another
machine.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "tests"))

import arm_scenes  # noqa: E402

#: Faces an arm is mounted on: name -> (mount direction in the satellite frame, mount rpy [deg]).
FACES = {
    "top": (np.array([0.0, 0.0, 1.0]), (0.0, 0.0, 0.0)),
    "side": (np.array([1.0, 0.0, 0.0]), (0.0, 90.0, 0.0)),
}


def _robot(case: arm_scenes.ArmCase, mass: float, side: float, face: str):
    from ovf_pin import FreeFloatingRobot
    from ovf_pin.mounting import Satellite

    share = arm_scenes.share_dir()
    normal, rpy = FACES[face]
    return FreeFloatingRobot.mounted(
        str(share / "example-robot-data" / "robots" / case.urdf),
        satellite=Satellite(mass, (side,) * 3),
        mount_xyz=tuple(normal * side / 2),
        mount_rpy=tuple(np.radians(rpy)),
        base="free_flyer",
        ee_frame=case.ee_frame,
        locked_joints=case.locked,
        package_dirs=[str(share)],
        collision=case.collision,
    ), normal


def scene(k: int, seed: int, folder: Path) -> Path | None:
    """Write scene k of the suite into ``folder``; ``None`` if no valid draw was found."""
    from ovf_pin import load_scenario
    from ovf_pin.errors import OvfPinError

    rng = np.random.default_rng([seed, k])
    names = sorted(arm_scenes.ARM_CASES)
    arm = names[k % len(names)]
    case = arm_scenes.ARM_CASES[arm]
    mass = float(math.exp(rng.uniform(math.log(10.0), math.log(1000.0))))
    side = float(np.clip(0.8 * (mass / 150.0) ** (1.0 / 3.0), 0.3, 1.6))
    face = "top" if rng.random() < 0.5 else "side"
    robot, normal = _robot(case, mass, side, face)
    path = folder / f"scene_{k:03d}_{arm}_{face}.toml"
    draws = arm_scenes.joint_draws(robot, rng, normal, side / 2, 400, lambda: rng.uniform(0.6, 1.2))
    for theta0, _, ee0, target in draws:
        reach = float(np.linalg.norm(target - ee0))
        if reach < 0.05:
            continue
        boxes = []
        if rng.random() < 0.8:  # block the straight line
            size = np.full(3, float(np.clip(0.3 * reach, 0.03, 0.12)))
            boxes.append((ee0 + rng.uniform(0.4, 0.6) * (target - ee0), size))
        for _ in range(int(rng.integers(2, 6)) - len(boxes)):
            centre = 0.5 * (ee0 + target) + rng.normal(scale=0.6 * reach + 0.1, size=3)
            boxes.append((centre, rng.uniform(0.03, 0.15, size=3)))
        path.write_text(
            arm_scenes.scenario_text(
                case,
                theta0,
                target,
                boxes,
                name=path.stem,
                mass=mass,
                side=side,
                mount_xyz=tuple(normal * side / 2),
                mount_rpy_deg=FACES[face][1],
            ),
            encoding="utf-8",
        )
        try:
            sc = load_scenario(path)
        except OvfPinError:
            continue  # a box touches the arm or the satellite at the start: draw again
        if sc.checker.obstacle_containing(target, enlarged=True) is not None:
            continue
        return path
    path.unlink(missing_ok=True)
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=HERE / "scenes")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for k in range(args.scenes):
        path = scene(k, args.seed, args.out)
        print(f"{k:3d} {path.name if path else 'no valid draw'}", flush=True)


if __name__ == "__main__":
    main()
