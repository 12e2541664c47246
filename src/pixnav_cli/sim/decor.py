"""Decoration without a semantic category: windows, paintings, mirrors, ceiling lamps and rugs.

They render as structure (semantic 0, instance 0) and never block the agent, but give rooms the
landmarks real homes have: a policy learns more from a wall with a window or a painting than from
bare paint. Parts are world-frame primitives, like furniture parts.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.sim.elements import WALL_THICKNESS_M, Decor, Door, Part, Room, SceneObject
from pixnav_cli.sim.palette import ART, FRAMES, GLASS, RUGS, rgba


def _box(center, half, color) -> Part:
    return Part("box", tuple(float(v) for v in center), tuple(float(v) for v in half), 0.0, color)


def _sides(r: Room):
    """(side, line, along lo, along hi, inward normal) of the room's four walls, on the inner faces."""
    h = WALL_THICKNESS_M / 2
    return [
        (0, r.x0 + h, r.y0 + h, r.y1 - h, (1.0, 0.0)),
        (1, r.x1 - h, r.y0 + h, r.y1 - h, (-1.0, 0.0)),
        (2, r.y0 + h, r.x0 + h, r.x1 - h, (0.0, 1.0)),
        (3, r.y1 - h, r.x0 + h, r.x1 - h, (0.0, -1.0)),
    ]


def _blocked_spans(r: Room, side, line, doors: list[Door], objects: list[SceneObject], z_lo: float, reach: float = 0.8):
    """Intervals along a wall covered by doorways or by objects taller than z_lo standing near it."""
    spans = []
    vertical = side in (0, 1)
    for d in doors:
        if r.id in (d.room_a, d.room_b) and (d.axis == "y") == vertical:
            dl = d.x0 if vertical else d.y0
            if abs(dl - (r.x0 if side == 0 else r.x1 if side == 1 else r.y0 if side == 2 else r.y1)) < 1e-6:
                lo, hi = (d.y0, d.y1) if vertical else (d.x0, d.x1)
                spans.append((lo - 0.15, hi + 0.15))
    for o in objects:
        if o.room_id != r.id or o.bbox_max[2] <= z_lo:
            continue
        near = (o.bbox_min[0] - line if side == 0 else line - o.bbox_max[0]) if vertical else \
               (o.bbox_min[1] - line if side == 2 else line - o.bbox_max[1])
        if near < reach:
            spans.append((o.bbox_min[1], o.bbox_max[1]) if vertical else (o.bbox_min[0], o.bbox_max[0]))
    return spans


def _free_spot(rng, lo, hi, width, spans, tries=20):
    for _ in range(tries):
        if hi - lo < width:
            return None
        c = rng.uniform(lo + width / 2, hi - width / 2)
        if all(c + width / 2 <= a or c - width / 2 >= b for a, b in spans):
            return c
    return None


def _on_wall(side, line, along, offset, z, normal) -> np.ndarray:
    """World point `offset` metres in front of a wall's inner face."""
    if side in (0, 1):
        return np.array([line + normal[0] * offset, along, z])
    return np.array([along, line + normal[1] * offset, z])


def _flat_half(side, w, thick, h) -> tuple[float, float, float]:
    return (thick, w / 2, h / 2) if side in (0, 1) else (w / 2, thick, h / 2)


def _window(rng, side, line, c, normal, width) -> list[Part]:
    z0, z1 = rng.uniform(0.8, 1.0), rng.uniform(1.9, 2.1)
    zc, hh = (z0 + z1) / 2, z1 - z0
    frame = rgba(FRAMES[rng.integers(2)])
    parts = [
        _box(_on_wall(side, line, c, 0.015, zc, normal), _flat_half(side, width + 0.1, 0.015, hh + 0.1), frame),
        _box(_on_wall(side, line, c, 0.032, zc, normal), _flat_half(side, width, 0.003, hh), GLASS),
        _box(_on_wall(side, line, c, 0.04, zc, normal), _flat_half(side, 0.04, 0.006, hh), frame),
        _box(_on_wall(side, line, c, 0.07, z0 - 0.04, normal), _flat_half(side, width + 0.16, 0.07, 0.02), frame),
    ]
    if width > 1.0:  # a horizontal transom
        parts.append(_box(_on_wall(side, line, c, 0.04, z0 + 0.7 * hh, normal), _flat_half(side, width, 0.006, 0.02), frame))
    return parts


def _painting(rng, side, line, c, normal, width, height, zc) -> list[Part]:
    frame = rgba(FRAMES[rng.integers(len(FRAMES))])
    parts = [_box(_on_wall(side, line, c, 0.015, zc, normal), _flat_half(side, width, 0.015, height), frame)]
    # abstract art: a background and two or three colour blocks
    bg = ART[rng.integers(len(ART))]
    parts.append(_box(_on_wall(side, line, c, 0.032, zc, normal), _flat_half(side, width - 0.08, 0.003, height - 0.08), rgba(bg)))
    for _ in range(int(rng.integers(2, 4))):
        bw, bh = rng.uniform(0.15, 0.5) * width, rng.uniform(0.15, 0.5) * height
        bc = c + rng.uniform(-1, 1) * (width - 0.1 - bw) / 2
        bz = zc + rng.uniform(-1, 1) * (height - 0.1 - bh) / 2
        parts.append(_box(_on_wall(side, line, bc, 0.036, bz, normal), _flat_half(side, bw, 0.002, bh), rgba(ART[rng.integers(len(ART))])))
    return parts


