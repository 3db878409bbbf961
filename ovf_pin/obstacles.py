"""Box obstacles, planar or spatial, and their safe zones.

A planar obstacle is the rectangle of the paper (Section 3.1): centre P_Γ, width w along its
local x axis, height h along its local y axis, turned by α about the world z axis. A spatial
obstacle is an oriented box. Both are exact geometric sets; :mod:`ovf_pin.geometry` turns them
into Coal shapes.

Safe zone (Section 4.3: "the dimensions of each obstacle are increased by z_Γ"): the enlarged
obstacle has every side length increased by z_Γ, i.e. each face moves out by z_Γ / 2. This is
the reading that reproduces the paper's case-1 result; growing each face by z_Γ makes that case
collide.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ovf_pin._validation import as_nonnegative, as_vector
from ovf_pin.errors import GeometryError

__all__ = ["Box", "rotation_2d", "segment_meets_box"]


def rotation_2d(angle: float) -> np.ndarray:
    """Rotation matrix (2, 2) of ``angle`` [rad] about z: T_γ of eq. (28)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


_EYE = {2: np.eye(2), 3: np.eye(3)}


def _det(r: np.ndarray) -> float:
    """Determinant of a 2x2 or 3x3 matrix (its sign tells a proper rotation)."""
    if r.shape[0] == 2:
        return float(r[0, 0] * r[1, 1] - r[0, 1] * r[1, 0])
    (a, b, c), (d, e, f), (g, h, i) = r.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def segment_meets_box(
    a: tuple[float, ...] | list[float], b: tuple[float, ...] | list[float], half: Sequence[float]
) -> bool:
    """Whether the closed segment a -> b meets the closed box |x_k| <= half_k (box frame).

    Exact slab test (Liang-Barsky clipping) on plain floats, any dimension.
    """
    t0, t1 = 0.0, 1.0
    for ak, bk, h in zip(a, b, half, strict=True):
        dk = bk - ak
        if abs(dk) < 1e-15:
            if abs(ak) > h:
                return False
            continue
        ta = (-h - ak) / dk
        tb = (h - ak) / dk
        if ta > tb:
            ta, tb = tb, ta
        if ta > t0:
            t0 = ta
        if tb < t1:
            t1 = tb
        if t0 > t1:
            return False
    return True


