"""Furniture pieces: each builder draws one object's size and colours and returns it as primitives.

Every builder returns a :class:`Piece` whose parts are in the object's *local* frame: origin at the centre
of its footprint on the floor, +x across its width, +y towards its front (the side a person approaches),
z up. :mod:`pixnav_cli.sim.placement` rotates the local frame by ``yaw`` about z and moves it into a room;
:mod:`pixnav_cli.sim.furnishing` decides which pieces go where.
"""

from __future__ import annotations

from typing import NamedTuple

from pixnav_cli.sim.palette import (
    BEDDING,
    BOOKS,
    CERAMIC,
    DARK,
    FABRICS,
    FURNITURE_WOODS,
    GREENS,
    METAL,
    PAINTED,
    POTS,
    STONES,
    pick,
    rgba,
)


class LocalPart(NamedTuple):
    """One primitive in an object's local frame; shape, size and rgba as in :class:`~pixnav_cli.sim.elements.Part`."""

    shape: str  # 'box', 'cylinder' or 'sphere'
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # half extents; (radius, radius, half height); (radius,) * 3
    rgba: tuple[float, float, float, float]


class Piece(NamedTuple):
    """A built object: its footprint (width along local x, depth along local y, metres) and its parts."""

    width: float
    depth: float
    parts: list[LocalPart]


def _box(x0, y0, z0, x1, y1, z1, color) -> LocalPart:
    return LocalPart("box", ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2), color)


def _cyl(x, y, z0, z1, r, color) -> LocalPart:
    return LocalPart("cylinder", (x, y, (z0 + z1) / 2), (r, r, (z1 - z0) / 2), color)


def _sphere(x, y, z, r, color) -> LocalPart:
    return LocalPart("sphere", (x, y, z), (r, r, r), color)


# ----------------------------------------------------------------------------------------- builders

def bed(rng, single: bool = False) -> Piece:
    double = not single and rng.random() < 0.6
    w = rng.uniform(1.4, 1.8) if double else rng.uniform(0.9, 1.05)
    d = rng.uniform(2.0, 2.15)
    fh, mh, hb = rng.uniform(0.22, 0.34), 0.2, rng.uniform(0.85, 1.15)
    wood, sheet, blanket = pick(rng, FURNITURE_WOODS), pick(rng, BEDDING[:1] + BEDDING, 0.02), pick(rng, BEDDING + FABRICS)
    x, y = w / 2, d / 2
    parts = [
        _box(-x, -y + 0.06, 0.0, x, y, fh, wood),
        _box(-x + 0.03, -y + 0.08, fh, x - 0.03, y - 0.03, fh + mh, sheet),
        _box(-x + 0.01, -y + 0.75, fh + 0.04, x - 0.01, y - 0.01, fh + mh + 0.03, blanket),
        _box(-x - 0.02, -y, 0.0, x + 0.02, -y + 0.07, hb, wood),
        _box(-x, y - 0.05, 0.0, x, y, fh + 0.12, wood),
    ]
    npil = 2 if double else 1
    pw = (w - 0.2) / npil
    for i in range(npil):
        px0 = -x + 0.1 + i * pw
        parts.append(_box(px0 + 0.03, -y + 0.14, fh + mh, px0 + pw - 0.03, -y + 0.5, fh + mh + 0.12, sheet))
    return Piece(w, d, parts)


def office_chair(rng, size: float | None = None) -> list[LocalPart]:
    """Only the parts: it takes the footprint of the chair it replaces (`size` square)."""
    s = size if size is not None else rng.uniform(0.46, 0.52)
    sh, bh = rng.uniform(0.45, 0.5), rng.uniform(0.4, 0.55)
    fab, dark = pick(rng, FABRICS), rgba(DARK)
    h = s / 2
    return [
        _cyl(0.0, 0.0, 0.02, 0.05, h, dark),
        _cyl(0.0, 0.0, 0.05, sh - 0.04, 0.03, rgba(METAL)),
        _box(-h, -h, sh - 0.04, h, h, sh + 0.04, fab),
        _box(-0.04, -h, sh + 0.04, 0.04, -h + 0.05, sh + 0.15, dark),
        _box(-h + 0.03, -h, sh + 0.12, h - 0.03, -h + 0.07, sh + 0.12 + bh, fab),
    ]


