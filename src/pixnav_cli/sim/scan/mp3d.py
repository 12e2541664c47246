"""Matterport3D ``.house`` files (``house_segmentations``, also shipped beside habitat's MP3D .glb files).

An ASCII file: the line ``ASCII 1.1``, then one record a line, fields split by spaces, in the order of
MP3D's data_organization.md and habitat-sim's ``Mp3dSemanticScene.cpp`` (which the field offsets follow)::

    H name label #images #panoramas #vertices #surfaces #segments #objects #categories #regions #portals
      #levels 0 0 0 0 0 xlo ylo zlo xhi yhi zhi 0 0 0 0 0
    L level_index #regions label px py pz xlo ylo zlo xhi yhi zhi 0 0 0 0 0
    R region_index level_index 0 0 label px py pz xlo ylo zlo xhi yhi zhi height 0 0 0 0
    C category_index category_mapping_index category_mapping_name mpcat40_index mpcat40_name 0 0 0 0 0
    O object_index region_index category_index px py pz a0x a0y a0z a1x a1y a1z r0 r1 r2 0 0 0 0 0 0 0 0

``P`` (portals and panoramas), ``S`` (surfaces), ``V`` (their polygon vertices), ``I`` (images) and ``E``
(segments) are checked for their record letter and skipped. Coordinates stay as in the file: z up,
metres. A raw category name stores its spaces as ``#``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError

HEADER = "ASCII 1.1"
REGION_TYPES = {
    "a": "bathroom", "b": "bedroom", "c": "closet", "d": "dining room", "e": "entryway/foyer/lobby",
    "f": "familyroom", "g": "garage", "h": "hallway", "i": "library", "j": "laundryroom/mudroom",
    "k": "kitchen", "l": "living room", "m": "meetingroom/conferenceroom", "n": "lounge", "o": "office",
    "p": "porch/terrace/deck/driveway", "r": "rec/game", "s": "stairs", "t": "toilet",
    "u": "utilityroom/toolroom", "v": "tv", "w": "workout/gym/exercise", "x": "outdoor", "y": "balcony",
    "z": "other room", "B": "bar", "C": "classroom", "D": "dining booth", "S": "spa/sauna", "Z": "junk",
    "-": "no label",
}  # fmt: skip
_MIN_FIELDS = {"H": 24, "L": 13, "R": 16, "C": 6, "O": 16}  # record letter included
_SKIPPED = frozenset("PSVIE")
_FIX = "the file is damaged: take it again from MP3D's house_segmentations (or habitat's mp3d) archive"


@dataclass
class MP3DLevel:
    index: int
    label: str
    position: np.ndarray  # (3,) z up, metres
    bbox_lo: np.ndarray  # (3,)
    bbox_hi: np.ndarray  # (3,)


@dataclass
class MP3DRegion:
    index: int
    level_index: int  # -1 = on no level
    label_code: str  # one character of REGION_TYPES
    position: np.ndarray  # (3,)
    bbox_lo: np.ndarray  # (3,)
    bbox_hi: np.ndarray  # (3,)
    height_m: float

    @property
    def room_type(self) -> str:
        return REGION_TYPES[self.label_code]


@dataclass
class MP3DCategory:
    index: int
    raw_index: int  # category_mapping_index: the row of MP3D's category_mapping.tsv
    raw_name: str  # category_mapping_name, with spaces
    mpcat40_index: int
    mpcat40_name: str


@dataclass
class MP3DObject:
    index: int
    region_index: int  # -1 = in no region
    category_index: int  # -1 = no category
    raw_name: str  # "" without a category
    mpcat40_name: str  # "" without a category
    center: np.ndarray  # (3,) of the oriented box
    axes: np.ndarray  # (3, 3) rows: the file's a0, a1, and a0 x a1
    radii: np.ndarray  # (3,) half-extents along those axes

    @property
    def bbox_lo(self) -> np.ndarray:
        return self.center - self._half_extent()

    @property
    def bbox_hi(self) -> np.ndarray:
        return self.center + self._half_extent()

    def _half_extent(self) -> np.ndarray:
        """(3,) world half-size of the oriented box: each radius along its axis, projected on x, y, z."""
        return np.abs(self.axes).T @ self.radii


@dataclass
class MP3DHouse:
    name: str
    label: str
    bbox_lo: np.ndarray  # (3,)
    bbox_hi: np.ndarray  # (3,)
    levels: list[MP3DLevel] = field(default_factory=list)
    regions: list[MP3DRegion] = field(default_factory=list)
    categories: list[MP3DCategory] = field(default_factory=list)
    objects: list[MP3DObject] = field(default_factory=list)


def read_house(path: str | os.PathLike) -> MP3DHouse:
    """Levels, regions, categories and objects of a ``.house`` file."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read the MP3D house file {path} ({err}); check the path") from None
    if not lines or lines[0].strip() != HEADER:
        first = lines[0][:40] if lines else ""
        raise InputError(
            f"{path}: line 1 is {first!r}, not {HEADER!r}: not an MP3D .house file; pass a .house file"
        )
    house: MP3DHouse | None = None
    pending: list[tuple[int, list[str]]] = []  # object lines, resolved once every category is known
    for number, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens or tokens[0] in _SKIPPED:
            continue
        where = f"{path}:{number}"
        _check_fields(tokens, where)
        try:
            if tokens[0] == "H":
                if house is not None:
                    raise InputError(f"{where}: a second H line; {_FIX}")
                house = _house(tokens)
                continue
            if house is None:
                raise InputError(f"{where}: a {tokens[0]} record before the H line; {_FIX}")
            if tokens[0] == "L":
                house.levels.append(_level(tokens))
            elif tokens[0] == "R":
                house.regions.append(_region(tokens, where))
            elif tokens[0] == "C":
                house.categories.append(_category(tokens))
            else:
                pending.append((number, tokens))
        except ValueError as err:
            raise InputError(f"{where}: bad {tokens[0]} record ({err}); {_FIX}") from None
    if house is None:
        raise InputError(f"{path}: no H line; {_FIX}")
    categories = {c.index: c for c in house.categories}
    for number, tokens in pending:
        try:
            house.objects.append(_object(tokens, categories, f"{path}:{number}"))
        except ValueError as err:
            raise InputError(f"{path}:{number}: bad O record ({err}); {_FIX}") from None
    return house