@dataclass(frozen=True, eq=False)
class Box:
    """A box obstacle in the world frame.

    Build one with :meth:`planar` or :meth:`spatial`.

    Attributes:
        center: Geometric centre (dim,) [m], world frame.
        size: Full side lengths (dim,) [m] along the box's own axes (planar: w, h).
        rotation: Rotation (dim, dim) from the box frame to the world frame.
        name: Optional label used in messages and plots.
    """

    center: np.ndarray
    size: np.ndarray
    rotation: np.ndarray
    name: str = ""
    _half: np.ndarray = field(init=False, repr=False, compare=False)
    _half_list: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        center = np.array(self.center, dtype=float)
        size = np.array(self.size, dtype=float)
        rot = np.array(self.rotation, dtype=float)
        dim = center.shape[0] if center.ndim == 1 else -1
        if dim not in (2, 3) or size.shape != (dim,) or rot.shape != (dim, dim):
            raise GeometryError(
                f"box {self.name!r}: center, size and rotation must be (2,), (2,), (2, 2) or "
                f"(3,), (3,), (3, 3); got {center.shape}, {size.shape}, {rot.shape}"
            )
        if not (np.all(np.isfinite(center)) and np.all(np.isfinite(size))):
            raise GeometryError(f"box {self.name!r}: center and size must be finite")
        if np.any(size <= 0.0):
            raise GeometryError(
                f"box {self.name!r}: side lengths must be positive, got {size.tolist()} [m]"
            )
        # |R^T R - I| <= 1e-9 elementwise (np.allclose with rtol = 0, several times cheaper:
        # scenarios with 10 000 obstacles build 20 000 boxes).
        if not np.all(np.isfinite(rot)) or float(np.abs(rot.T @ rot - _EYE[dim]).max()) > 1e-9:
            raise GeometryError(f"box {self.name!r}: rotation must be an orthonormal matrix")
        if _det(rot) < 0.0:
            raise GeometryError(f"box {self.name!r}: rotation must be proper (det = +1)")
        for arr in (center, size, rot):
            arr.setflags(write=False)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "_half", 0.5 * size)
        object.__setattr__(self, "_half_list", (0.5 * size).tolist())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Box):
            return NotImplemented
        return (
            self.name == other.name
            and np.array_equal(self.center, other.center)
            and np.array_equal(self.size, other.size)
            and np.array_equal(self.rotation, other.rotation)
        )

    def __hash__(self) -> int:
        return hash(
            (self.name, self.center.tobytes(), self.size.tobytes(), self.rotation.tobytes())
        )

    @classmethod
    def planar(
        cls, center: np.ndarray, width: float, height: float, angle: float = 0.0, name: str = ""
    ) -> Box:
        """A rectangle in the world XY plane.

        Args:
            center: (x, y) of the geometric centre [m].
            width: Side length w along the rectangle's local x axis [m].
            height: Side length h along its local y axis [m].
            angle: Orientation α of the local x axis from the world x axis [rad].
            name: Optional label.
        """
        c = as_vector(center, 2, f"box {name!r} center", error=GeometryError)
        try:
            a = float(angle)
        except (TypeError, ValueError) as exc:
            raise GeometryError(f"box {name!r}: angle must be a number [rad]") from exc
        if not np.isfinite(a):
            raise GeometryError(f"box {name!r}: angle must be finite")
        return cls(c, np.array([width, height], dtype=float), rotation_2d(a), name)

    @classmethod
    def spatial(
        cls,
        center: np.ndarray,
        size: np.ndarray,
        rotation: np.ndarray | None = None,
        name: str = "",
    ) -> Box:
        """An oriented box in 3D.

        Args:
            center: (x, y, z) of the geometric centre [m].
            size: Full side lengths (3,) [m].
            rotation: Box-to-world rotation (3, 3); identity if omitted.
            name: Optional label.
        """
        c = as_vector(center, 3, f"box {name!r} center", error=GeometryError)
        s = as_vector(size, 3, f"box {name!r} size", error=GeometryError)
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        return cls(c, s, rot, name)

    @property
    def dim(self) -> int:
        """2 for a planar rectangle, 3 for a spatial box."""
        return self.center.shape[0]

    @property
    def angle(self) -> float:
        """Orientation α [rad] of a planar rectangle."""
        if self.dim != 2:
            raise GeometryError("angle is defined for planar boxes only; use .rotation")
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))

    @property
    def half_size(self) -> np.ndarray:
        """Half side lengths (dim,) [m]."""
        return self._half

    def enlarged(self, safe_zone: float) -> Box:
        """The virtual obstacle with each side length increased by ``safe_zone`` [m]."""
        z = as_nonnegative(safe_zone, "safe zone", error=GeometryError)
        return Box(self.center, self.size + z, self.rotation, self.name)

    def to_local(self, point: np.ndarray) -> np.ndarray:
        """Coordinates (dim,) of a world point in the box frame [m]."""
        return self.rotation.T @ (np.asarray(point, dtype=float) - self.center)

    def contains(self, point: np.ndarray) -> bool:
        """Whether a world point lies in the closed box."""
        p = np.asarray(point, dtype=float)
        if p.shape != (self.dim,):
            raise GeometryError(f"point must have shape ({self.dim},), got {p.shape}")
        return bool(np.all(np.abs(self.to_local(p)) <= self._half))

    def distance_to(self, point: np.ndarray) -> tuple[float, np.ndarray]:
        """Distance [m] from a world point to the closed box (0 inside), and the closest point.

        Returns:
            (d, P_D): P_D (dim,) is the point of the box nearest to ``point``, world frame.
        """
        p = as_vector(point, self.dim, "point", error=GeometryError)
        local = self.rotation.T @ (p - self.center)
        closest = np.clip(local, -self._half, self._half)
        return float(np.linalg.norm(local - closest)), self.rotation @ closest + self.center

    def intersects_segment(self, p0: np.ndarray, p1: np.ndarray) -> bool:
        """Whether the closed segment p0 -> p1 (world, (dim,) each) meets the closed box.

        Exact slab test in the box frame (Liang-Barsky clipping).

        Raises:
            GeometryError: If an end point has the wrong shape or is not finite.
        """
        a = as_vector(p0, self.dim, "segment start", error=GeometryError)
        b = as_vector(p1, self.dim, "segment end", error=GeometryError)
        return self._intersects_segment(a, b)

    def _intersects_segment(self, p0: np.ndarray, p1: np.ndarray) -> bool:
        """:meth:`intersects_segment` without input checks (finite (dim,) arrays only)."""
        a = self.rotation.T @ (p0 - self.center)
        b = self.rotation.T @ (p1 - self.center)
        return segment_meets_box(a.tolist(), b.tolist(), self._half_list)

    def corners(self) -> np.ndarray:
        """World corners: (4, 2) counter-clockwise for a rectangle, (8, 3) for a box [m]."""
        h = self._half
        if self.dim == 2:
            local = np.array([[-h[0], -h[1]], [h[0], -h[1]], [h[0], h[1]], [-h[0], h[1]]])
        else:
            signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            local = signs * h
        return local @ self.rotation.T + self.center