def round_table(rng, diameter: float | None = None) -> Piece:
    dia = diameter if diameter is not None else rng.uniform(0.9, 1.25)
    h = rng.uniform(0.72, 0.77)
    top, base = pick(rng, FURNITURE_WOODS + STONES[:1]), pick(rng, FURNITURE_WOODS + PAINTED)
    return Piece(dia, dia, [
        _cyl(0.0, 0.0, h - 0.04, h, dia / 2, top),
        _cyl(0.0, 0.0, 0.03, h - 0.04, 0.05, base),
        _cyl(0.0, 0.0, 0.0, 0.03, min(0.3, dia / 3), base),
    ])


def chair(rng) -> Piece:
    s, sh, bh = rng.uniform(0.42, 0.5), rng.uniform(0.43, 0.48), rng.uniform(0.38, 0.5)
    frame = pick(rng, FURNITURE_WOODS + PAINTED)
    seat = frame if rng.random() < 0.5 else pick(rng, FABRICS)
    h, lg = s / 2, 0.025
    parts = [_box(sx * (h - 0.03) - lg, sy * (h - 0.03) - lg, 0.0, sx * (h - 0.03) + lg, sy * (h - 0.03) + lg, sh, frame)
             for sx in (-1, 1) for sy in (-1, 1)]
    parts.append(_box(-h, -h, sh, h, h, sh + 0.05, seat))
    parts.append(_box(-h, -h, sh + 0.05, h, -h + 0.05, sh + 0.05 + bh, frame))
    return Piece(s, s, parts)


def sofa(rng, armchair: bool = False) -> Piece:
    w = rng.uniform(0.8, 0.95) if armchair else rng.uniform(1.7, 2.4)
    d, bh, ah, aw = rng.uniform(0.85, 0.95), rng.uniform(0.75, 0.9), rng.uniform(0.55, 0.65), 0.17
    fab = pick(rng, FABRICS)
    cush = fab if rng.random() < 0.6 else pick(rng, FABRICS)
    x, y = w / 2, d / 2
    parts = [
        _box(-x + 0.05, -y + 0.05, 0.0, x - 0.05, y - 0.05, 0.08, rgba(DARK)),
        _box(-x + aw, -y + 0.2, 0.08, x - aw, y, 0.3, fab),
        _box(-x, -y, 0.08, x, -y + 0.22, bh, fab),
        _box(-x, -y, 0.08, -x + aw, y, ah, fab),
        _box(x - aw, -y, 0.08, x, y, ah, fab),
    ]
    n = 1 if armchair else (2 if w < 2.0 else 3)
    cw = (w - 2 * aw) / n
    for i in range(n):
        cx0 = -x + aw + i * cw
        parts.append(_box(cx0 + 0.01, -y + 0.22, 0.3, cx0 + cw - 0.01, y - 0.02, 0.44, cush))
    return Piece(w, d, parts)


def toilet(rng) -> Piece:
    white = rgba(CERAMIC)
    seat = white if rng.random() < 0.6 else pick(rng, [(0.1, 0.1, 0.1), (0.75, 0.6, 0.4)])
    parts = [
        _box(-0.12, -0.18, 0.0, 0.12, 0.2, 0.3, white),
        _cyl(0.0, 0.1, 0.22, 0.4, 0.19, white),
        _cyl(0.0, 0.1, 0.4, 0.43, 0.2, seat),
        _box(-0.2, -0.32, 0.36, 0.2, -0.12, 0.78, white),
        _box(-0.21, -0.33, 0.78, 0.21, -0.11, 0.8, white),
        _cyl(0.0, -0.22, 0.8, 0.815, 0.03, rgba(METAL)),
    ]
    return Piece(0.42, 0.66, parts)


def tv_monitor(rng, monitor: bool = False) -> Piece:
    w = rng.uniform(0.5, 0.62) if monitor else rng.uniform(0.9, 1.3)
    sh = w * 0.58
    lift = 0.12 if monitor else 0.08
    bezel, screen, stand = rgba(DARK), (0.06, 0.08, 0.12, 1.0), pick(rng, [(0.1, 0.1, 0.1), (0.6, 0.6, 0.62)])
    x = w / 2
    parts = [
        _box(-0.14, -0.12, 0.0, 0.14, 0.08, 0.02, stand),
        _box(-0.03, -0.07, 0.02, 0.03, -0.04, lift + 0.05, stand),
        _box(-x, -0.04, lift, x, 0.0, lift + sh, bezel),
        _box(-x + 0.02, 0.0, lift + 0.02, x - 0.02, 0.006, lift + sh - 0.02, screen),
    ]
    return Piece(w, 0.24, parts)