def write_house(house: MP3DHouse, path: str | os.PathLike) -> None:
    """Write ``house`` as a ``.house`` file of H, L, R, C and O lines, as habitat-sim reads them."""
    lines = [HEADER, _house_line(house)]
    lines += [_level_line(lv, sum(r.level_index == lv.index for r in house.regions)) for lv in house.levels]
    lines += [_region_line(r) for r in house.regions]
    lines += [_category_line(c) for c in house.categories]
    lines += [_object_line(o) for o in house.objects]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _check_fields(tokens: list[str], where: str) -> None:
    kind = tokens[0]
    if kind not in _MIN_FIELDS:
        raise InputError(f"{where}: unknown record {kind!r} (MP3D records are H L R P S V I C O E); {_FIX}")
    if len(tokens) < _MIN_FIELDS[kind]:
        raise InputError(
            f"{where}: a {kind} record needs {_MIN_FIELDS[kind] - 1} fields, this one has "
            f"{len(tokens) - 1}; {_FIX}"
        )


def _vec(tokens: list[str], start: int) -> np.ndarray:
    return np.array([float(t) for t in tokens[start : start + 3]], np.float64)


def _house(t: list[str]) -> MP3DHouse:
    return MP3DHouse(name=t[1], label=t[2], bbox_lo=_vec(t, 18), bbox_hi=_vec(t, 21))


def _level(t: list[str]) -> MP3DLevel:
    return MP3DLevel(int(t[1]), t[3], _vec(t, 4), _vec(t, 7), _vec(t, 10))


def _region(t: list[str], where: str) -> MP3DRegion:
    if t[5] not in REGION_TYPES:
        raise InputError(
            f"{where}: region label {t[5]!r} is none of MP3D's codes ({''.join(REGION_TYPES)}); {_FIX}"
        )
    return MP3DRegion(int(t[1]), int(t[2]), t[5], _vec(t, 6), _vec(t, 9), _vec(t, 12), float(t[15]))


def _category(t: list[str]) -> MP3DCategory:
    return MP3DCategory(int(t[1]), int(t[2]), t[3].replace("#", " "), int(t[4]), t[5])


def _object(t: list[str], categories: dict[int, MP3DCategory], where: str) -> MP3DObject:
    cat_index = int(t[3])
    if cat_index >= 0 and cat_index not in categories:
        raise InputError(f"{where}: object names category {cat_index}, which no C line defines; {_FIX}")
    cat = categories.get(cat_index)
    a0, a1 = _vec(t, 7), _vec(t, 10)
    return MP3DObject(
        index=int(t[1]),
        region_index=int(t[2]),
        category_index=cat_index,
        raw_name=cat.raw_name if cat else "",
        mpcat40_name=cat.mpcat40_name if cat else "",
        center=_vec(t, 4),
        axes=np.stack([a0, a1, np.cross(a0, a1)]),
        radii=_vec(t, 13),
    )


def _house_line(h: MP3DHouse) -> str:
    counts = [0, 0, 0, 0, 0, len(h.objects), len(h.categories), len(h.regions), 0, len(h.levels)]
    return _join("H", _token(h.name), _token(h.label), *counts, *[0] * 5, *h.bbox_lo, *h.bbox_hi, *[0] * 5)


def _level_line(lv: MP3DLevel, n_regions: int) -> str:
    return _join("L", lv.index, n_regions, _token(lv.label), *lv.position, *lv.bbox_lo, *lv.bbox_hi, *[0] * 5)


def _region_line(r: MP3DRegion) -> str:
    if r.label_code not in REGION_TYPES:
        raise InputError(
            f"region {r.index}: label {r.label_code!r} is none of MP3D's codes; use one of REGION_TYPES"
        )
    head = ("R", r.index, r.level_index, 0, 0, r.label_code)
    return _join(*head, *r.position, *r.bbox_lo, *r.bbox_hi, r.height_m, *[0] * 4)


def _category_line(c: MP3DCategory) -> str:
    raw = _token(c.raw_name.replace(" ", "#"))
    return _join("C", c.index, c.raw_index, raw, c.mpcat40_index, _token(c.mpcat40_name), *[0] * 5)


def _object_line(o: MP3DObject) -> str:
    head = ("O", o.index, o.region_index, o.category_index)
    return _join(*head, *o.center, *o.axes[0], *o.axes[1], *o.radii, *[0] * 8)


def _token(text: str) -> str:
    if not text or any(c.isspace() for c in text):
        raise InputError(
            f"{text!r} cannot be one .house field: use a non-empty name without spaces ('-' if none)"
        )
    return text


def _join(*fields: object) -> str:
    return " ".join(_fmt(f) for f in fields)


def _fmt(value: object) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, int | np.integer):
        return str(int(value))
    return repr(float(value))  # shortest text that reads back to the same float
