"""Placement: moving built pieces into rooms without blocking doorways or each other.

A piece (:mod:`pixnav_cli.sim.furniture`) is placed as a :class:`Member` of a group: its local frame is
rotated by ``yaw`` about z and moved to ``(cx, cy)``. Objects stand against walls with their back (-y) to
the wall, or in the free middle of a room (tables), or on top of another object (a TV on its cabinet, a
monitor on a desk).

Placement keeps doorways clear and checks on a coarse grid that every doorway of the room stays connected
and every object stays reachable by a body of radius ``_CLEARANCE_M``.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import ndimage

from pixnav_cli.sim.elements import WALL_THICKNESS_M, Door, Part, Room, SceneObject
from pixnav_cli.sim.furniture import LocalPart, Piece

_CLEARANCE_M = 0.26  # body radius used by the placement check (agent radius 0.18 + margin)
_CHECK_CELL_M = 0.1
_REACH_M = 0.6  # every object needs a reachable cell within this distance of its footprint

Rect = tuple[float, float, float, float]  # (x0, y0, x1, y1), world metres


def rotation(yaw: float) -> np.ndarray:
    """(2, 2) rotation by `yaw` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def footprint_aabb(w: float, d: float, cx: float, cy: float, yaw: float) -> Rect:
    """World axis-aligned box around a `w` x `d` footprint centred at (cx, cy), turned by `yaw`."""
    corners = np.array([[-w / 2, -d / 2], [w / 2, -d / 2], [w / 2, d / 2], [-w / 2, d / 2]]) @ rotation(yaw).T
    return (cx + corners[:, 0].min(), cy + corners[:, 1].min(), cx + corners[:, 0].max(), cy + corners[:, 1].max())


def to_world(parts: list[LocalPart], cx: float, cy: float, yaw: float, z0: float = 0.0) -> tuple[list[Part], np.ndarray, np.ndarray]:
    """World parts of a piece at pose (cx, cy, yaw) on a base at height z0, and their box (lo, hi)."""
    R = rotation(yaw)
    out, lo, hi = [], np.full(3, np.inf), np.full(3, -np.inf)
    for shape, c, s, rgba in parts:
        xy = R @ np.array(c[:2]) + (cx, cy)
        center = (float(xy[0]), float(xy[1]), float(c[2] + z0))
        out.append(Part(shape, center, tuple(float(v) for v in s), float(yaw), rgba))
        if shape == "box":
            ex = np.abs(R) @ np.array(s[:2])
        else:
            ex = np.array([s[0], s[1]])
        lo = np.minimum(lo, [xy[0] - ex[0], xy[1] - ex[1], center[2] - s[2]])
        hi = np.maximum(hi, [xy[0] + ex[0], xy[1] + ex[1], center[2] + s[2]])
    return out, lo, hi


class Member(NamedTuple):
    """One object of a group placed at once: a piece's footprint and parts at a world pose."""

    category: str
    width: float
    depth: float
    parts: list[LocalPart]
    cx: float
    cy: float
    yaw: float  # radians; the front faces (-sin yaw, cos yaw)
    z0: float = 0.0  # height of its base: 0 on the floor, the support's top for a TV on its cabinet
    on_floor: bool = True  # False: stands on another member and takes no floor space

    @classmethod
    def of(cls, category: str, piece: Piece, cx: float, cy: float, yaw: float) -> Member:
        """A piece standing on the floor at (cx, cy, yaw)."""
        return cls(category, piece.width, piece.depth, piece.parts, cx, cy, yaw)

    def footprint(self) -> Rect:
        return footprint_aabb(self.width, self.depth, self.cx, self.cy, self.yaw)


#: what may stand on a piece placed against a wall: called with that piece's member, returns more members
OnTop = Callable[[Member], list[Member]]


@dataclass
class _Placed:
    rect: Rect
    obj: SceneObject


