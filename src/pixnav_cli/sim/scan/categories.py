"""Scan object names -> pixnav categories, through the table in ``data/categories.tsv`` (users extend or
override it with ``scene.category_map``)."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from pixnav_cli.errors import InputError
from pixnav_cli.sim.semantics import CATEGORIES

SHIPPED = Path(__file__).with_name("data") / "categories.tsv"


def normalise(name: str) -> str:
    """'Chair_2' -> 'chair', 'chair_3_1' -> 'chair', 'TV Monitor' -> 'tv_monitor', 'potted-plant.001' -> 'potted_plant'."""
    n = re.sub(r"[\s\-]+", "_", name.strip().lower())
    n = re.sub(r"\.\d+$", "", n)  # Blender's duplicate suffix
    return re.sub(r"(_?\d+)+$", "", n)


def _read(path: Path) -> dict[str, str | None]:
    table: dict[str, str | None] = {}
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise InputError(f"cannot read the category map {path} ({e.strerror}): fix scene.category_map") from None
    for k, line in enumerate(lines, 1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split("\t")
        if len(parts) != 2:
            raise InputError(f"{path}:{k}: expected '<name> TAB <category>', got {line!r}: fix that line")
        name, cat = normalise(parts[0]), parts[1].strip()
        if cat != "-" and cat not in CATEGORIES:
            raise InputError(f"{path}:{k}: unknown category {cat!r}: use one of {', '.join(CATEGORIES)} or '-'")
        table[name] = None if cat == "-" else cat
    return table


def _stamp(path: str | None) -> tuple:
    if not path:
        return ()
    try:
        st = Path(path).stat()
        return (st.st_size, st.st_mtime_ns)
    except OSError:
        return ()


@lru_cache(maxsize=8)
def _table(override: str | None, stamp: tuple) -> dict[str, str | None]:
    table = _read(SHIPPED)
    if override:
        table.update(_read(Path(override)))
    return table


def category_table(override: str | None = None) -> dict[str, str | None]:
    """The shipped table with `override`'s lines on top (read again when the file changes)."""
    return _table(override, _stamp(override))


def map_sha256(override: str | None) -> str | None:
    """sha256 of the override file (what a store records of it), None without one."""
    if not override:
        return None
    import hashlib

    try:
        return hashlib.sha256(Path(override).read_bytes()).hexdigest()
    except OSError as e:
        raise InputError(f"cannot read the category map {override} ({e.strerror}): fix scene.category_map") from None


def map_category(raw: str, override: str | None = None) -> str | None:
    """Our category for a scan's object name, or None (unlabelled)."""
    return category_table(override).get(normalise(raw))
