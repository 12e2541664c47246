"""The furniture code on its own: pieces (sim/furniture.py), placement (sim/placement.py) and the room
recipes (sim/furnishing.py), below the whole-house checks of test_house.py."""

import math

import numpy as np
import pytest

from pixnav_cli.sim import furniture
from pixnav_cli.sim.elements import Door, Room
from pixnav_cli.sim.floorplan import plan_rooms
from pixnav_cli.sim.furnishing import furnish, furnished
from pixnav_cli.sim.furniture import LocalPart, Piece
from pixnav_cli.sim.house import generate_house, house_seed
from pixnav_cli.sim.placement import Furnisher, Member, RoomPlacer, footprint_aabb, to_world

BUILDERS = {
    "bed": furniture.bed, "single_bed": lambda r: furniture.bed(r, single=True), "round_table": furniture.round_table,
    "chair": furniture.chair, "sofa": furniture.sofa, "armchair": lambda r: furniture.sofa(r, armchair=True),
    "toilet": furniture.toilet, "tv": furniture.tv_monitor, "monitor": lambda r: furniture.tv_monitor(r, monitor=True),
    "plant": furniture.plant, "table": furniture.table, "coffee_table": lambda r: furniture.table(r, coffee=True),
    "desk": furniture.desk, "cabinet": furniture.cabinet, "wardrobe": furniture.wardrobe, "sink": furniture.sink,
    "kitchen_sink": lambda r: furniture.sink(r, kitchen=True), "small_sink": lambda r: furniture.sink(r, small=True),
    "bathtub": furniture.bathtub, "refrigerator": furniture.refrigerator, "counter": furniture.counter,
    "stove": furniture.stove, "shelf": furniture.shelf,
}


def _house_furnisher(cfg, split: str, index: int) -> tuple[list[Room], Furnisher]:
    """The rooms and the Furnisher of house (split, index), drawn from the streams generate_house uses."""
    seed = house_seed(split, index)
    rooms, doors = plan_rooms(cfg.scene, np.random.default_rng(seed))
    return rooms, furnished(rooms, doors, cfg.scene, np.random.default_rng([seed, 2]), np.random.default_rng([seed, 4]))


@pytest.fixture(scope="module")
def furnishers(cfg, houses):
    """(house, Furnisher) for the conftest's twelve train houses and six val houses."""
    out = [(h, _house_furnisher(cfg, "train", i)[1]) for i, h in enumerate(houses)]
    out += [(generate_house("val", i, cfg.scene), _house_furnisher(cfg, "val", i)[1]) for i in range(6)]
    return out


def _overlap(a, b, gap: float = 0.0) -> bool:
    return a[0] < b[2] + gap and a[2] > b[0] - gap and a[1] < b[3] + gap and a[3] > b[1] - gap


def _room_with_doors() -> tuple[Room, list[Door]]:
    """A 4 m x 3 m room with a doorway on its right wall (x = 4) and one on its bottom wall (y = 0)."""
    return Room(0, "bedroom", 0.0, 0.0, 4.0, 3.0), [Door(0, 0, 1, 4.0, 1.0, 4.0, 1.9), Door(1, 0, 2, 0.8, 0.0, 1.7, 0.0)]


# ------------------------------------------------------------------------------------------- pieces


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_builders_are_named_records_on_the_floor_and_deterministic(name):
    piece = BUILDERS[name](np.random.default_rng(5))
    assert isinstance(piece, Piece) and piece.width > 0.1 and piece.depth > 0.1
    w, d, parts = piece  # a Piece still unpacks like the old (w, d, parts)
    assert parts is piece.parts and len(parts) >= 3
    for p in parts:
        assert isinstance(p, LocalPart) and p.shape in ("box", "cylinder", "sphere")
        assert all(abs(s) > 0 for s in p.size), (name, p)  # signs: see test_desk_panel_half_width_sign
        assert p.center[2] - p.size[2] >= -1e-9, (name, p)  # nothing below the floor
        assert len(p.rgba) == 4 and p.rgba[3] == 1.0 and all(0.0 <= c <= 1.0 for c in p.rgba)
        # the footprint is the piece's own: parts stay within it (leaves and handles up to 10 cm out)
        assert abs(p.center[0]) - p.size[0] <= w / 2 + 1e-9 and abs(p.center[1]) - p.size[1] <= d / 2 + 1e-9
        assert abs(p.center[0]) + p.size[0] <= w / 2 + 0.1 and abs(p.center[1]) + p.size[1] <= d / 2 + 0.1, (name, p)
    assert BUILDERS[name](np.random.default_rng(5)) == piece
    assert BUILDERS[name](np.random.default_rng(6)) != piece


