"""Floorplans: room rectangles, the doorways that connect them, and the wall boxes cut around those doorways.

Houses with 6+ rooms (and some with 5) are a corridor with a row of rooms on each side (sometimes the living
room across its end); smaller ones are a squarified treemap of the footprint. Doorways form a random spanning
tree of the room adjacency graph plus a few loops, so every room is reachable. Coordinates are multiples of
``_SNAP`` metres. Room and wall geometry follow :mod:`pixnav_cli.sim.elements` (edges on wall centre lines).
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.elements import WALL_THICKNESS_M, Door, Room, Wall

_SNAP = 0.1  # floorplan coordinates are multiples of this, metres

_AREA = {  # target floor area range per room type, m^2
    "living_room": (16.0, 26.0),
    "kitchen": (8.0, 13.0),
    "bedroom": (9.0, 15.0),
    "bathroom": (4.0, 6.5),
    "dining_room": (9.0, 14.0),
    "office": (7.0, 11.0),
}
_MIN_SIDE = {"bathroom": 1.7, "corridor": 1.1}
_DEFAULT_MIN_SIDE = 2.3
_OPEN_PLAN = {frozenset(p) for p in (("living_room", "dining_room"), ("living_room", "kitchen"), ("kitchen", "dining_room"))}


def _snap(v: float) -> float:
    return round(round(v / _SNAP) * _SNAP, 6)


def _room_types(n: int, rng: np.random.Generator) -> list[str]:
    """The types of n rooms (a corridor, if any, is added by the layout)."""
    if n == 3:
        return ["living_room", ["kitchen", "bedroom"][rng.integers(2)], "bathroom"]
    types = ["living_room", "kitchen", "bedroom", "bathroom"]
    extras = ["bedroom", "office", "dining_room", "bathroom"]
    weights = np.array([0.4, 0.25, 0.2, 0.15])
    while len(types) < n:
        t = extras[rng.choice(len(extras), p=weights / weights.sum())]
        if t == "dining_room" and "dining_room" in types or t == "bathroom" and types.count("bathroom") >= 2:
            continue
        types.append(t)
    return types


def _treemap(rect, items, rng, out) -> None:
    """Split `rect` into one rectangle per (type, area) item, areas in proportion."""
    if len(items) == 1:
        out.append((items[0][0], rect))
        return
    total = sum(a for _, a in items)
    cums = np.cumsum([a for _, a in items])[:-1]
    k = int(np.argmin(np.abs(cums - total / 2))) + 1
    frac = cums[k - 1] / total
    x0, y0, x1, y1 = rect
    if (x1 - x0) >= (y1 - y0):
        xm = _snap(x0 + (x1 - x0) * frac)
        _treemap((x0, y0, xm, y1), items[:k], rng, out)
        _treemap((xm, y0, x1, y1), items[k:], rng, out)
    else:
        ym = _snap(y0 + (y1 - y0) * frac)
        _treemap((x0, y0, x1, ym), items[:k], rng, out)
        _treemap((x0, ym, x1, y1), items[k:], rng, out)


def _valid_rects(rects) -> bool:
    for t, (x0, y0, x1, y1) in rects:
        w, h = x1 - x0, y1 - y0
        lo = _MIN_SIDE.get(t, _DEFAULT_MIN_SIDE)
        if min(w, h) < lo - 1e-6:
            return False
        if t != "corridor" and max(w, h) / min(w, h) > 2.6:
            return False
    return True


def _plan_treemap(types, rng):
    areas = [(t, rng.uniform(*_AREA[t])) for t in types]
    total = sum(a for _, a in areas)
    aspect = rng.uniform(1.0, 1.6)
    w = _snap(np.sqrt(total * aspect))
    h = _snap(total / w)
    items = [areas[i] for i in rng.permutation(len(areas))]
    out: list = []
    _treemap((0.0, 0.0, w, h), items, rng, out)
    return out


def _slice_row(x0, x1, y0, y1, items, min_w):
    """One row of rooms along x inside [x0, x1] x [y0, y1], widths in proportion to area."""
    widths = np.array([max(a, 1e-3) for _, a in items])
    widths = widths / widths.sum() * (x1 - x0)
    widths = np.maximum(widths, [min_w.get(t, _DEFAULT_MIN_SIDE) for t, _ in items])
    widths = widths / widths.sum() * (x1 - x0)
    out, x = [], x0
    for i, (t, _) in enumerate(items):
        xe = x1 if i == len(items) - 1 else _snap(x + widths[i])
        out.append((t, (x, y0, xe, y1)))
        x = xe
    return out


def _plan_corridor(types, rng):
    """A hallway along x with a row of rooms on each side, optionally one room at its end."""
    areas = [(t, rng.uniform(*_AREA[t])) for t in types]
    cw = _snap(rng.uniform(1.2, 1.6))
    end = None
    if len(areas) >= 5 and rng.random() < 0.5:
        i = [t for t, _ in areas].index("living_room")
        end = areas.pop(i)
    order = [areas[i] for i in rng.permutation(len(areas))]
    sides: tuple[list, list] = ([], [])
    sums = [0.0, 0.0]
    for item in sorted(order, key=lambda it: -it[1]):
        s = int(np.argmin(sums))
        sides[s].append(item)
        sums[s] += item[1]
    sides[0][:] = [sides[0][i] for i in rng.permutation(len(sides[0]))]
    sides[1][:] = [sides[1][i] for i in rng.permutation(len(sides[1]))]
    db, dt = rng.uniform(3.0, 4.6), rng.uniform(3.0, 4.6)
    length = _snap((sums[0] + sums[1]) / (db + dt))
    db, dt = _snap(max(sums[0] / length, 2.6)), _snap(max(sums[1] / length, 2.6))
    out = _slice_row(0.0, length, 0.0, db, sides[0], _MIN_SIDE)
    out += _slice_row(0.0, length, db + cw, db + cw + dt, sides[1], _MIN_SIDE)
    out.append(("corridor", (0.0, db, length, db + cw)))
    if end is not None:
        total_h = db + cw + dt
        ew = _snap(max(end[1] / total_h, 3.0))
        out.append((end[0], (length, 0.0, length + ew, total_h)))
    return out


def _shared_edge(a: Room, b: Room, eps: float = 1e-6):
    """(axis, line coordinate, lo, hi) of the wall segment two rooms share, or None."""
    for (ax, bx) in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(ax - bx) < eps:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi > lo:
                return ("y", ax, lo, hi)  # vertical wall x = ax; opening runs along y
    for (ay, by) in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(ay - by) < eps:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi > lo:
                return ("x", ay, lo, hi)
    return None


def _connect(rooms: list[Room], door_w: float, rng: np.random.Generator) -> list[Door] | None:
    """Doorways: a random spanning tree of the room adjacency graph (through the corridor when there is
    one, bathrooms as leaves), plus a few extra loops between open rooms. None if not connectable."""
    margin = 0.25 + WALL_THICKNESS_M / 2
    edges = {}
    for i, a in enumerate(rooms):
        for b in rooms[i + 1 :]:
            e = _shared_edge(a, b)
            if e is not None and e[3] - e[2] >= door_w + 2 * margin:
                w = rng.random()
                types = {a.type, b.type}
                if "corridor" in types:
                    w -= 2.0
                if "bathroom" in types:
                    w += 3.0
                if frozenset(types) in _OPEN_PLAN:
                    w -= 0.5
                edges[(a.id, b.id)] = (w, e)
    # Prim from the living room (or room 0)
    start = next((r.id for r in rooms if r.type == "corridor"), None)
    start = start if start is not None else next((r.id for r in rooms if r.type == "living_room"), 0)
    inside, chosen = {start}, []
    while len(inside) < len(rooms):
        cands = [(w, k) for k, (w, _) in edges.items() if (k[0] in inside) != (k[1] in inside)]
        if not cands:
            return None
        _, k = min(cands)
        chosen.append(k)
        inside |= set(k)
    for k, (_, _) in edges.items():
        a, b = rooms[k[0]], rooms[k[1]]
        if k in chosen or "bathroom" in (a.type, b.type):
            continue
        p = 0.6 if frozenset((a.type, b.type)) in _OPEN_PLAN else 0.15
        if rng.random() < p:
            chosen.append(k)
    doors = []
    for k in sorted(chosen):
        axis, line, lo, hi = edges[k][1]
        a, b = rooms[k[0]], rooms[k[1]]
        w = door_w
        if frozenset((a.type, b.type)) in _OPEN_PLAN and rng.random() < 0.5:
            w = min(hi - lo - 2 * margin, rng.uniform(1.3, 2.0))
        c_lo, c_hi = lo + margin + w / 2, hi - margin - w / 2
        c = rng.uniform(c_lo, c_hi) if c_hi > c_lo else (lo + hi) / 2
        c0, c1 = round(c - w / 2, 4), round(c + w / 2, 4)
        if axis == "y":
            doors.append(Door(len(doors), k[0], k[1], line, c0, line, c1))
        else:
            doors.append(Door(len(doors), k[0], k[1], c0, line, c1, line))
    return doors


def cut_walls(rooms: list[Room], doors: list[Door], height: float, door_h: float) -> list[Wall]:
    """Each room's half of its four walls, with openings cut at doorways and lintels above them."""
    h = WALL_THICKNESS_M / 2
    walls: list[Wall] = []
    for r in rooms:
        sides = (  # (axis of the run, line, run lo, run hi, box across lo, box across hi)
            ("y", r.x0, r.y0, r.y1, r.x0, r.x0 + h),
            ("y", r.x1, r.y0, r.y1, r.x1 - h, r.x1),
            ("x", r.y0, r.x0, r.x1, r.y0, r.y0 + h),
            ("x", r.y1, r.x0, r.x1, r.y1 - h, r.y1),
        )
        for axis, line, lo, hi, c0, c1 in sides:
            cuts = sorted(
                (d.y0, d.y1) if axis == "y" else (d.x0, d.x1)
                for d in doors
                if r.id in (d.room_a, d.room_b)
                and d.axis == axis
                and abs((d.x0 if axis == "y" else d.y0) - line) < 1e-6
            )
            runs, pos = [], lo
            for d0, d1 in cuts:
                runs.append((pos, d0, 0.0))
                runs.append((d0, d1, door_h))  # lintel
                pos = d1
            runs.append((pos, hi, 0.0))
            for a, b, z0 in runs:
                if b - a < 1e-6:
                    continue
                if axis == "y":
                    walls.append(Wall(r.id, c0, a, c1, b, z0, height))
                else:
                    walls.append(Wall(r.id, a, c0, b, c1, z0, height))
    return walls


def plan_rooms(scene_cfg, rng: np.random.Generator) -> tuple[list[Room], list[Door]]:
    """Rooms (ids 0..n-1) and doorways for `scene_cfg.min_rooms..max_rooms` rooms, drawn from `rng`."""
    n = int(rng.integers(scene_cfg.min_rooms, scene_cfg.max_rooms + 1))
    corridor = n >= 6 or (n == 5 and rng.random() < 0.4)
    types = _room_types(n - 1 if corridor else n, rng)
    for _ in range(200):
        rects = _plan_corridor(types, rng) if corridor else _plan_treemap(types, rng)
        if not _valid_rects(rects):
            continue
        rooms = [Room(i, t, *map(float, rc)) for i, (t, rc) in enumerate(rects)]
        doors = _connect(rooms, scene_cfg.door_width_m, rng)
        if doors is not None:
            return rooms, doors
    raise SimulatorError(
        f"could not lay out a house with {n} rooms: lower scene.door_width_m ({scene_cfg.door_width_m}) "
        "or change scene.min_rooms/max_rooms"
    )