def decorate(rooms: list[Room], doors: list[Door], objects: list[SceneObject], bounds, height: float,
             rng: np.random.Generator) -> list[Decor]:
    """Windows on outside walls, paintings, a ceiling lamp per room and rugs in living rooms and bedrooms."""
    out: list[Decor] = []
    for r in rooms:
        taken = _windows(r, doors, objects, bounds, rng, out)
        _paintings(r, doors, objects, taken, rng, out)
        _mirrors(r, objects, out)
        out.append(_lamp(r, height))
        if r.type in ("living_room", "bedroom", "office", "dining_room") and rng.random() < 0.6:
            rug = _rug(r, rng)
            if rug is not None:
                out.append(rug)
    return out


def _windows(r: Room, doors, objects, bounds, rng, out: list[Decor]) -> dict[int, list]:
    """One or two windows on each outside wall (corridors: half of them); returns the spans taken per side."""
    xmin, ymin, xmax, ymax = bounds
    outline = {0: abs(r.x0 - xmin) < 1e-6, 1: abs(r.x1 - xmax) < 1e-6, 2: abs(r.y0 - ymin) < 1e-6, 3: abs(r.y1 - ymax) < 1e-6}
    taken: dict[int, list] = {}
    for side, line, lo, hi, normal in _sides(r):
        taken[side] = _blocked_spans(r, side, line, doors, objects, z_lo=0.85)
        if not outline[side] or r.type == "corridor" and rng.random() < 0.5:
            continue
        n_win = 1 if hi - lo < 3.2 or r.type == "bathroom" else 2
        for _ in range(n_win):
            width = min(rng.uniform(0.8, 1.5), (hi - lo) / n_win - 0.5) if r.type != "bathroom" else rng.uniform(0.5, 0.7)
            c = _free_spot(rng, lo + 0.25, hi - 0.25, width + 0.2, taken[side]) if width > 0.45 else None
            if c is not None:
                out.append(Decor(r.id, "window", _window(rng, side, line, c, normal, width)))
                taken[side].append((c - width / 2 - 0.1, c + width / 2 + 0.1))
    return taken


def _paintings(r: Room, doors, objects, taken: dict[int, list], rng, out: list[Decor]) -> None:
    """Up to two paintings on free stretches of wall (none in bathrooms)."""
    n_art = 0 if r.type == "bathroom" else int(rng.integers(0, 3))
    for _ in range(n_art):
        side, line, lo, hi, normal = _sides(r)[rng.integers(4)]
        width, hgt = rng.uniform(0.4, 1.1), rng.uniform(0.35, 0.8)
        spans = taken[side] + _blocked_spans(r, side, line, doors, objects, z_lo=1.05, reach=0.5)
        c = _free_spot(rng, lo + 0.2, hi - 0.2, width + 0.1, spans)
        if c is not None:
            out.append(Decor(r.id, "painting", _painting(rng, side, line, c, normal, width, hgt, rng.uniform(1.45, 1.7))))
            taken[side].append((c - width / 2 - 0.05, c + width / 2 + 0.05))


def _mirrors(r: Room, objects, out: list[Decor]) -> None:
    """A mirror on the wall above each bathroom basin."""
    for o in objects:
        if o.room_id == r.id and o.category == "sink" and r.type == "bathroom":
            back = np.array([np.sin(o.yaw), -np.cos(o.yaw)])
            half = np.abs(back) @ (o.bbox_max[:2] - o.bbox_min[:2]) / 2
            width = float(np.abs(back[::-1]) @ (o.bbox_max[:2] - o.bbox_min[:2]))
            c = o.center[:2] + back * (half - 0.012)
            out.append(Decor(r.id, "mirror", [
                Part("box", (float(c[0]), float(c[1]), 1.5), (width / 2 + 0.02, 0.01, 0.32), o.yaw, rgba(FRAMES[0])),
                Part("box", (float(c[0] - back[0] * 0.012), float(c[1] - back[1] * 0.012), 1.5), (width / 2 - 0.02, 0.004, 0.28),
                     o.yaw, rgba((0.70, 0.80, 0.86))),
            ]))


def _lamp(r: Room, height: float) -> Decor:
    cx, cy = r.center
    lamp = rgba((0.98, 0.97, 0.9))
    return Decor(r.id, "lamp", [
        Part("cylinder", (float(cx), float(cy), height - 0.02), (0.22, 0.22, 0.02), 0.0, lamp),
        Part("cylinder", (float(cx), float(cy), height - 0.045), (0.16, 0.16, 0.006), 0.0, rgba((1.0, 1.0, 0.96))),
    ])


def _rug(r: Room, rng) -> Decor | None:
    """A bordered rug at least 0.5 m from the walls, or None when the room is too small for one."""
    x0, y0, x1, y1 = r.interior()
    w = min(rng.uniform(1.4, 2.6), (x1 - x0) - 1.0)
    d = min(rng.uniform(1.0, 1.8), (y1 - y0) - 1.0)
    if not (w > 0.8 and d > 0.6):
        return None
    px = rng.uniform(x0 + 0.5 + w / 2, x1 - 0.5 - w / 2) if x1 - x0 - 1.0 > w else (x0 + x1) / 2
    py = rng.uniform(y0 + 0.5 + d / 2, y1 - 0.5 - d / 2) if y1 - y0 - 1.0 > d else (y0 + y1) / 2
    base, edge = RUGS[rng.integers(len(RUGS))], RUGS[rng.integers(len(RUGS))]
    return Decor(r.id, "rug", [
        _box((px, py, 0.004), (w / 2, d / 2, 0.004), rgba(edge)),
        _box((px, py, 0.0085), (w / 2 - 0.12, d / 2 - 0.12, 0.0005), rgba(base)),
    ])
