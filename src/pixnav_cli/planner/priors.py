"""Object-room commonsense priors for the offline `prior` planner.

`ROOM_PRIORS[category][room_type]` is a hand-written guess of how likely a house's `category` is to be
found in a room of that type, the kind of knowledge the paper asks an LLM for. The numbers are commonsense,
not fitted to the simulator's generator (so offline results are not an upper bound made by peeking).
"""

from __future__ import annotations

from pixnav_cli.planner.types import normalize_name

ROOM_TYPES: tuple[str, ...] = (
    "bedroom",
    "living_room",
    "kitchen",
    "bathroom",
    "dining_room",
    "office",
    "corridor",
)

#: likelihood the object is in a room of that type; rooms not listed get UNLISTED
ROOM_PRIORS: dict[str, dict[str, float]] = {
    "bed": {"bedroom": 0.95, "living_room": 0.05},
    "chair": {"dining_room": 0.8, "office": 0.75, "kitchen": 0.5, "living_room": 0.5, "bedroom": 0.35},
    "sofa": {"living_room": 0.9, "office": 0.15, "bedroom": 0.1},
    "toilet": {"bathroom": 0.95},
    "tv_monitor": {"living_room": 0.8, "office": 0.6, "bedroom": 0.4, "kitchen": 0.1},
    "plant": {"living_room": 0.6, "corridor": 0.4, "dining_room": 0.35, "office": 0.3, "bedroom": 0.2, "kitchen": 0.2, "bathroom": 0.1},
    "table": {"dining_room": 0.9, "living_room": 0.5, "kitchen": 0.5, "office": 0.3, "bedroom": 0.15},
    "cabinet": {"kitchen": 0.7, "bathroom": 0.5, "living_room": 0.3, "office": 0.3, "bedroom": 0.3, "dining_room": 0.3, "corridor": 0.2},
    "sink": {"bathroom": 0.9, "kitchen": 0.85},
    "bathtub": {"bathroom": 0.9},
    "refrigerator": {"kitchen": 0.95},
    "counter": {"kitchen": 0.9, "bathroom": 0.3},
    "shelf": {"living_room": 0.5, "office": 0.6, "bedroom": 0.3, "kitchen": 0.3, "corridor": 0.2},
    "wardrobe": {"bedroom": 0.9, "corridor": 0.2},
    "desk": {"office": 0.9, "bedroom": 0.4},
    "stove": {"kitchen": 0.95},
}
UNLISTED = 0.02

#: what people (and VLMs) call things, mapped to the category names above
SYNONYMS: dict[str, str] = {
    "couch": "sofa",
    "settee": "sofa",
    "tv": "tv_monitor",
    "television": "tv_monitor",
    "monitor": "tv_monitor",
    "screen": "tv_monitor",
    "potted_plant": "plant",
    "houseplant": "plant",
    "fridge": "refrigerator",
    "closet": "wardrobe",
    "bookshelf": "shelf",
    "bookcase": "shelf",
    "tub": "bathtub",
    "bath": "bathtub",
    "oven": "stove",
    "cooker": "stove",
    "armchair": "chair",
    "stool": "chair",
    "beds": "bed",
    "chairs": "chair",
    "plants": "plant",
}

#: room names VLMs use, mapped to ROOM_TYPES
ROOM_SYNONYMS: dict[str, str] = {
    "lounge": "living_room",
    "family_room": "living_room",
    "sitting_room": "living_room",
    "livingroom": "living_room",
    "study": "office",
    "home_office": "office",
    "hallway": "corridor",
    "hall": "corridor",
    "entryway": "corridor",
    "restroom": "bathroom",
    "washroom": "bathroom",
    "toilet": "bathroom",
    "dining_area": "dining_room",
    "master_bedroom": "bedroom",
    "kids_room": "bedroom",
}


def canonical_object(name: str) -> str:
    key = normalize_name(name)
    return SYNONYMS.get(key, key)


def canonical_room(name: str) -> str:
    key = normalize_name(name)
    return ROOM_SYNONYMS.get(key, key)


#: the room type of a scan's room nobody annotated (sim.scan.scan.UNKNOWN_ROOM)
UNKNOWN_ROOM = "unknown"


def room_prior(target: str, room_type: str) -> float:
    """P(target is in a room of this type), by commonsense; UNLISTED for pairs the table does not name.

    A room of unknown type (a scan without room labels) gets the mean over the room types, so it is
    neither favoured nor ruled out; the commands that run on such scans say so when they start."""
    table = ROOM_PRIORS.get(canonical_object(target))
    if table is None:
        return UNLISTED
    rtype = canonical_room(room_type)
    if rtype == UNKNOWN_ROOM:
        return float(sum(table.get(r, UNLISTED) for r in ROOM_TYPES) / len(ROOM_TYPES))
    return table.get(rtype, UNLISTED)


def mentions(objects: list[str], target: str) -> bool:
    """True if the target (or a synonym of it) is among the objects."""
    want = canonical_object(target)
    return any(canonical_object(o) == want for o in objects)
