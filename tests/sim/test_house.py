import json

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import InputError
from pixnav_cli.sim.house import ROOM_TYPES, SPLIT_BASE, SPLIT_SIZE, generate_house, house_seed
from pixnav_cli.sim.semantics import CATEGORIES, OBJECTNAV_CATEGORIES, category_id, category_name


def test_split_seed_ranges_are_disjoint():
    seeds = {s: {house_seed(s, i) for i in (0, 1, 17, SPLIT_SIZE - 1)} for s in SPLIT_BASE}
    assert not (seeds["train"] & seeds["val"]) and not (seeds["val"] & seeds["test"]) and not (seeds["train"] & seeds["test"])
    assert house_seed("val", 0) == SPLIT_SIZE and house_seed("test", 0) == 2 * SPLIT_SIZE
    with pytest.raises(InputError):
        house_seed("train", SPLIT_SIZE)
    with pytest.raises(InputError):
        house_seed("dev", 0)


def test_same_seed_same_house(cfg, houses):
    again = generate_house("train", 3, cfg.scene)
    assert json.dumps(again.to_json()) == json.dumps(houses[3].to_json())
    assert json.dumps(houses[3].to_json()) != json.dumps(generate_house("val", 3, cfg.scene).to_json())


def test_house_invariants(houses):
    sizes = set()
    for h in houses:
        assert 3 <= len(h.rooms) <= 9
        sizes.add(len(h.rooms))
        assert all(r.type in ROOM_TYPES for r in h.rooms)
        assert [r.id for r in h.rooms] == list(range(len(h.rooms)))
        assert [o.id for o in h.objects] == list(range(1, len(h.objects) + 1))
        for o in h.objects:
            r = h.rooms[o.room_id]
            assert o.category in CATEGORIES
            assert r.x0 - 1e-6 <= o.bbox_min[0] and o.bbox_max[0] <= r.x1 + 1e-6, (o.category, r.type)
            assert r.y0 - 1e-6 <= o.bbox_min[1] and o.bbox_max[1] <= r.y1 + 1e-6, (o.category, r.type)
            assert 0.0 <= o.bbox_min[2] < o.bbox_max[2] <= h.wall_height_m
            assert o.parts, o.category
        for d in h.doors:
            assert d.width >= 0.6
        json.dumps(h.to_json())
    assert len(sizes) >= 3  # a mix of house sizes


def test_commonsense_placement(houses):
    where = {}
    for h in houses:
        for o in h.objects:
            if not o.misplaced:
                where.setdefault(o.category, set()).add(h.rooms[o.room_id].type)
    assert where["bed"] == {"bedroom"}
    assert where["toilet"] == {"bathroom"}
    assert where["refrigerator"] == {"kitchen"}
    assert "living_room" in where["sofa"] and "living_room" in where["tv_monitor"]
    every = {o.category for h in houses for o in h.objects}
    assert set(OBJECTNAV_CATEGORIES) <= every


def test_room_at_and_objects_of(house):
    for r in house.rooms:
        assert house.room_at(*r.center).id == r.id
    assert house.room_at(-100.0, -100.0) is None
    beds = house.objects_of("bed")
    assert beds and all(o.category == "bed" for o in beds)
    assert house.object(beds[0].id) is beds[0]


def test_furniture_density_zero_gives_empty_rooms():
    cfg = with_overrides(PixnavConfig(), **{"scene.furniture_density": 0.0})
    assert generate_house("train", 1, cfg.scene).objects == []


def test_room_count_limits():
    cfg = with_overrides(PixnavConfig(), **{"scene.min_rooms": 3, "scene.max_rooms": 3})
    for i in range(5):
        assert len(generate_house("val", i, cfg.scene).rooms) == 3


def test_category_ids():
    assert [category_id(c) for c in OBJECTNAV_CATEGORIES] == [1, 2, 3, 4, 5, 6]
    assert category_name(category_id("sink")) == "sink" and category_name(0) == "structure"
    with pytest.raises(InputError):
        category_id("spaceship")
    assert len(np.unique([category_id(c) for c in CATEGORIES])) == len(CATEGORIES)
