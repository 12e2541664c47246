"""Surfaces and light: each room's floor and wall finish, the ceiling and the house's light, drawn per house.

Textures for these materials are made by :mod:`pixnav_cli.sim.textures`; the colours come from
:mod:`pixnav_cli.sim.palette`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pixnav_cli.sim.elements import Lighting, Material, Room
from pixnav_cli.sim.palette import CARPETS, FLOOR_WOODS, PAINTS, TILES, jitter

_FLOOR_KINDS = {
    "bedroom": ("wood", "carpet"), "bathroom": ("tile",), "kitchen": ("tile", "wood"),
    "living_room": ("wood", "carpet", "wood"), "dining_room": ("wood", "tile"), "office": ("carpet", "wood"),
    "corridor": ("wood", "tile"),
}


class Surfaces(NamedTuple):
    """The look of one house."""

    floors: dict[int, Material]  # room id -> floor
    walls: dict[int, Material]  # room id -> walls on that room's side
    ceiling: Material
    lighting: Lighting


def floor_material(rng: np.random.Generator, room_type: str) -> Material:
    kinds = _FLOOR_KINDS[room_type]
    kind = kinds[rng.integers(len(kinds))]
    seed = int(rng.integers(2**31))
    if kind == "wood":
        c = jitter(rng, FLOOR_WOODS[rng.integers(len(FLOOR_WOODS))])
        return Material("wood", c, jitter(rng, tuple(v * 0.75 for v in c), 0.02), float(rng.uniform(1.2, 2.0)), seed)
    if kind == "tile":
        c = jitter(rng, TILES[rng.integers(len(TILES))])
        grout = jitter(rng, tuple(v * 0.7 for v in c), 0.02)
        return Material("tile", c, grout, float(rng.choice([0.3, 0.4, 0.5, 0.6])), seed)
    c = jitter(rng, CARPETS[rng.integers(len(CARPETS))])
    return Material("carpet", c, jitter(rng, tuple(v * 0.85 for v in c), 0.02), 1.0, seed)


def wall_material(rng: np.random.Generator, room_type: str) -> Material:
    seed = int(rng.integers(2**31))
    c = jitter(rng, PAINTS[rng.integers(len(PAINTS))], 0.03)
    if room_type in ("bathroom", "kitchen") and rng.random() < 0.5:
        t = jitter(rng, TILES[rng.integers(len(TILES))])
        return Material("tile", t, jitter(rng, tuple(v * 0.8 for v in t), 0.02), float(rng.choice([0.15, 0.2, 0.3])), seed)
    if room_type in ("bedroom", "living_room", "office") and rng.random() < 0.25:
        return Material("stripes", c, jitter(rng, tuple(v * 0.88 for v in c), 0.03), float(rng.uniform(0.2, 0.5)), seed)
    return Material("paint", c, jitter(rng, tuple(v * 0.96 for v in c), 0.01), 2.0, seed)


def ceiling_material(rng: np.random.Generator) -> Material:
    return Material("paint", jitter(rng, (0.96, 0.96, 0.94), 0.02), (0.93, 0.93, 0.91), 2.0, int(rng.integers(2**31)))


def lighting(rng: np.random.Generator) -> Lighting:
    az = rng.uniform(0, 2 * np.pi)
    el = rng.uniform(np.radians(35), np.radians(80))
    d = (float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el)))
    warm = rng.uniform(-0.08, 0.08)
    color = (1.0, float(np.clip(1.0 - abs(warm) * 0.5, 0, 1)), float(np.clip(1.0 - warm, 0, 1)))
    return Lighting(d, color, float(rng.uniform(0.55, 0.75)), float(rng.uniform(0.3, 0.5)), float(rng.uniform(0.0, 0.08)))


def surfaces(rooms: list[Room], rng: np.random.Generator) -> Surfaces:
    """Every floor (in room order), then every wall finish, the ceiling and the light, all from `rng`."""
    floors = {r.id: floor_material(rng, r.type) for r in rooms}
    walls = {r.id: wall_material(rng, r.type) for r in rooms}
    ceiling = ceiling_material(rng)
    return Surfaces(floors, walls, ceiling, lighting(rng))