class RoomPlacer:
    """Free-space bookkeeping for one room: doorway keep-outs, placed footprints, navigability check."""

    def __init__(self, room: Room, doors: list[Door], rng: np.random.Generator):
        self.room, self.rng = room, rng
        self.ix0, self.iy0, self.ix1, self.iy1 = room.interior(WALL_THICKNESS_M)
        self.keepout: list[Rect] = []
        self.entries: list[tuple[float, float]] = []
        for d in doors:
            if room.id not in (d.room_a, d.room_b):
                continue
            c = d.center
            half, depth = d.width / 2 + 0.15, 0.9
            if d.axis == "y":
                inward = 1.0 if abs(d.x0 - room.x0) < 1e-6 else -1.0
                x_edge = d.x0
                xs = sorted((x_edge, x_edge + inward * depth))
                self.keepout.append((xs[0], c[1] - half, xs[1], c[1] + half))
                self.entries.append((x_edge + inward * 0.45, c[1]))
            else:
                inward = 1.0 if abs(d.y0 - room.y0) < 1e-6 else -1.0
                ys = sorted((d.y0, d.y0 + inward * depth))
                self.keepout.append((c[0] - half, ys[0], c[0] + half, ys[1]))
                self.entries.append((c[0], d.y0 + inward * 0.45))
        self.placed: list[_Placed] = []
        n = _CHECK_CELL_M
        self.gx = np.arange(self.ix0 + n / 2, self.ix1, n)
        self.gy = np.arange(self.iy0 + n / 2, self.iy1, n)

    # -- geometry
    def fits(self, rect: Rect, gap: float = 0.03) -> bool:
        """Inside the room, clear of every doorway keep-out and `gap` away from every placed footprint."""
        x0, y0, x1, y1 = rect
        if x0 < self.ix0 - 1e-6 or y0 < self.iy0 - 1e-6 or x1 > self.ix1 + 1e-6 or y1 > self.iy1 + 1e-6:
            return False
        for k in self.keepout:
            if x0 < k[2] and x1 > k[0] and y0 < k[3] and y1 > k[1]:
                return False
        for p in self.placed:
            q = p.rect
            if x0 < q[2] + gap and x1 > q[0] - gap and y0 < q[3] + gap and y1 > q[1] - gap:
                return False
        return True

    def navigable(self, extra_rects=()) -> bool:
        """Doorways connected, every placed object reachable, with `extra_rects` added as obstacles."""
        rects = [p.rect for p in self.placed] + list(extra_rects)
        X, Y = np.meshgrid(self.gx, self.gy)
        blocked = np.zeros(X.shape, bool)
        for x0, y0, x1, y1 in rects:
            blocked |= (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)
        clear = ndimage.distance_transform_edt(~blocked) * _CHECK_CELL_M > _CLEARANCE_M
        wall_d = np.minimum.reduce([X - self.ix0, self.ix1 - X, Y - self.iy0, self.iy1 - Y])
        free = clear & (wall_d > _CLEARANCE_M - _CHECK_CELL_M / 2)
        labels, _ = ndimage.label(free, structure=np.ones((3, 3)))
        ids = set()
        for ex, ey in self.entries:
            j = int(np.clip(np.searchsorted(self.gx, ex) - 1, 0, len(self.gx) - 1))
            i = int(np.clip(np.searchsorted(self.gy, ey) - 1, 0, len(self.gy) - 1))
            win = labels[max(0, i - 2) : i + 3, max(0, j - 2) : j + 3]
            if not win.any():
                return False
            ids.add(int(win.max()))
        if len(ids) > 1:
            return False
        comp = labels == ids.pop() if ids else free
        for x0, y0, x1, y1 in rects:
            near = (X >= x0 - _REACH_M) & (X <= x1 + _REACH_M) & (Y >= y0 - _REACH_M) & (Y <= y1 + _REACH_M)
            if not (comp & near).any():
                return False
        return True

    # -- candidate poses
    def wall_pose(self, w: float, d: float, side: int | None = None, along: float | None = None):
        """A random pose with the object's back against a wall: (cx, cy, yaw, side)."""
        side = int(self.rng.integers(4)) if side is None else side
        # side 0: x = ix0 (faces +x), 1: x = ix1 (faces -x), 2: y = iy0 (faces +y), 3: y = iy1 (faces -y)
        if side in (0, 1):
            lo, hi = self.iy0 + w / 2, self.iy1 - w / 2
        else:
            lo, hi = self.ix0 + w / 2, self.ix1 - w / 2
        if hi < lo:
            return None
        t = self.rng.uniform(lo, hi) if along is None else float(np.clip(along, lo, hi))
        off = d / 2 + 0.01
        if side == 0:
            return (self.ix0 + off, t, -np.pi / 2, side)
        if side == 1:
            return (self.ix1 - off, t, np.pi / 2, side)
        if side == 2:
            return (t, self.iy0 + off, 0.0, side)
        return (t, self.iy1 - off, np.pi, side)

    def free_pose(self, w: float, d: float, margin: float):
        """A random centre for a `w` x `d` footprint at least `margin` from every wall: (cx, cy), or None."""
        x0, x1 = self.ix0 + margin + w / 2, self.ix1 - margin - w / 2
        y0, y1 = self.iy0 + margin + d / 2, self.iy1 - margin - d / 2
        if x1 < x0 or y1 < y0:
            return None
        return (self.rng.uniform(x0, x1), self.rng.uniform(y0, y1))

    def side_length(self, side: int) -> float:
        return (self.iy1 - self.iy0) if side in (0, 1) else (self.ix1 - self.ix0)


