"""Furnishing: what each room type gets, by commonsense, and where (the room recipes), and :func:`furnish`.

A recipe builds pieces (:mod:`pixnav_cli.sim.furniture`) and places them through a
:class:`~pixnav_cli.sim.placement.Furnisher`: a bedroom's bed with its headboard to a wall and nightstands
beside it, a living room's sofa facing a TV on its cabinet, a kitchen's run of units along one wall, a
dining table with chairs around it. ``scene.furniture_density`` scales the optional pieces.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.sim.elements import Door, Room, SceneObject
from pixnav_cli.sim.furniture import (
    Piece,
    bathtub,
    bed,
    cabinet,
    chair,
    counter,
    desk,
    office_chair,
    plant,
    refrigerator,
    round_table,
    shelf,
    sink,
    sofa,
    stove,
    table,
    toilet,
    tv_monitor,
    wardrobe,
)
from pixnav_cli.sim.palette import FURNITURE_WOODS, PAINTED, STONES, pick
from pixnav_cli.sim.placement import Furnisher, Member, OnTop, rotation

_UNIT_DEPTH_M = 0.62  # kitchen units stand with their backs on one line this deep from the wall


def _tv_on_cabinet(rng, monitor: bool = False) -> OnTop:
    """A TV (or a monitor) standing on the piece placed against the wall."""

    def make(base: Member) -> list[Member]:
        tw, td, tparts = tv_monitor(rng, monitor=monitor)
        z0 = max(p.center[2] + p.size[2] for p in base.parts[:2])
        # the screen stands a little behind the middle of its support
        back = np.array([0.0, -base.depth / 2 + td / 2 + 0.04])
        off = rotation(base.yaw) @ back
        return [Member("tv_monitor", tw, td, tparts, base.cx + off[0], base.cy + off[1], base.yaw, z0, on_floor=False)]

    return make


# -------------------------------------------------------------------------------------- room recipes

def _living_room(f: Furnisher, rid: int, k: float) -> None:
    rng, pl = f.rng, f.placers[rid]
    got = f.against_wall(rid, "sofa", sofa)
    if got is not None:
        s_obj, side = got
        opp = {0: 1, 1: 0, 2: 3, 3: 2}[side]
        c = s_obj.center
        along = c[1] if side in (0, 1) else c[0]
        f.against_wall(rid, "cabinet", lambda r: cabinet(r, (r.uniform(1.2, 1.8), 0.42, r.uniform(0.42, 0.55))),
                       side=opp, along=along, on_top=_tv_on_cabinet(rng))
        # a coffee table in front of the sofa
        w, d, parts = table(rng, coffee=True)
        normal = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]][side], float)
        for dist in (0.45, 0.6):
            p = c[:2] + normal * ((s_obj.bbox_max - s_obj.bbox_min)[0 if side in (0, 1) else 1] / 2 + dist + d / 2)
            if f.place_group(rid, [Member("table", w, d, parts, p[0], p[1], s_obj.yaw)]) is not None:
                break
    else:
        f.against_wall(rid, "cabinet", cabinet, on_top=_tv_on_cabinet(rng))
    if rng.random() < 0.5 * k:
        f.against_wall(rid, "sofa", lambda r: sofa(r, armchair=True))
    for _ in range(1 + int(rng.random() < 0.5 * k)):
        f.against_wall(rid, "plant", plant)
    if rng.random() < 0.8 * k:
        f.against_wall(rid, "shelf", shelf)
    if rng.random() < 0.3 * k:
        f.against_wall(rid, "cabinet", cabinet)
    del pl


def _nightstands(f: Furnisher, rid: int, b: SceneObject, side: int) -> None:
    """Small cabinets beside the head of the bed."""
    rng = f.rng
    along_c = b.center[1] if side in (0, 1) else b.center[0]
    bw = (b.bbox_max - b.bbox_min)[1 if side in (0, 1) else 0]
    for sx in (-1, 1):
        if rng.random() < 0.75:
            w, d, parts = cabinet(rng, (0.45, 0.4, 0.5))
            pose = f.placers[rid].wall_pose(w, d, side, along=along_c + sx * (bw / 2 + 0.04 + w / 2))
            if pose is not None:
                f.place_group(rid, [Member("cabinet", w, d, parts, pose[0], pose[1], pose[2])])


def _bedroom(f: Furnisher, rid: int, k: float) -> None:
    rng = f.rng
    got = f.against_wall(rid, "bed", bed, tries=40)
    if got is not None:
        _nightstands(f, rid, *got)
    else:  # a single bed fits where a double does not
        with f.extra(rid):
            got = f.against_wall(rid, "bed", lambda r: bed(r, single=True), tries=80)
            if got is not None:
                _nightstands(f, rid, *got)
    f.against_wall(rid, "wardrobe", wardrobe)
    if rng.random() < 0.8 * k:
        f.against_wall(rid, "plant", plant)
    if rng.random() < 0.35 * k:
        _desk_corner(f, rid)
    if rng.random() < 0.3 * k:
        f.against_wall(rid, "shelf", shelf)


def _desk_corner(f: Furnisher, rid: int) -> None:
    rng = f.rng
    got = f.against_wall(rid, "desk", desk, on_top=_tv_on_cabinet(rng, monitor=True) if rng.random() < 0.7 else None)
    if got is None:
        return
    dk, _ = got
    w, d, parts = chair(rng)
    if f.extra_rng.random() < 0.7:  # a desk chair on wheels, same footprint
        parts = office_chair(f.extra_rng, size=w)
    front = np.array([-np.sin(dk.yaw), np.cos(dk.yaw)])
    depth = float(np.abs(front) @ (dk.bbox_max - dk.bbox_min)[:2])
    p = dk.center[:2] + front * (depth / 2 + d / 2 + 0.04)
    f.place_group(rid, [Member("chair", w, d, parts, p[0], p[1], dk.yaw + np.pi)])


def _office(f: Furnisher, rid: int, k: float) -> None:
    _desk_corner(f, rid)
    f.against_wall(rid, "shelf", shelf)
    if f.rng.random() < 0.8 * k:
        f.against_wall(rid, "plant", plant)
    if f.rng.random() < 0.5 * k:
        f.against_wall(rid, "cabinet", cabinet)
    if f.rng.random() < 0.3 * k:
        f.against_wall(rid, "sofa", lambda r: sofa(r, armchair=True))


def _bathroom(f: Furnisher, rid: int, k: float) -> None:
    f.against_wall(rid, "toilet", toilet)
    f.against_wall(rid, "sink", sink)
    if f.rooms[rid].area > 4.5:
        f.against_wall(rid, "bathtub", bathtub)
    if f.rng.random() < 0.4 * k:
        f.against_wall(rid, "cabinet", lambda r: cabinet(r, (r.uniform(0.4, 0.7), 0.35, r.uniform(0.8, 1.2))))
    if f.rng.random() < 0.3 * k:
        f.against_wall(rid, "plant", plant)
    with f.extra(rid):
        if not f.has(rid, "sink"):
            f.against_wall(rid, "sink", lambda r: sink(r, small=True), tries=60)
        if not f.has(rid, "bathtub") and f.rooms[rid].area > 4.2:
            f.against_wall(rid, "bathtub", bathtub, tries=40)


def _unit_run(f: Furnisher, rid: int, units: list[tuple[str, Piece]], side: int, tries: int = 15,
              total: float | None = None) -> bool:
    """Place units (category, piece) side by side, backs on one line along wall `side`, in up to `tries`
    random positions along it. `total` is their summed width: by default the sum, but a caller that trimmed
    the run passes its running total, which can differ from a fresh sum in the last bit (it does in about
    one trimmed run in five) and the pinned houses were laid out with it."""
    pl = f.placers[rid]
    total = sum(p.width for _, p in units) if total is None else total
    for _ in range(tries):
        base = pl.wall_pose(total, _UNIT_DEPTH_M, side)
        if base is None:
            return False
        cx, cy, yaw, _ = base
        R = rotation(yaw)
        members, x = [], -total / 2
        for cat, (w, d, parts) in units:
            off = R @ np.array([x + w / 2, 0.0])
            back = R @ np.array([0.0, (d - _UNIT_DEPTH_M) / 2])
            members.append(Member(cat, w, d, parts, cx + off[0] + back[0], cy + off[1] + back[1], yaw))
            x += w
        if f.place_group(rid, members) is not None:
            return True
    return False


def _kitchen_fallbacks(f: Furnisher, rid: int, palette) -> None:
    """Shorter runs, or units one by one, when the usual run did not fit; sometimes a second counter."""
    rng, pl = f.rng, f.placers[rid]
    if not (f.has(rid, "sink") and f.has(rid, "stove")):
        units = [("sink", sink(rng, kitchen=True)), ("stove", stove(rng, palette)), ("counter", counter(rng, 0.6, palette))]
        sides = sorted(range(4), key=lambda s: -pl.side_length(s) + rng.uniform(0, 0.8))
        for run in (units, units[:2]):
            if any(sum(p.width for _, p in run) <= pl.side_length(sd) - 0.1 and _unit_run(f, rid, run, sd) for sd in sides):
                break
        else:
            for cat, b in (("sink", lambda r: sink(r, kitchen=True)), ("stove", lambda r: stove(r, palette))):
                if not f.has(rid, cat):
                    f.against_wall(rid, cat, b, tries=40)
    if not f.has(rid, "refrigerator"):
        f.against_wall(rid, "refrigerator", refrigerator, tries=60)
    if rng.random() < 0.5:  # an L: a second counter on another wall
        f.against_wall(rid, "counter", lambda r: counter(r, r.uniform(0.8, 1.6), palette))


def _kitchen(f: Furnisher, rid: int, k: float) -> None:
    rng, pl = f.rng, f.placers[rid]
    palette = (pick(rng, FURNITURE_WOODS + PAINTED), pick(rng, STONES))
    sides = sorted(range(4), key=lambda s: -pl.side_length(s) + rng.uniform(0, 0.8))
    for side in sides:  # a run of units along one wall: counter, sink, stove, counter
        length = pl.side_length(side) - 0.2
        if length < 2.0:
            continue
        units = [("counter", counter(rng, rng.uniform(0.6, 1.0), palette)),
                 ("sink", sink(rng, kitchen=True)),
                 ("stove", stove(rng, palette)),
                 ("counter", counter(rng, rng.uniform(0.6, 1.2), palette))]
        total = sum(p.width for _, p in units)
        while total > length and len(units) > 2:  # drop units from the end until the run fits
            total -= units.pop()[1].width
        if _unit_run(f, rid, units, side, tries=12, total=total):
            break
    f.against_wall(rid, "refrigerator", refrigerator, tries=40)
    if f.rooms[rid].area > 10.5 and rng.random() < 0.6 * k:
        _table_with_chairs(f, rid, small=True)
    if rng.random() < 0.4 * k:
        f.against_wall(rid, "plant", plant)
    with f.extra(rid):
        _kitchen_fallbacks(f, rid, palette)


def _table_with_chairs(f: Furnisher, rid: int, small: bool = False) -> None:
    rng, pl = f.rng, f.placers[rid]
    size = (rng.uniform(0.8, 1.1), rng.uniform(0.7, 0.85)) if small else None
    w, d, parts = table(rng, size=size)
    long_x = rng.random() < 0.5
    yaw = 0.0 if long_x else np.pi / 2
    chair_parts = [chair(rng) for _ in range(8)]
    for _ in range(25):
        p = pl.free_pose(*(w, d) if long_x else (d, w), margin=0.55)
        if p is None:
            return
        R = rotation(yaw)
        members = [Member("table", w, d, parts, p[0], p[1], yaw)]
        n_side = 1 if w < 1.3 else 2
        seats = [(x, sy) for sy in (-1, 1) for x in (np.linspace(-w / 4, w / 4, n_side) if n_side > 1 else [0.0])]
        if w > 1.5 and rng.random() < 0.5:
            seats += [("end", -1), ("end", 1)]
        for i, (sx, sy) in enumerate(seats):
            cw, cd, cp = chair_parts[i % len(chair_parts)]
            if sx == "end":
                local = np.array([sy * (w / 2 + cd / 2 + 0.04), 0.0])
                cyaw = yaw + (np.pi / 2 if sy > 0 else -np.pi / 2)
            else:
                local = np.array([sx, sy * (d / 2 + cd / 2 + 0.04)])
                cyaw = yaw + (np.pi if sy > 0 else 0.0)
            c = p + R @ local
            members.append(Member("chair", cw, cd, cp, c[0], c[1], cyaw))
        # drop chairs that do not fit, keep the table and at least two chairs
        keep = [members[0]]
        for m in members[1:]:
            if pl.fits(m.footprint()):
                keep.append(m)
        if len(keep) >= 3 and f.place_group(rid, keep) is not None:
            return


def _round_table_with_chairs(f: Furnisher, rid: int) -> bool:
    """A round table with up to four chairs on its axes (so footprints never overlap the table's)."""
    rng, pl = f.rng, f.placers[rid]
    dia, _, parts = round_table(rng)
    cw, cd, cp = chair(rng)
    for _ in range(25):
        p = pl.free_pose(dia, dia, margin=0.6)
        if p is None:
            return False
        members = [Member("table", dia, dia, parts, p[0], p[1], 0.0)]
        for k in range(4):
            a = np.pi / 2 * k
            c = p + (dia / 2 + cd / 2 + 0.04) * np.array([np.cos(a), np.sin(a)])
            # the chair's front (-sin yaw, cos yaw) points at the table centre
            members.append(Member("chair", cw, cd, cp, c[0], c[1], a + np.pi / 2))
        keep = [members[0]] + [m for m in members[1:] if pl.fits(m.footprint())]
        if len(keep) >= 3 and f.place_group(rid, keep) is not None:
            return True
    return False


def _dining_room(f: Furnisher, rid: int, k: float) -> None:
    _table_with_chairs(f, rid)
    if not f.has(rid, "table"):
        with f.extra(rid):
            _table_with_chairs(f, rid, small=True)
            if not f.has(rid, "table"):
                _round_table_with_chairs(f, rid)
    if f.rng.random() < 0.7 * k:
        f.against_wall(rid, "cabinet", cabinet)
    if f.rng.random() < 0.7 * k:
        f.against_wall(rid, "plant", plant)
    if f.rng.random() < 0.3 * k:
        f.against_wall(rid, "shelf", shelf)


def _corridor(f: Furnisher, rid: int, k: float) -> None:
    r = f.rooms[rid]
    if min(r.size) >= 1.4 and f.rng.random() < 0.7 * k:
        f.against_wall(rid, "plant", plant)
    if min(r.size) >= 1.5 and f.rng.random() < 0.5 * k:
        f.against_wall(rid, "cabinet", lambda q: cabinet(q, (q.uniform(0.6, 1.0), 0.32, q.uniform(0.7, 1.0))))


_RECIPES = {
    "living_room": _living_room, "bedroom": _bedroom, "office": _office, "bathroom": _bathroom,
    "kitchen": _kitchen, "dining_room": _dining_room, "corridor": _corridor,
}

#: standalone objects that may land in an unusual room (commonsense noise)
_MISPLACEABLE = {
    "plant": plant, "chair": chair, "sofa": lambda r: sofa(r, armchair=True), "tv_monitor": None,
    "shelf": shelf, "cabinet": cabinet, "table": lambda r: table(r, coffee=True),
}


_USUAL = {
    "living_room": ("plant", "sofa", "shelf", "cabinet", "table", "chair", "tv_monitor"),
    "bedroom": ("bed", "plant", "shelf", "cabinet", "chair"),
    "office": ("plant", "shelf", "cabinet", "chair", "sofa"),
    "bathroom": ("toilet", "cabinet", "plant"),
    "kitchen": ("table", "chair", "plant", "cabinet"),
    "dining_room": ("table", "chair", "cabinet", "plant", "shelf"),
    "corridor": ("plant", "cabinet", "shelf"),
}


def furnished(rooms: list[Room], doors: list[Door], scene_cfg, rng: np.random.Generator,
              extra_rng: np.random.Generator | None = None) -> Furnisher:
    """The Furnisher after every room's recipe and the commonsense noise: its objects and, per room, the
    footprints it placed (`extra_rng`: see Furnisher)."""
    f = Furnisher(rooms, doors, scene_cfg, rng, extra_rng)
    k = float(scene_cfg.furniture_density)
    if k <= 0:
        return f
    for r in rooms:
        _RECIPES[r.type](f, r.id, k)
    # commonsense noise: each placed object brings, with probability misplace_prob, an extra object of a
    # misplaceable category into a room where it is unusual
    cats = [c for c, b in _MISPLACEABLE.items() if b is not None]
    for _ in range(len(f.objects)):
        if rng.random() >= scene_cfg.misplace_prob:
            continue
        cat = cats[rng.integers(len(cats))]
        hosts = [r for r in rooms if cat not in _USUAL[r.type]]
        if hosts:
            f.against_wall(hosts[rng.integers(len(hosts))].id, cat, _MISPLACEABLE[cat], misplaced=True)
    return f


def furnish(rooms: list[Room], doors: list[Door], scene_cfg, rng: np.random.Generator,
            extra_rng: np.random.Generator | None = None) -> list[SceneObject]:
    """Every object of the house, ids 1..N in placement order (`extra_rng`: see Furnisher)."""
    return furnished(rooms, doors, scene_cfg, rng, extra_rng).objects