@pytest.mark.xfail(strict=True, reason="known: with its drawers on the left, a desk's right-hand side panel is built "
                   "from x0 > x1, so its half width is negative (-0.02 m); making it positive changes the pinned houses")
def test_desk_panel_half_width_sign():
    for seed in range(8):
        assert all(s > 0 for p in furniture.desk(np.random.default_rng(seed)).parts for s in p.size)


def test_office_chair_takes_the_footprint_it_is_given():
    parts = furniture.office_chair(np.random.default_rng(0), size=0.5)
    assert all(isinstance(p, LocalPart) for p in parts)
    assert max(abs(p.center[0]) + p.size[0] for p in parts) == pytest.approx(0.25)


# ----------------------------------------------------------------------------------------- placement


def test_to_world_turns_the_front_and_bounds_every_part():
    piece = furniture.cabinet(np.random.default_rng(1), (1.0, 0.4, 0.8))
    yaw = math.pi / 2
    parts, lo, hi = to_world(piece.parts, 2.0, 1.0, yaw)
    assert len(parts) == len(piece.parts) and all(p.yaw == yaw for p in parts)
    # the doors sit on the local front (+y): after the turn they are on the (-sin yaw, cos yaw) = -x side
    door = parts[1]
    assert door.center[0] < 2.0 - 0.19 and door.center[1] == pytest.approx(1.0, abs=0.5)
    for p in parts:
        assert np.all(lo <= np.array(p.center) + 1e-9) and np.all(np.array(p.center) <= hi + 1e-9)
    assert footprint_aabb(1.0, 0.4, 2.0, 1.0, yaw) == pytest.approx((1.8, 0.5, 2.2, 1.5))


def test_member_is_a_named_record():
    piece = furniture.chair(np.random.default_rng(2))
    m = Member.of("chair", piece, 1.0, 2.0, 0.5)
    assert (m.category, m.width, m.depth, m.parts) == ("chair", piece.width, piece.depth, piece.parts)
    assert (m.cx, m.cy, m.yaw, m.z0, m.on_floor) == (1.0, 2.0, 0.5, 0.0, True)
    assert m.footprint() == footprint_aabb(piece.width, piece.depth, 1.0, 2.0, 0.5)
    assert m._replace(on_floor=False).on_floor is False and m.on_floor is True


def test_room_placer_fits_keeps_doorways_walls_and_a_gap():
    room, doors = _room_with_doors()
    f = Furnisher([room], doors, None, np.random.default_rng(0))
    pl = f.placers[0]
    assert pl.fits((0.2, 1.0, 1.0, 2.0))
    assert not pl.fits((-0.1, 1.0, 1.0, 2.0))  # through the wall
    assert not pl.fits((3.4, 1.2, 3.9, 1.6))  # in front of the right doorway
    assert not pl.fits((1.0, 0.1, 1.5, 0.6))  # in front of the bottom doorway
    assert pl.fits((2.4, 0.1, 2.9, 0.6))  # beside it
    assert f.place_group(0, [Member("cabinet", 0.8, 1.0, furniture.cabinet(np.random.default_rng(0)).parts, 0.6, 1.5, 0.0)])
    assert pl.placed[0].rect == pytest.approx((0.2, 1.0, 1.0, 2.0))
    assert not pl.fits((0.9, 1.2, 1.4, 1.6))  # overlapping
    assert not pl.fits((1.02, 1.2, 1.4, 1.6))  # 2 cm away: inside the 3 cm gap
    assert pl.fits((1.05, 1.2, 1.4, 1.6))


