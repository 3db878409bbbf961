"""Motion certificates: witnesses of configurations, bounds on how far pair distances move."""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ovf_pin.errors import GeometryError
from ovf_pin.geometry import _certificate_kernel as _kernel
from ovf_pin.model import CollisionMode

#: Factor on the chord bound of a point's motion for the arc it travels in a short motion: the
#: margin of every certified motion (RRT edges, certified field steps, shooting's samples).
ARC_MARGIN = 1.05


def _shape_points(shape: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """Points (k, 3) in the shape's frame and a swept radius r [m] that cover the shape.

    The shape lies within r of the points' convex hull, so bounding the points' motion and
    adding r bounds the motion of every point of the shape.
    """
    if isinstance(shape, coal.BVHModelBase):
        return np.array(shape.vertices(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(shape, coal.ConvexBase):
        return np.array(shape.points(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        return _corners(-h, h), 0.0
    if isinstance(shape, coal.Capsule):
        return np.array([[0.0, 0.0, -shape.halfLength], [0.0, 0.0, shape.halfLength]]), float(
            shape.radius
        )
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3)), float(shape.radius)
    shape.computeLocalAABB()  # anything else: the corners of its local bounding box
    box = shape.aabb_local
    return _corners(np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)), 0.0


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box lo..hi."""
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


@dataclass(frozen=True)
class _Sphere:
    """A bounding sphere of the geometry rigidly attached to one joint (motion certificate).

    Attributes:
        joint: Pinocchio joint index.
        center: Centre c (3,) [m] in the joint frame.
        radius: rho [m]: every point x of the geometry has |x - c| <= rho (planar: the
            in-plane part of R_0 (x - c), R_0 the joint's rotation at the neutral
            configuration, so that world rotations are Rz(phi) R_0).
        rot0_rows: The first ``dim`` rows of R_0 (dim, 3), used in the plane only.
    """

    joint: int
    center: np.ndarray
    radius: float
    rot0_rows: np.ndarray


class _MotionCertificate:
    """Motion certificates of :class:`~ovf_pin.geometry.CollisionChecker` (RRT edges)."""

    def _build_certificate(
        self,
        arm: list[pin.GeometryObject],
        fixed: list[pin.GeometryObject],
        first_fixed: int,
        attached: range = range(0),
    ) -> None:
        """Bodies, bounding spheres and body pairs for :meth:`motion_bound`.

        Body indices: links 0..n-1 (segments/capsules mode) or one sphere per joint carrying
        arm objects (URDF mode), then the sphere of the objects fixed to the satellite (joint
        1: ``fixed``, the appendages included), then the static world (bound 0).
        ``attached``: geometry indices in the obstacle range that are on the satellite.
        """
        robot = self.robot
        n = robot.n_joints
        segments_like = self.mode is not CollisionMode.URDF
        link_radius = robot.capsule_radius if self.mode is CollisionMode.CAPSULES else 0.0
        spheres: list[_Sphere] = []
        joint_body: dict[int, int] = {}
        if not segments_like:
            by_joint: dict[int, list[pin.GeometryObject]] = {}
            for obj in arm:
                by_joint.setdefault(int(obj.parentJoint), []).append(obj)
            for j in sorted(by_joint):
                joint_body[j] = len(spheres)
                spheres.append(self._sphere(j, by_joint[j]))
        if fixed:
            joint_body[1] = len(spheres)
            spheres.append(self._sphere(1, fixed))
        n_links = n if segments_like else 0
        # Blocks of the witness: one per sphere, plus one per link when capsules have a radius.
        link_blocks = segments_like and link_radius > 0.0
        self._block_joints = [s.joint for s in spheres]
        if link_blocks:
            self._block_joints += [robot.joint_id(k) for k in range(n)]
        self._n_blocks = len(self._block_joints)
        # Per block: the centre in the joint frame (links: the joint origin) and, in the plane,
        # R_0's first two rows so that R R_0^T restricted to the plane is the 2D rotation.
        centers = [s.center for s in spheres]
        rot0 = [s.rot0_rows for s in spheres]
        if link_blocks:
            link_rot0 = self._neutral_rotations([robot.joint_id(k) for k in range(n)])
            centers += [np.zeros(3)] * n
            rot0 += [r[: robot.dim] for r in link_rot0]
        dim = robot.dim
        self._legacy_bound = segments_like and not link_blocks and not fixed
        world = n_links + len(spheres)  # the static world's body index

        def body_of(index: int) -> int:
            if index >= first_fixed or index in attached:
                return n_links + joint_body[1]
            if index < len(arm):
                j = int(arm[index].parentJoint)
                return j - 2 if segments_like else n_links + joint_body[j]
            return world  # an obstacle

        def block_of(body: int) -> int | None:
            if body >= n_links:
                return body - n_links  # spheres are the first blocks
            return len(spheres) + body if link_blocks else None

        # Body pairs: (body, world) or (frame body with a block, other body). The relative
        # bound is |Δ(R_f^T (c_o - c_f))| + rho_o ||Δ(R_f^T R_o)||: the frame's radius does
        # not enter, so the larger body (the satellite) is the frame.
        keyed = []
        for p in self._gmodel.collisionPairs:
            x, y = body_of(p.first), body_of(p.second)
            if x == world or (y != world and y >= n_links > x):
                x, y = y, x  # the world second; a sphere (the satellite) frames a link
            elif y != world and x >= n_links and y >= n_links:
                if spheres[y - n_links].radius > spheres[x - n_links].radius:
                    x, y = y, x  # the bigger body frames the pair: its radius drops out
            keyed.append((x, y))
        body_pairs = sorted(set(keyed))
        index = {bp: i for i, bp in enumerate(body_pairs)}
        pair_bp = np.array([index[k] for k in keyed], dtype=np.int64)
        bp_order = np.argsort(pair_bp, kind="stable").astype(np.int64)
        self.body_pairs: tuple[tuple[int, int], ...] = tuple(
            (x, -1 if y == world else y) for x, y in body_pairs
        )
        rel = [i for i, (x, y) in enumerate(body_pairs) if y != world]
        rel_sphere = np.array([i for i in rel if body_pairs[i][1] >= n_links], np.int64)
        rel_link = np.array([i for i in rel if body_pairs[i][1] < n_links], np.int64)
        rs_frame = np.array([block_of(body_pairs[i][0]) for i in rel_sphere], np.int64)
        rs_block = np.array([block_of(body_pairs[i][1]) for i in rel_sphere], np.int64)
        rs_radius = np.array(
            [spheres[body_pairs[i][1] - n_links].radius for i in rel_sphere], dtype=float
        )
        rl_frame = np.array([block_of(body_pairs[i][0]) for i in rel_link], np.int64)
        rl_link = np.array([body_pairs[i][1] for i in rel_link], np.int64)
        n_bp = len(body_pairs)
        self._n_bp = n_bp
        self._n_pairs = len(keyed)
        # Witness rows: blocks, then the body-pair distances (dim per row), then the points.
        self._dist_row = self._n_blocks * (dim + 1)
        n_dist_rows = 0 if self._legacy_bound else -(-n_bp // dim)
        self._points_row = self._dist_row + n_dist_rows
        self.witness_shape: tuple[int, int] = (self._points_row + n + 1, dim)
        self.body_joints: tuple[int, ...] = tuple(
            [robot.joint_id(k) for k in range(n_links)] + [s.joint for s in spheres]
        )
        ints = np.int64
        sizes = [dim, n, n_links, len(spheres), self._n_blocks, self._n_pairs, n_bp]
        self._layout = _kernel.WitnessLayout(
            sizes=np.array([*sizes, self._dist_row, self._points_row], dtype=ints),
            link_radius=float(link_radius),
            block_centers=np.array(centers, dtype=float).reshape(-1, 3),
            block_rot0_t=np.array([r.T for r in rot0], dtype=float).reshape(-1, 3, dim),
            sphere_radii=np.array([s.radius for s in spheres], dtype=float),
            bp_order=bp_order,
            bp_starts=np.searchsorted(pair_bp[bp_order], np.arange(n_bp)).astype(ints),
            bp_a=np.array([x for x, _ in body_pairs], dtype=ints),
            bp_b=np.array([y for _, y in body_pairs], dtype=ints),
            rs_pair=rel_sphere,
            rs_frame=rs_frame,
            rs_block=rs_block,
            rs_radius=rs_radius,
            rl_pair=rel_link,
            rl_frame=rl_frame,
            rl_link=rl_link,
        )

    def _sphere(self, joint: int, objects: list[pin.GeometryObject]) -> _Sphere:
        """Bounding sphere of objects on one joint, in that joint's frame."""
        pts, swept = [], []
        for obj in objects:
            local, r = _shape_points(obj.geometry)
            place = obj.placement
            pts.append(local @ place.rotation.T + place.translation)
            swept.append(np.full(len(local), r))
        p = np.vstack(pts)
        r = np.concatenate(swept)
        center = 0.5 * (p.min(axis=0) + p.max(axis=0))
        (rot0,) = self._neutral_rotations([joint])
        dim = self.robot.dim
        offsets = (p - center) @ rot0.T  # R_0 (x - c), rows
        radius = float(np.max(np.linalg.norm(offsets[:, :dim], axis=1) + r))
        return _Sphere(joint, center, radius, rot0[:dim].copy())

    def clearance_and_points(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest distance over every pair [m] and the link end points (n+1, dim) at ``q``.

        One distance pass for motion certification (RRT): no input checks, ``q`` must be a
        valid (nq,) array. Points are the joints P_1..P_n and the end effector, world frame.
        Only a valid certificate in ``SEGMENTS`` mode without a satellite; use
        :meth:`clearance_and_witness` with :meth:`motion_bound` in general.
        """
        self._compute(q)
        clearance = min((r.min_distance for r in self._results), default=float("inf"))
        return float(clearance), self.robot._points_from(self._data)

    def clearance_and_witness(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest distance over every pair [m] and the motion witness W at ``q``.

        W (``witness_shape``: (rows, dim)) holds, per body that needs it, its bounding-sphere
        centre (world) and its rotation (dim rows), then the smallest distance of each body
        pair, then the link end points P_1..P_n, P_ee as its LAST n+1 rows (so ``W[-1]`` is
        P_ee); the layout is that of :mod:`ovf_pin.geometry._certificate_kernel`. In
        ``SEGMENTS`` mode without a satellite W is exactly the end points of
        :meth:`clearance_and_points`. No input checks: ``q`` must be a valid (nq,) array.
        """
        self._compute(q)
        if self._legacy_bound:  # the paper's: clearance and link end points, as RRT had them
            clearance = min((r.min_distance for r in self._results), default=float("inf"))
            return float(clearance), self.robot._points_from(self._data)
        return self._witness_from(self._data, self._results)

    def _witness_from(self, data: pin.Data, results: list) -> tuple[float, np.ndarray]:
        """(clearance [m], W) of the configuration a distance pass placed in ``data``.

        Args:
            data: The ``pin.Data`` of that ``pin.computeDistances`` call (its placements).
            results: Its ``GeometryData.distanceResults`` (one per collision pair).
        """
        w = np.empty(self.witness_shape)
        clearance = _kernel.fill_witness(w, self._raw_witness(data, results), self._layout)
        return float(clearance), w

    def _raw_witness(self, data: pin.Data, results: list) -> np.ndarray:
        """The raw data of :func:`~ovf_pin.geometry._certificate_kernel.fill_witness` (flat).

        What ``RrtCalls.witness`` (``ovf_pin/_native/batch.cpp``) writes after its distance
        pass, through the bindings: pair distances, block placements, link end points.
        """
        oMi = data.oMi
        blocks, points, ee_joint, ee_local = self.witness_joints
        return np.concatenate(
            [
                np.fromiter((r.min_distance for r in results), float, self._n_pairs),
                *(oMi[j].homogeneous.reshape(-1) for j in blocks),
                *(oMi[j].translation for j in points),
                oMi[ee_joint].act(ee_local),
            ]
        )

    @property
    def witness_joints(self) -> tuple[list[int], list[int], int, np.ndarray]:
        """The joints whose placements make a witness (``RrtCalls.set_witness``'s arguments).

        (the Pinocchio joints of the blocks; of the link end points P_1..P_n; the end
        effector's joint; P_ee (3,) [m] in that joint's frame).
        """
        robot = self.robot
        return (
            list(self._block_joints),
            list(robot._joint_ids),
            int(robot._ee_joint),
            np.asarray(robot._ee_local, dtype=float),
        )

    def _neutral_rotations(self, joints: list[int]) -> list[np.ndarray]:
        """World rotations (3, 3) of the given joints at the neutral configuration."""
        data = self.robot.model.createData()
        pin.forwardKinematics(self.robot.model, data, pin.neutral(self.robot.model))
        return [data.oMi[j].rotation.copy() for j in joints]

    def body_motion_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body, an upper bound [m] on the displacement of any of its points, a -> b.

        Bodies (``body_joints`` gives their Pinocchio joints): the links in ``SEGMENTS`` and
        ``CAPSULES`` modes, else one per joint with arm geometry; then the objects fixed to
        the satellite, if any. A point x = c + R u of a body with bounding sphere (c, rho)
        moves by |Δx| <= |Δc| + ||ΔR||_2 rho, and for a difference of two rotations
        ||ΔR||_2 = ||ΔR||_F / sqrt(2) exactly (R_a^T R_b - I has singular values
        2 sin(θ/2), 2 sin(θ/2), 0). A segment's points are convex combinations of its end
        points, so they move at most max(|ΔP_k|, |ΔP_k+1|); a capsule adds r ||ΔR||_2.

        Args:
            w_a: Witness at the first configuration (``witness_shape``).
            w_b: Witness at the second configuration.

        Returns:
            Bounds (n_bodies,) [m]. The displacement between the two configurations only:
            along a path between them, bound each sub-step (as RRT does with its arc margin).
        """
        w_a, w_b = _witnesses(w_a, w_b)
        return _kernel.body_motion_bounds(w_a, w_b, self._layout)[:-1]

    def pair_motion_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body pair (``body_pairs``), a bound [m] on the change of its distance, a -> b.

        A body against the world (obstacles): the body's bound (:meth:`body_motion_bounds`).
        Two bodies: the smaller of the sum of both bounds and the motion of the second body
        seen from the first one's frame, |Δ(R_a^T (c_b - c_a))| + rho_b ||Δ(R_a^T R_b)||_2
        (link: its end points in that frame, plus r ||Δ(R_a^T R_b)||_2): their distance depends
        on their relative pose alone, so the reaction of the satellite, which turns both, does
        not count.

        Returns:
            Bounds (len(body_pairs),) [m].
        """
        w_a, w_b = _witnesses(w_a, w_b)
        return _kernel.pair_motion_bounds(w_a, w_b, self._layout)

    def _relative_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body pair, the motion [m] of the second body's points in the first's frame.

        ``inf`` for pairs with the world. Unlike the distance bound, this also bounds the
        displacement of each point in that frame (what the tests sample).
        """
        w_a, w_b = _witnesses(w_a, w_b)
        return _kernel.relative_bounds(w_a, w_b, self._layout)

    def pair_distances(self, w: np.ndarray) -> np.ndarray:
        """Per body pair (``body_pairs``), its smallest signed distance [m] stored in ``w``."""
        if self._legacy_bound:
            raise GeometryError(
                "segments without a satellite keep the paper's witness (the link end points) "
                "without pair distances; use the clearance"
            )
        return w[self._dist_row : self._points_row].reshape(-1)[: self._n_bp]

    def motion_bound(self, w_a: np.ndarray, w_b: np.ndarray) -> float:
        """Upper bound [m] on the change of any checked pair's distance between two witnesses.

        The largest of :meth:`pair_motion_bounds` (obstacles do not move; a self or satellite
        pair counts the relative motion of its bodies). If ``motion_bound(w_a, w_b) < clear_a
        + clear_b`` (both from :meth:`clearance_and_witness`), no pair can reach contact on a
        motion from a to b along which every point moves by at most that bound (RRT adds an
        arc margin). :meth:`certifies` is the sharper per-pair form of that test. In
        ``SEGMENTS`` mode without a satellite it is the largest displacement of a link end
        point, the same float as RRT's point certificate.
        """
        if self._legacy_bound:
            d = w_b - w_a
            return float(math.sqrt(np.max(np.einsum("ij,ij->i", d, d))))
        if self._n_bp == 0:
            return 0.0
        return float(np.max(self.pair_motion_bounds(w_a, w_b)))

    def certifies(
        self,
        clear_a: float,
        w_a: np.ndarray,
        clear_b: float,
        w_b: np.ndarray,
        margin: float = 1.0,
    ) -> bool:
        """Whether the motion a -> b is certified collision-free, pair by pair.

        For every body pair p: ``margin * bound_p < d_p(a) + d_p(b)``, with bound_p from
        :meth:`pair_motion_bounds` and d_p the pair's distances stored in the witnesses. Along
        a motion on which every point travels at most ``margin`` times its chord bound, the
        distance of p at any instant is >= (d_p(a) + d_p(b) - margin bound_p) / 2 > 0. It
        certifies at least every motion that ``margin * motion_bound < clear_a + clear_b``
        does; in ``SEGMENTS`` mode without a satellite it is exactly that test (the paper's
        RRT, bitwise).

        Args:
            clear_a: Clearance [m] at a (from :meth:`clearance_and_witness`).
            w_a: Witness at a.
            clear_b: Clearance [m] at b.
            w_b: Witness at b.
            margin: Factor >= 1 on the chord bounds for the arc travelled (:data:`ARC_MARGIN`).
        """
        if self._legacy_bound:
            return margin * self.motion_bound(w_a, w_b) < clear_a + clear_b
        w_a, w_b = _witnesses(w_a, w_b)
        return bool(_kernel.certifies(w_a, w_b, float(margin), self._layout))


def _witnesses(w_a: np.ndarray, w_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both witnesses as C-contiguous float64 arrays (what the compiled bounds take)."""
    return np.ascontiguousarray(w_a, dtype=float), np.ascontiguousarray(w_b, dtype=float)