def plant(rng) -> Piece:
    r, ph = rng.uniform(0.12, 0.2), rng.uniform(0.25, 0.42)
    pot, green = pick(rng, POTS), pick(rng, GREENS)
    parts = [_cyl(0.0, 0.0, 0.0, ph, r, pot), _cyl(0.0, 0.0, ph, ph + 0.02, r * 0.9, rgba((0.25, 0.17, 0.1)))]
    tall = rng.random() < 0.5
    if tall:
        top = ph + rng.uniform(0.6, 1.0)
        parts.append(_cyl(0.0, 0.0, ph, top, 0.02, rgba((0.35, 0.25, 0.15))))
        for i in range(3):
            fr = rng.uniform(0.16, 0.26)
            parts.append(_sphere(rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), top - i * 0.22, fr, pick(rng, GREENS)))
        half = 0.28
    else:
        for _ in range(3):
            fr = rng.uniform(r * 0.9, r * 1.4)
            parts.append(_sphere(rng.uniform(-r, r) * 0.4, rng.uniform(-r, r) * 0.4, ph + fr * rng.uniform(0.6, 1.1), fr, green))
        half = r * 1.6
    return Piece(2 * max(half, r), 2 * max(half, r), parts)


def table(rng, coffee: bool = False, size: tuple[float, float] | None = None) -> Piece:
    if size is not None:
        w, d = size
    elif coffee:
        w, d = rng.uniform(0.9, 1.2), rng.uniform(0.5, 0.65)
    else:
        w, d = rng.uniform(1.2, 1.8), rng.uniform(0.8, 1.0)
    h = rng.uniform(0.4, 0.46) if coffee else rng.uniform(0.72, 0.78)
    top = pick(rng, FURNITURE_WOODS + STONES[:1])
    legs = top if rng.random() < 0.6 else pick(rng, PAINTED)
    x, y = w / 2, d / 2
    parts = [_box(-x, -y, h - 0.04, x, y, h, top)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = sx * (x - 0.07), sy * (y - 0.07)
            parts.append(_box(lx - 0.03, ly - 0.03, 0.0, lx + 0.03, ly + 0.03, h - 0.04, legs))
    return Piece(w, d, parts)


def desk(rng) -> Piece:
    w, d, h = rng.uniform(1.1, 1.5), rng.uniform(0.6, 0.72), 0.75
    top, body = pick(rng, FURNITURE_WOODS + PAINTED[:2]), pick(rng, FURNITURE_WOODS + PAINTED)
    x, y = w / 2, d / 2
    s = 1 if rng.random() < 0.5 else -1
    dx0, dx1 = sorted((s * (x - 0.02), s * (x - 0.45)))
    parts = [
        _box(-x, -y, h - 0.035, x, y, h, top),
        _box(dx0, -y + 0.02, 0.0, dx1, y - 0.02, h - 0.035, body),
        _box(-s * x, -y + 0.02, 0.0, -s * (x - 0.04), y - 0.02, h - 0.035, body),
        _box(-x + 0.04, -y + 0.02, 0.3, x - 0.04, -y + 0.05, h - 0.035, body),
    ]
    for k in range(3):
        z = 0.12 + k * 0.2
        parts.append(_box((dx0 + dx1) / 2 - 0.06, y - 0.02, z, (dx0 + dx1) / 2 + 0.06, y, z + 0.02, rgba(METAL)))
    return Piece(w, d, parts)


def cabinet(rng, size: tuple[float, float, float] | None = None) -> Piece:
    w, d, h = size if size is not None else (rng.uniform(0.6, 1.3), rng.uniform(0.38, 0.5), rng.uniform(0.5, 0.9))
    body = pick(rng, FURNITURE_WOODS + PAINTED)
    door = body if rng.random() < 0.5 else pick(rng, FURNITURE_WOODS + PAINTED)
    x, y = w / 2, d / 2
    parts = [_box(-x, -y, 0.0, x, y, h, body)]
    nd = 1 if w < 0.6 else 2 if w < 1.3 else 3
    dw = (w - 0.04) / nd
    for i in range(nd):
        d0 = -x + 0.02 + i * dw
        parts.append(_box(d0 + 0.01, y, 0.06, d0 + dw - 0.01, y + 0.015, h - 0.03, door))
        hx = d0 + dw - 0.06 if i % 2 == 0 else d0 + 0.06
        parts.append(_box(hx - 0.01, y + 0.015, h - 0.2, hx + 0.01, y + 0.035, h - 0.1, rgba(METAL)))
    return Piece(w, d + 0.035, parts)


def wardrobe(rng) -> Piece:
    w, d, h = rng.uniform(1.0, 1.8), rng.uniform(0.55, 0.62), rng.uniform(1.9, 2.2)
    body = pick(rng, FURNITURE_WOODS + PAINTED)
    x, y = w / 2, d / 2
    parts = [_box(-x, -y, 0.0, x, y, h, body), _box(-x + 0.02, y - 0.02, 0.0, x - 0.02, y + 0.01, 0.08, rgba(DARK))]
    nd = 2 if w < 1.4 else 3
    dw = (w - 0.04) / nd
    door = pick(rng, FURNITURE_WOODS + PAINTED)
    for i in range(nd):
        d0 = -x + 0.02 + i * dw
        parts.append(_box(d0 + 0.008, y, 0.1, d0 + dw - 0.008, y + 0.02, h - 0.03, door))
        hx = d0 + dw - 0.05 if i % 2 == 0 else d0 + 0.05
        parts.append(_box(hx - 0.012, y + 0.02, 0.9, hx + 0.012, y + 0.045, 1.2, rgba(METAL)))
    return Piece(w, d + 0.045, parts)


def sink(rng, kitchen: bool = False, small: bool = False) -> Piece:
    if small:
        w, d, h = rng.uniform(0.42, 0.5), 0.38, 0.82
        body, top = pick(rng, FURNITURE_WOODS + PAINTED), rgba(CERAMIC)
    elif kitchen:
        w, d, h = rng.uniform(0.8, 1.0), 0.6, 0.9
        body, top = pick(rng, FURNITURE_WOODS + PAINTED), pick(rng, STONES)
    else:
        w, d, h = rng.uniform(0.55, 0.85), rng.uniform(0.42, 0.5), 0.82
        body, top = pick(rng, FURNITURE_WOODS + PAINTED), rgba(CERAMIC)
    x, y = w / 2, d / 2
    basin = rgba(METAL) if kitchen else rgba((0.86, 0.88, 0.9))
    parts = [
        _box(-x + 0.02, -y, 0.0, x - 0.02, y - 0.03, h - 0.04, body),
        _box(-x, -y, h - 0.04, x, y, h, top),
        _box(-x + 0.1, -y + 0.12, h, x - 0.1, y - 0.06, h + 0.012, basin),
        _cyl(0.0, -y + 0.06, h, h + 0.22, 0.015, rgba(METAL)),
        _box(-0.015, -y + 0.05, h + 0.2, 0.015, -y + 0.2, h + 0.23, rgba(METAL)),
        _box(-x + 0.05, y - 0.03, 0.08, x - 0.05, y - 0.01, h - 0.1, body),
    ]
    return Piece(w, d, parts)


def bathtub(rng) -> Piece:
    w, d, h = rng.uniform(1.5, 1.75), rng.uniform(0.7, 0.8), 0.55
    white, t = rgba(CERAMIC), 0.08
    x, y = w / 2, d / 2
    parts = [
        _box(-x, -y, 0.0, x, y, 0.3, white),
        _box(-x + t, -y + t, 0.3, x - t, y - t, 0.32, rgba((0.82, 0.9, 0.95))),
        _box(-x, -y, 0.3, x, -y + t, h, white),
        _box(-x, y - t, 0.3, x, y, h, white),
        _box(-x, -y, 0.3, -x + t, y, h, white),
        _box(x - t, -y, 0.3, x, y, h, white),
        _cyl(x - 0.2, -y + 0.04, h, h + 0.18, 0.015, rgba(METAL)),
    ]
    return Piece(w, d, parts)


def refrigerator(rng) -> Piece:
    w, d, h = rng.uniform(0.6, 0.8), rng.uniform(0.62, 0.7), rng.uniform(1.7, 1.95)
    body = pick(rng, [(0.95, 0.95, 0.95), (0.75, 0.76, 0.78), (0.15, 0.15, 0.16)], 0.02)
    x, y = w / 2, d / 2
    split = h * 0.62
    parts = [
        _box(-x, -y, 0.0, x, y - 0.04, h, body),
        _box(-x + 0.01, y - 0.04, 0.02, x - 0.01, y, split - 0.01, body),
        _box(-x + 0.01, y - 0.04, split + 0.01, x - 0.01, y, h - 0.01, body),
        _box(-x + 0.02, y - 0.045, split - 0.012, x - 0.02, y - 0.03, split + 0.012, rgba(DARK)),
        _box(x - 0.08, y, split - 0.45, x - 0.06, y + 0.04, split - 0.08, rgba(METAL)),
        _box(x - 0.08, y, split + 0.06, x - 0.06, y + 0.04, split + 0.35, rgba(METAL)),
    ]
    return Piece(w, d + 0.04, parts)


def counter(rng, width: float | None = None, palette=None) -> Piece:
    w, d, h = (width if width is not None else rng.uniform(1.0, 2.2)), 0.6, 0.9
    body, top = palette if palette is not None else (pick(rng, FURNITURE_WOODS + PAINTED), pick(rng, STONES))
    x, y = w / 2, d / 2
    parts = [
        _box(-x + 0.01, -y, 0.0, x - 0.01, y - 0.05, 0.1, rgba(DARK)),
        _box(-x, -y, 0.1, x, y - 0.02, h - 0.04, body),
        _box(-x, -y, h - 0.04, x, y + 0.01, h, top),
    ]
    nd = max(1, int(round(w / 0.5)))
    dw = w / nd
    for i in range(nd):
        d0 = -x + i * dw
        parts.append(_box(d0 + 0.01, y - 0.02, 0.12, d0 + dw - 0.01, y, h - 0.07, body))
        parts.append(_box(d0 + dw / 2 - 0.06, y, h - 0.14, d0 + dw / 2 + 0.06, y + 0.02, h - 0.12, rgba(METAL)))
    if rng.random() < 0.6:  # wall cabinets above
        parts.append(_box(-x, -y, 1.45, x, -y + 0.35, 2.1, body))
    return Piece(w, d + 0.01, parts)


def stove(rng, palette=None) -> Piece:
    w, d, h = 0.6, 0.6, 0.9
    body = pick(rng, [(0.95, 0.95, 0.95), (0.75, 0.76, 0.78), (0.2, 0.2, 0.2)], 0.02)
    x, y = w / 2, d / 2
    parts = [
        _box(-x, -y, 0.0, x, y, h - 0.02, body),
        _box(-x, -y, h - 0.02, x, y, h, rgba(DARK)),
        _box(-x + 0.06, y, 0.15, x - 0.06, y + 0.01, 0.6, (0.12, 0.12, 0.14, 1.0)),
        _box(-x + 0.06, y, 0.66, x - 0.06, y + 0.03, 0.68, rgba(METAL)),
    ]
    for bx in (-0.14, 0.14):
        for by in (-0.13, 0.13):
            parts.append(_cyl(bx, by, h, h + 0.015, 0.08, (0.2, 0.2, 0.2, 1.0)))
    return Piece(w, d + 0.03, parts)


def shelf(rng) -> Piece:
    w, d, h = rng.uniform(0.6, 1.2), rng.uniform(0.28, 0.38), rng.uniform(1.2, 2.0)
    wood = pick(rng, FURNITURE_WOODS + PAINTED)
    x, y, t = w / 2, d / 2, 0.025
    parts = [
        _box(-x, -y, 0.0, -x + t, y, h, wood),
        _box(x - t, -y, 0.0, x, y, h, wood),
        _box(-x, -y, 0.0, x, -y + 0.01, h, wood),
        _box(-x + t, -y, h - t, x - t, y, h, wood),
    ]
    ns = max(2, int(h / 0.38))
    gap = (h - t) / ns
    for k in range(ns):
        z = k * gap
        parts.append(_box(-x + t, -y, z, x - t, y, z + t, wood))
        bx = -x + t + 0.02
        while bx < x - t - 0.1 and rng.random() < 0.85:
            bw = rng.uniform(0.1, 0.3)
            bx1 = min(bx + bw, x - t - 0.02)
            bh = rng.uniform(0.5, 0.85) * (gap - t)
            parts.append(_box(bx, -y + 0.03, z + t, bx1, y - 0.03, z + t + bh, pick(rng, BOOKS)))
            bx = bx1 + rng.uniform(0.0, 0.12)
    return Piece(w, d, parts)
