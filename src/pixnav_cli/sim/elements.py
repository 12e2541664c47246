"""The elements a house is made of: rooms, doorways, walls, objects and their primitives, decoration,
surface materials and light. Plain records, no behaviour beyond geometry queries; :mod:`pixnav_cli.sim.house`
holds the :class:`~pixnav_cli.sim.house.House` that gathers them.

Geometry conventions: metres, z up, floor at z = 0. A room is an axis-aligned rectangle whose edges are the
*centre lines* of its walls; every room owns the inner half (``wall_thickness_m / 2``) of each wall, so two
neighbouring rooms each show their own paint on their side of a shared wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROOM_TYPES: tuple[str, ...] = ("bedroom", "bathroom", "kitchen", "living_room", "dining_room", "office", "corridor")

WALL_THICKNESS_M = 0.1
DOOR_HEIGHT_M = 2.05


@dataclass(frozen=True)
class Room:
    id: int
    type: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def center(self) -> np.ndarray:
        return np.array([(self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2])

    @property
    def size(self) -> tuple[float, float]:
        return (self.x1 - self.x0, self.y1 - self.y0)

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return self.x0 + margin <= x <= self.x1 - margin and self.y0 + margin <= y <= self.y1 - margin

    def interior(self, wall_thickness: float = WALL_THICKNESS_M) -> tuple[float, float, float, float]:
        """The floor rectangle inside the walls: (x0, y0, x1, y1)."""
        h = wall_thickness / 2
        return (self.x0 + h, self.y0 + h, self.x1 - h, self.y1 - h)

    def polygon(self) -> list[list[float]]:
        """Counter-clockwise corners on the wall centre lines."""
        return [[self.x0, self.y0], [self.x1, self.y0], [self.x1, self.y1], [self.x0, self.y1]]


@dataclass(frozen=True)
class Door:
    """A doorway (an opening, no door leaf) on the centre line shared by two rooms."""

    id: int
    room_a: int
    room_b: int
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def axis(self) -> str:
        """'x' if the opening runs along x (the wall is horizontal), else 'y'."""
        return "x" if abs(self.x1 - self.x0) > abs(self.y1 - self.y0) else "y"

    @property
    def center(self) -> np.ndarray:
        return np.array([(self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2])

    @property
    def width(self) -> float:
        return max(abs(self.x1 - self.x0), abs(self.y1 - self.y0))


@dataclass(frozen=True)
class Wall:
    """An axis-aligned wall box owned by one room: footprint (x0, y0)-(x1, y1), from z0 up to z1.

    Lintels over doorways are walls with z0 = the door height; they do not block the agent."""

    room_id: int
    x0: float
    y0: float
    x1: float
    y1: float
    z0: float
    z1: float


@dataclass(frozen=True)
class Part:
    """One primitive of an object, in world coordinates.

    shape 'box': ``size`` = half extents (x, y, z) in the part frame (rotated by ``yaw`` about z);
    'cylinder': ``size`` = (radius, radius, half height), axis along z; 'sphere': (radius, radius, radius).
    ``rgba`` floats in [0, 1]."""

    shape: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    rgba: tuple[float, float, float, float]


@dataclass(eq=False)
class SceneObject:
    id: int  # instance id, >= 1
    category: str
    room_id: int
    bbox_min: np.ndarray  # (3,) world axis-aligned box
    bbox_max: np.ndarray  # (3,)
    yaw: float  # radians; the object's front faces (-sin yaw, cos yaw)
    parts: list[Part]
    misplaced: bool = False  # placed outside its usual room type (commonsense noise)

    @property
    def center(self) -> np.ndarray:
        return (self.bbox_min + self.bbox_max) / 2

    def footprint(self) -> tuple[float, float, float, float]:
        return (float(self.bbox_min[0]), float(self.bbox_min[1]), float(self.bbox_max[0]), float(self.bbox_max[1]))


@dataclass(eq=False)
class Decor:
    """Decoration with no semantic category (renders as structure, never blocks): kind in window,
    painting, mirror, lamp, rug."""

    room_id: int
    kind: str
    parts: list[Part]


@dataclass(frozen=True)
class Material:
    """A procedural surface: ``kind`` in wood, tile, carpet, paint, stripes; colours RGB in [0, 1];
    ``scale_m`` is the texture's repeat period in metres."""

    kind: str
    color: tuple[float, float, float]
    color2: tuple[float, float, float]
    scale_m: float
    seed: int


@dataclass(frozen=True)
class Lighting:
    direction: tuple[float, float, float]
    color: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float


def parts_bbox(parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned box (lo, hi), each (3,), around primitives."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for p in parts:
        c, s = np.array(p.center), np.array(p.size)
        if p.shape == "box":
            cs, sn = abs(np.cos(p.yaw)), abs(np.sin(p.yaw))
            s = np.array([cs * s[0] + sn * s[1], sn * s[0] + cs * s[1], s[2]])
        lo, hi = np.minimum(lo, c - s), np.maximum(hi, c + s)
    return lo, hi


class SceneQueries:
    """What a house and a scan both answer from their `rooms` and `objects` lists (``_by_category`` is a
    dict field of each, filled on first use)."""

    rooms: list[Room]
    objects: list[SceneObject]
    _by_category: dict

    def room(self, room_id: int) -> Room:
        return self.rooms[room_id]

    def room_at(self, x: float, y: float) -> Room | None:
        """The room whose rectangle holds (x, y) (on a shared wall line: the lower id), else None."""
        for r in self.rooms:
            if r.contains(x, y):
                return r
        return None

    def objects_of(self, category: str) -> list[SceneObject]:
        if not self._by_category:
            for o in self.objects:
                self._by_category.setdefault(o.category, []).append(o)
        return list(self._by_category.get(category, []))