def test_room_placer_wall_pose_backs_onto_the_wall_facing_in():
    room, doors = _room_with_doors()
    pl = RoomPlacer(room, doors, np.random.default_rng(3))
    ix0, iy0, ix1, iy1 = room.interior()
    for side in range(4):
        cx, cy, yaw, s = pl.wall_pose(0.8, 0.5, side)
        assert s == side
        x0, y0, x1, y1 = footprint_aabb(0.8, 0.5, cx, cy, yaw)
        gap = [x0 - ix0, ix1 - x1, y0 - iy0, iy1 - y1][side]
        assert gap == pytest.approx(0.01)  # the back 1 cm off the wall's inner face
        front = np.array([-np.sin(yaw), np.cos(yaw)])
        assert front @ (room.center - np.array([cx, cy])) > 0  # facing into the room
    assert pl.wall_pose(5.0, 0.5, 2) is None  # wider than the wall
    assert pl.wall_pose(0.8, 0.5, 0, along=-10.0)[1] == pytest.approx(iy0 + 0.4)  # clamped along the wall


def test_room_placer_navigable_needs_the_doorways_connected():
    room, doors = _room_with_doors()
    pl = RoomPlacer(room, doors, np.random.default_rng(0))
    ix0, iy0, ix1, iy1 = room.interior()
    assert pl.navigable()
    assert pl.navigable([(0.1, 2.0, 0.8, 2.9)])  # a piece in a corner
    # a wall-to-wall bar between the bottom doorway and the right one cuts the room in two
    assert not pl.navigable([(2.2, iy0, 2.5, iy1), (ix0, 1.9, 2.5, 2.2)])


def test_place_group_is_all_or_nothing_and_numbers_objects():
    room, doors = _room_with_doors()
    f = Furnisher([room], doors, None, np.random.default_rng(0), np.random.default_rng(1))
    a = furniture.chair(np.random.default_rng(0))
    clash = [Member.of("chair", a, 1.0, 2.0, 0.0), Member.of("chair", a, 1.1, 2.0, 0.0)]
    assert f.place_group(0, clash) is None and f.objects == [] and f.placers[0].placed == []
    tv = furniture.tv_monitor(np.random.default_rng(0))
    desk = furniture.desk(np.random.default_rng(0))
    group = [Member.of("desk", desk, 1.5, 2.4, 0.0),
             Member("tv_monitor", tv.width, tv.depth, tv.parts, 1.5, 2.4, 0.0, z0=0.75, on_floor=False)]
    got = f.place_group(0, group)
    assert [o.id for o in got] == [1, 2] and [o.category for o in f.objects] == ["desk", "tv_monitor"]
    assert len(f.placers[0].placed) == 1  # the monitor stands on the desk: no floor space of its own
    assert f.objects[1].bbox_min[2] == pytest.approx(0.75)
    assert f.has(0, "desk") and not f.has(0, "bed")


def test_extra_stream_is_used_only_inside_the_block():
    room, doors = _room_with_doors()
    main, extra = np.random.default_rng(0), np.random.default_rng(1)
    f = Furnisher([room], doors, None, main, extra)
    with f.extra(0) as rng:
        assert rng is extra and f.rng is extra and f.placers[0].rng is extra
    assert f.rng is main and f.placers[0].rng is main


def test_against_wall_places_one_piece_or_none():
    room, doors = _room_with_doors()
    f = Furnisher([room], doors, None, np.random.default_rng(4), np.random.default_rng(5))
    obj, side = f.against_wall(0, "wardrobe", furniture.wardrobe)
    assert obj.category == "wardrobe" and side in range(4) and f.objects == [obj]
    assert f.against_wall(0, "bed", lambda r: Piece(9.0, 9.0, furniture.bed(r).parts)) is None
    assert len(f.objects) == 1


# ------------------------------------------------------------------------------------- room recipes


def test_furnished_is_what_the_house_holds(furnishers):
    for house, f in furnishers:
        assert len(f.objects) == len(house.objects)
        for a, b in zip(f.objects, house.objects, strict=True):
            assert (a.id, a.category, a.room_id) == (b.id, b.category, b.room_id)
            assert np.array_equal(a.bbox_min, b.bbox_min) and a.parts == b.parts