class Furnisher:
    """Places objects into the rooms of one house and numbers them.

    Fallbacks (a smaller piece where the usual one did not fit) and later additions draw from a second
    random stream (`extra`), so that they never shift the main stream: a house whose usual pieces all fit
    keeps exactly the layout it had before the fallback was written."""

    def __init__(self, rooms: list[Room], doors: list[Door], scene_cfg, rng: np.random.Generator,
                 extra_rng: np.random.Generator | None = None):
        self.rooms, self.rng, self.cfg = rooms, rng, scene_cfg
        self.placers = {r.id: RoomPlacer(r, doors, rng) for r in rooms}
        self.objects: list[SceneObject] = []
        self.extra_rng = extra_rng if extra_rng is not None else np.random.default_rng(0)

    @contextmanager
    def extra(self, room_id: int):
        """Draw from the extra stream inside the block."""
        pl = self.placers[room_id]
        saved = (self.rng, pl.rng)
        self.rng = pl.rng = self.extra_rng
        try:
            yield self.extra_rng
        finally:
            self.rng, pl.rng = saved

    def has(self, room_id: int, category: str) -> bool:
        return any(o.room_id == room_id and o.category == category for o in self.objects)

    def _new(self, m: Member, room_id: int, misplaced: bool = False) -> SceneObject:
        wparts, lo, hi = to_world(m.parts, m.cx, m.cy, m.yaw, m.z0)
        obj = SceneObject(len(self.objects) + 1, m.category, room_id, lo, hi, float(m.yaw), wparts, misplaced)
        self.objects.append(obj)
        return obj

    def place_group(self, room_id: int, members: list[Member], misplaced: bool = False) -> list[SceneObject] | None:
        """Place several members at once if they all fit (and the room stays navigable); else place none."""
        pl = self.placers[room_id]
        rects = []
        for m in members:
            if m.on_floor:
                r = m.footprint()
                if not pl.fits(r) or any(r[0] < q[2] and r[2] > q[0] and r[1] < q[3] and r[3] > q[1] for q in rects):
                    return None
                rects.append(r)
        if not pl.navigable(rects):
            return None
        out = []
        for m in members:
            obj = self._new(m, room_id, misplaced)
            if m.on_floor:
                pl.placed.append(_Placed(m.footprint(), obj))
            out.append(obj)
        return out

    def against_wall(self, room_id: int, category: str, builder: Callable[[np.random.Generator], Piece],
                     tries: int = 25, side: int | None = None, along: float | None = None, misplaced: bool = False,
                     on_top: OnTop | None = None) -> tuple[SceneObject, int] | None:
        """Build one piece and place it with its back to a wall (`side`, `along` it if given): the object
        and its side, or None when no try fits."""
        pl = self.placers[room_id]
        piece = builder(self.rng)
        for _ in range(tries):
            pose = pl.wall_pose(piece.width, piece.depth, side, along)
            if pose is None:
                return None
            cx, cy, yaw, s = pose
            members = [Member.of(category, piece, cx, cy, yaw)]
            if on_top is not None:
                members += on_top(members[0])
            got = self.place_group(room_id, members, misplaced)
            if got is not None:
                return got[0], s
            along = None  # a requested position failed: try anywhere on that side
        return None
