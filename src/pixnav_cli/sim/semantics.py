"""Semantic categories of house objects and their integer ids.

Semantic id 0 means *structure or nothing*: floor, walls, ceiling, door frames and the void outside the
house all render as 0 in ``Observation.semantic`` (and as instance 0 in ``Observation.instance``). Object
categories are numbered from 1 in the order of :data:`CATEGORIES`, so the six ObjectNav categories get
ids 1-6.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.errors import InputError

#: the six ObjectNav goal categories (Habitat ObjectNav challenge), ids 1-6
OBJECTNAV_CATEGORIES: tuple[str, ...] = ("bed", "chair", "sofa", "toilet", "tv_monitor", "plant")

#: every object category the house generator places; the id of CATEGORIES[i] is i + 1
CATEGORIES: tuple[str, ...] = OBJECTNAV_CATEGORIES + (
    "table",
    "cabinet",
    "sink",
    "bathtub",
    "refrigerator",
    "counter",
    "shelf",
    "wardrobe",
    "desk",
    "stove",
)

#: semantic id of floor, walls, ceiling and background
STRUCTURE_ID = 0

_IDS = {name: i + 1 for i, name in enumerate(CATEGORIES)}


def category_id(name: str) -> int:
    """Semantic id (>= 1) of an object category name."""
    try:
        return _IDS[name]
    except KeyError:
        raise InputError(f"unknown object category '{name}': use one of {', '.join(CATEGORIES)}") from None


def semantic_lut(objects) -> np.ndarray:
    """(max instance id + 1,) int16: the semantic id of each object's instance id (0 elsewhere), so an
    instance image becomes a semantic image by indexing."""
    lut = np.zeros(max([o.id for o in objects], default=0) + 1, np.int16)
    for o in objects:
        lut[o.id] = category_id(o.category)
    return lut


def category_name(cid: int) -> str:
    """Inverse of :func:`category_id`; 0 gives 'structure'."""
    if cid == STRUCTURE_ID:
        return "structure"
    if not 1 <= cid <= len(CATEGORIES):
        raise InputError(f"unknown semantic id {cid}: ids run from 0 (structure) to {len(CATEGORIES)}")
    return CATEGORIES[cid - 1]


#: a fixed, readable colour (RGB uint8) per semantic id, for colour-mapped semantic images and maps
PALETTE: tuple[tuple[int, int, int], ...] = (
    (40, 40, 40),  # structure
    (230, 25, 75),  # bed
    (60, 180, 75),  # chair
    (255, 160, 20),  # sofa
    (0, 130, 200),  # toilet
    (145, 30, 180),  # tv_monitor
    (170, 255, 195),  # plant
    (170, 110, 40),  # table
    (240, 50, 230),  # cabinet
    (70, 240, 240),  # sink
    (0, 128, 128),  # bathtub
    (210, 245, 60),  # refrigerator
    (128, 128, 0),  # counter
    (250, 190, 212),  # shelf
    (128, 0, 0),  # wardrobe
    (255, 215, 180),  # desk
    (0, 0, 128),  # stove
)