def test_placed_pieces_stay_in_their_room_clear_of_doorways_and_each_other(furnishers):
    n_checked = 0
    for house, f in furnishers:
        for rid, pl in f.placers.items():
            assert pl.navigable(), (house.split, house.index, rid)
            rects = [p.rect for p in pl.placed]
            for i, r in enumerate(rects):
                assert pl.ix0 - 1e-6 <= r[0] and r[2] <= pl.ix1 + 1e-6 and pl.iy0 - 1e-6 <= r[1] and r[3] <= pl.iy1 + 1e-6
                assert not any(_overlap(r, k) for k in pl.keepout), (house.index, rid, pl.placed[i].obj.category)
                assert not any(_overlap(r, q) for q in rects[i + 1 :])
                assert pl.placed[i].obj.room_id == rid
                n_checked += 1
        # every object is either on the floor (a placed footprint) or stands on one (TVs and monitors)
        on_floor = {p.obj.id for pl in f.placers.values() for p in pl.placed}
        for o in f.objects:
            if o.id not in on_floor:
                assert o.category == "tv_monitor"
                support = [s for s in f.objects if s.id in on_floor and s.room_id == o.room_id
                           and s.bbox_min[0] <= o.center[0] <= s.bbox_max[0] and s.bbox_min[1] <= o.center[1] <= s.bbox_max[1]]
                assert len(support) == 1 and support[0].category in ("cabinet", "desk")
                assert o.bbox_min[2] == pytest.approx(support[0].bbox_max[2], abs=1e-9)
    assert n_checked > 300


def test_recipes_deterministic_per_seed(cfg):
    rooms, a = _house_furnisher(cfg, "val", 3)
    _, b = _house_furnisher(cfg, "val", 3)
    assert [(o.category, o.room_id, o.parts) for o in a.objects] == [(o.category, o.room_id, o.parts) for o in b.objects]
    seed = house_seed("val", 3)
    rooms, doors = plan_rooms(cfg.scene, np.random.default_rng(seed))
    other = furnish(rooms, doors, cfg.scene, np.random.default_rng([seed, 99]), np.random.default_rng([seed, 4]))
    assert [o.parts for o in other] != [o.parts for o in a.objects]


def test_kitchen_run_backs_on_one_line(cfg):
    """A roomy kitchen gets its run of units: counter, sink, stove (, counter) side by side along one wall."""
    room, door = Room(0, "kitchen", 0.0, 0.0, 4.5, 3.5), Door(0, 0, 1, 4.5, 1.0, 4.5, 1.9)
    for seed in range(6):
        f = furnished([room], [door], cfg.scene, np.random.default_rng(seed), np.random.default_rng(seed + 100))
        cats = [o.category for o in f.objects]
        assert cats[:3] == ["counter", "sink", "stove"], cats
        run = f.objects[:4] if cats[3] == "counter" else f.objects[:3]
        assert len({o.yaw for o in run}) == 1
        back = np.array([np.sin(run[0].yaw), -np.cos(run[0].yaw)])  # towards the wall
        backs = [float(np.max(np.array([o.bbox_min[:2], o.bbox_max[:2]]) @ back)) for o in run]
        assert max(backs) - min(backs) < 0.06  # all against the same wall
        along = np.array([back[1], -back[0]])
        spans = sorted((float(min(o.bbox_min[:2] @ along, o.bbox_max[:2] @ along)),
                        float(max(o.bbox_min[:2] @ along, o.bbox_max[:2] @ along))) for o in run)
        for (_, hi), (lo, _) in zip(spans, spans[1:], strict=False):  # side by side, no gaps
            assert lo == pytest.approx(hi, abs=0.03)
        assert {"refrigerator"} <= set(cats)


def test_every_room_type_gets_its_main_piece(cfg):
    main = {"bedroom": "bed", "bathroom": "toilet", "kitchen": "refrigerator", "living_room": "sofa",
            "dining_room": "table", "office": "desk"}
    got = {t: 0 for t in main}
    rooms_of = {t: 0 for t in main}
    for i in range(12):
        rooms, f = _house_furnisher(cfg, "train", i)
        for r in rooms:
            if r.type in main:
                rooms_of[r.type] += 1
                got[r.type] += f.has(r.id, main[r.type])
    for t in main:
        if rooms_of[t]:
            assert got[t] >= 0.8 * rooms_of[t], (t, got[t], rooms_of[t])
