"""Procedural houses: a pure-data floorplan with typed rooms, doorways, walls, furniture and materials.

A house is a deterministic function of ``(split, index)`` (through :func:`house_seed`) and the scene config.
Nothing here imports pybullet: :mod:`pixnav_cli.sim.world` turns a :class:`House` into a rendered scene and
:mod:`pixnav_cli.sim.navgrid` into an occupancy grid.

:func:`generate_house` puts together the floorplan (:mod:`~pixnav_cli.sim.floorplan`), the surfaces
(:mod:`~pixnav_cli.sim.materials`), the furniture (:mod:`~pixnav_cli.sim.furnishing`) and the decoration
(:mod:`~pixnav_cli.sim.decor`), each from its own random stream. The records a house is made of live in
:mod:`pixnav_cli.sim.elements` and are importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.sim.decor import decorate
from pixnav_cli.sim.elements import (
    DOOR_HEIGHT_M,
    ROOM_TYPES,
    WALL_THICKNESS_M,
    Decor,
    Door,
    Lighting,
    Material,
    Part,
    Room,
    SceneObject,
    SceneQueries,
    Wall,
    parts_bbox,
)
from pixnav_cli.sim.floorplan import cut_walls, plan_rooms
from pixnav_cli.sim.furnishing import furnish
from pixnav_cli.sim.materials import surfaces

__all__ = [
    "DOOR_HEIGHT_M", "ROOM_TYPES", "SPLIT_BASE", "SPLIT_SIZE", "WALL_THICKNESS_M",
    "Decor", "Door", "House", "Lighting", "Material", "Part", "Room", "SceneObject", "Wall",
    "generate_house", "house_seed",
]

#: house seeds per split: [base, base + SPLIT_SIZE)
SPLIT_SIZE = 1_000_000
SPLIT_BASE = {"train": 0, "val": SPLIT_SIZE, "test": 2 * SPLIT_SIZE}


def house_seed(split: str, index: int) -> int:
    """Seed of house `index` in `split`; the train, val and test ranges are disjoint."""
    if split not in SPLIT_BASE:
        raise InputError(f"unknown split '{split}': use one of {', '.join(SPLIT_BASE)}")
    if not 0 <= int(index) < SPLIT_SIZE:
        raise InputError(f"house index {index} out of range: use 0 <= index < {SPLIT_SIZE}")
    return SPLIT_BASE[split] + int(index)


@dataclass(eq=False)
class House(SceneQueries):
    """One generated house: its rooms, doorways, walls, objects, decoration, surfaces and light."""

    seed: int
    split: str
    index: int
    rooms: list[Room]
    doors: list[Door]
    walls: list[Wall]
    objects: list[SceneObject]
    floor_materials: dict[int, Material]  # room id -> floor
    wall_materials: dict[int, Material]  # room id -> walls on that room's side
    ceiling_material: Material
    lighting: Lighting
    wall_height_m: float
    wall_thickness_m: float = WALL_THICKNESS_M
    door_height_m: float = DOOR_HEIGHT_M
    decor: list[Decor] = field(default_factory=list)
    _by_category: dict[str, list[SceneObject]] = field(default_factory=dict, repr=False)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) over all rooms."""
        return (
            min(r.x0 for r in self.rooms),
            min(r.y0 for r in self.rooms),
            max(r.x1 for r in self.rooms),
            max(r.y1 for r in self.rooms),
        )

    def object(self, instance_id: int) -> SceneObject:
        return self.objects[instance_id - 1]

    def to_json(self) -> dict[str, Any]:
        """Ground truth: rooms (type, polygon), doors, objects (category, room, bbox), materials."""

        def mat(m: Material) -> dict:
            return {"kind": m.kind, "color": list(m.color), "color2": list(m.color2), "scale_m": m.scale_m}

        return {
            "seed": self.seed,
            "split": self.split,
            "index": self.index,
            "bounds": list(self.bounds),
            "wall_height_m": self.wall_height_m,
            "rooms": [
                {
                    "id": r.id,
                    "type": r.type,
                    "polygon": r.polygon(),
                    "area_m2": round(r.area, 3),
                    "floor": mat(self.floor_materials[r.id]),
                    "wall": mat(self.wall_materials[r.id]),
                }
                for r in self.rooms
            ],
            "doors": [
                {"id": d.id, "rooms": [d.room_a, d.room_b], "segment": [[d.x0, d.y0], [d.x1, d.y1]], "width_m": d.width}
                for d in self.doors
            ],
            "objects": [
                {
                    "id": o.id,
                    "category": o.category,
                    "room_id": o.room_id,
                    "room_type": self.rooms[o.room_id].type,
                    "bbox_min": [round(float(v), 4) for v in o.bbox_min],
                    "bbox_max": [round(float(v), 4) for v in o.bbox_max],
                    "yaw": round(o.yaw, 6),
                    "misplaced": o.misplaced,
                }
                for o in self.objects
            ],
            "decor": [
                {"room_id": d.room_id, "kind": d.kind, "bbox_min": [round(float(v), 4) for v in lo], "bbox_max": [round(float(v), 4) for v in hi]}
                for d in self.decor
                for lo, hi in [parts_bbox(d.parts)]
            ],
            "lighting": {
                "direction": list(self.lighting.direction),
                "color": list(self.lighting.color),
                "ambient": self.lighting.ambient,
                "diffuse": self.lighting.diffuse,
                "specular": self.lighting.specular,
            },
        }


def generate_house(split: str, index: int, scene_cfg) -> House:
    """The house `index` of `split`: deterministic for a given scene config."""
    seed = house_seed(split, index)
    rooms, doors = plan_rooms(scene_cfg, np.random.default_rng(seed))
    height = float(scene_cfg.wall_height_m)
    door_h = min(DOOR_HEIGHT_M, height - 0.25)
    walls = cut_walls(rooms, doors, height, door_h)
    look = surfaces(rooms, np.random.default_rng([seed, 1]))
    objects = furnish(rooms, doors, scene_cfg, np.random.default_rng([seed, 2]), np.random.default_rng([seed, 4]))
    house = House(seed, split, int(index), rooms, doors, walls, objects, look.floors, look.walls, look.ceiling,
                  look.lighting, height, door_height_m=door_h)
    house.decor = decorate(rooms, doors, objects, house.bounds, height, np.random.default_rng([seed, 3]))
    return house
