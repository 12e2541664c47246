"""Top-down maps of a house: rooms coloured and labelled by type, furniture with category names, the
navigable area shaded, and optional paths, points and agent arrows.

Images are RGB uint8 with north (+y) up. :func:`world_to_map` gives the pixel of a world point on a map
drawn with the same ``px_per_m``, so callers can draw on top of it (OpenCV wants BGR for imwrite).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from pixnav_cli.sim.house import House
from pixnav_cli.sim.semantics import PALETTE, category_id

MARGIN_M = 0.6
LEGEND_W_PX = 150

ROOM_COLORS = {  # RGB
    "bedroom": (196, 214, 240),
    "bathroom": (190, 232, 232),
    "kitchen": (250, 226, 180),
    "living_room": (206, 234, 196),
    "dining_room": (244, 208, 200),
    "office": (226, 212, 238),
    "corridor": (226, 226, 220),
    "unknown": (236, 236, 236),  # a scan's room nobody typed
}
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def map_size(house: House, px_per_m: float = 40) -> tuple[int, int]:
    """(height, width) of the map part of a top-down image, pixels (the legend adds LEGEND_W_PX)."""
    x0, y0, x1, y1 = house.bounds
    return int(np.ceil((y1 - y0 + 2 * MARGIN_M) * px_per_m)), int(np.ceil((x1 - x0 + 2 * MARGIN_M) * px_per_m))


def world_to_map(xy, house: House, px_per_m: float = 40) -> np.ndarray:
    """World xy (2,) or (N, 2) to float pixel (x, y) on the map (y grows downwards, i.e. south)."""
    xy = np.asarray(xy, float)
    x0, _, _, y1 = house.bounds
    u = (xy[..., 0] - x0 + MARGIN_M) * px_per_m
    v = (y1 + MARGIN_M - xy[..., 1]) * px_per_m
    return np.stack([u, v], axis=-1)


def map_to_world(uv, house: House, px_per_m: float = 40) -> np.ndarray:
    uv = np.asarray(uv, float)
    x0, _, _, y1 = house.bounds
    return np.stack([uv[..., 0] / px_per_m + x0 - MARGIN_M, y1 + MARGIN_M - uv[..., 1] / px_per_m], axis=-1)


def _pt(xy, house, s) -> tuple[int, int]:
    u, v = world_to_map(xy, house, s)
    return int(round(u)), int(round(v))


def _rect(img, house, s, x0, y0, x1, y1, color, thickness=-1):
    cv2.rectangle(img, _pt((x0, y1), house, s), _pt((x1, y0), house, s), color, thickness, cv2.LINE_AA)


def _text(img, text, center, scale, color=(30, 30, 30), thick=1, outline=True):
    (w, h), _ = cv2.getTextSize(text, _FONT, scale, thick)
    org = (int(center[0] - w / 2), int(center[1] + h / 2))
    if outline:
        cv2.putText(img, text, org, _FONT, scale, (255, 255, 255), thick + 2, cv2.LINE_AA)
    cv2.putText(img, text, org, _FONT, scale, color, thick, cv2.LINE_AA)


def _shade_navigable(img, house, grid, s) -> None:
    """Blend navigable cells towards white."""
    H, W = img.shape[:2]
    vs, us = np.mgrid[0:H, 0:W]
    world = map_to_world(np.stack([us + 0.5, vs + 0.5], -1).reshape(-1, 2), house, s)
    nav = grid.is_navigable(world).reshape(H, W)
    light = (img.astype(np.float32) * 0.45 + 255 * 0.55).astype(np.uint8)
    img[nav] = light[nav]


def draw_topdown(
    house: House,
    grid=None,
    paths: Iterable[np.ndarray] = (),
    points: Iterable = (),
    px_per_m: float = 40,
    labels: bool = True,
    agents: Sequence = (),
    legend: bool | None = None,
    agent_labels: bool = True,
) -> np.ndarray:
    """(H, W, 3) uint8 RGB map. `paths`: (K, 2) world polylines; `points`: xy or (xy, (r, g, b)) pairs;
    `agents`: AgentPose-like objects (x, y, yaw) drawn as arrows. `legend` defaults to `labels`."""
    s = float(px_per_m)
    Hm, Wm = map_size(house, s)
    img = np.full((Hm, Wm, 3), 250, np.uint8)
    _draw_plan(img, house, grid, s)
    _draw_overlays(img, house, s, paths, points, agents, agent_labels)
    if labels:
        _draw_labels(img, house, s)
    if legend if legend is not None else labels:
        img = np.hstack([img, _legend(house, Hm)])
    return img


def _draw_plan(img: np.ndarray, house: House, grid, s: float) -> None:
    """Rooms, the navigable area, objects below 1 m (with a tick toward their front), walls, windows, doors."""
    for r in house.rooms:
        _rect(img, house, s, r.x0, r.y0, r.x1, r.y1, ROOM_COLORS[r.type])
    if grid is not None:
        _shade_navigable(img, house, grid, s)
    for o in house.objects:
        if o.bbox_min[2] > 1.0:
            continue
        c = tuple(int(v * 0.8) for v in PALETTE[category_id(o.category)])
        x0, y0, x1, y1 = o.footprint()
        _rect(img, house, s, x0, y0, x1, y1, c)
        _rect(img, house, s, x0, y0, x1, y1, (60, 60, 60), 1)
        front = o.center[:2] + 0.35 * np.array([-np.sin(o.yaw), np.cos(o.yaw)]) * min(x1 - x0, y1 - y0)
        cv2.line(img, _pt(o.center[:2], house, s), _pt(front, house, s), (60, 60, 60), 1, cv2.LINE_AA)
    for w in house.walls:
        if w.z0 <= 0.0:
            _rect(img, house, s, w.x0, w.y0, w.x1, w.y1, (55, 55, 60))
    for dec in house.decor:  # windows: a light blue band on the outside wall
        if dec.kind == "window":
            glass = dec.parts[1]
            c, h = np.array(glass.center[:2]), np.array(glass.size[:2])
            grow = np.where(h < 0.01, 0.06, 0.0)
            _rect(img, house, s, *(c - h - grow), *(c + h + grow), (120, 190, 240))
    for d in house.doors:  # door thresholds
        a, b = _pt((d.x0, d.y0), house, s), _pt((d.x1, d.y1), house, s)
        cv2.line(img, a, b, (170, 140, 100), max(1, int(s * 0.04)), cv2.LINE_AA)


def _draw_overlays(img: np.ndarray, house: House, s: float, paths, points, agents, agent_labels: bool) -> None:
    """Paths (red polylines), points (dots) and agents (numbered arrows)."""
    for path in paths:
        path = np.asarray(path, float)
        if len(path) >= 2:
            pts = np.round(world_to_map(path, house, s)).astype(np.int32)
            cv2.polylines(img, [pts], False, (220, 40, 40), max(2, int(s / 20)), cv2.LINE_AA)
    for item in points:
        xy, color = (item if isinstance(item, tuple) and len(item) == 2 and np.ndim(item[0]) == 1 else (item, (30, 90, 220)))
        cv2.circle(img, _pt(xy, house, s), max(3, int(s / 8)), tuple(int(c) for c in color), -1, cv2.LINE_AA)
    for k, a in enumerate(agents):
        tip = (a.x + 0.5 * np.cos(a.yaw), a.y + 0.5 * np.sin(a.yaw))
        cv2.arrowedLine(img, _pt((a.x, a.y), house, s), _pt(tip, house, s), (150, 60, 0), 2, cv2.LINE_AA, tipLength=0.35)
        cv2.circle(img, _pt((a.x, a.y), house, s), max(5, int(s * 0.16)), (235, 120, 0), -1, cv2.LINE_AA)
        if agent_labels:
            _text(img, str(k), world_to_map((a.x, a.y), house, s), max(0.3, s / 150), (255, 255, 255), 1, False)


def _draw_labels(img: np.ndarray, house: House, s: float) -> None:
    """Object names, and each room's type and area (the name shrunk to fit a narrow room)."""
    fs = max(s / 100, 0.3)
    for o in house.objects:
        if o.bbox_min[2] > 1.0:
            continue
        _text(img, o.category.replace("_", " "), world_to_map(o.center[:2], house, s), 0.62 * fs, (20, 20, 20))
    for r in house.rooms:
        c = world_to_map(_label_spot(house, r), house, s)
        name, area = r.type.replace("_", " ").upper(), f"{r.area:.1f} m2"
        thick = 2 if s >= 50 else 1
        scale = 0.95 * fs
        (tw, th), _ = cv2.getTextSize(name, _FONT, scale, thick)
        room_px = (r.x1 - r.x0 - 0.2) * s
        if tw > room_px:  # shrink the name to fit a narrow room
            scale = max(0.28, scale * room_px / tw)
            (tw, th), _ = cv2.getTextSize(name, _FONT, scale, thick)
        u0, u1 = world_to_map((r.x0, r.y0), house, s)[0], world_to_map((r.x1, r.y0), house, s)[0]
        c = (float(np.clip(c[0], u0 + tw / 2 + 3, max(u0 + tw / 2 + 3, u1 - tw / 2 - 3))), c[1])
        _text(img, name, (c[0], c[1] - th * 0.7), scale, (40, 40, 100), thick)
        _text(img, area, (c[0], c[1] + th * 0.9), min(0.7 * fs, scale), (70, 70, 100))


def _label_spot(house: House, room) -> np.ndarray:
    """A point near the room centre that is far from furniture, for the room's label."""
    x0, y0, x1, y1 = room.interior()
    mx, my = min(0.6, (x1 - x0) / 3), min(0.45, (y1 - y0) / 3)
    xs = np.linspace(x0 + mx, x1 - mx, 12)
    ys = np.linspace(y0 + my, y1 - my, 12)
    X, Y = np.meshgrid(xs, ys)
    clear = np.full(X.shape, 3.0)
    for o in house.objects:
        if o.room_id != room.id or o.bbox_min[2] > 1.0:
            continue
        ox0, oy0, ox1, oy1 = o.footprint()
        dx = np.maximum(np.maximum(ox0 - X, X - ox1), 0)
        dy = np.maximum(np.maximum(oy0 - Y, Y - oy1), 0)
        clear = np.minimum(clear, np.hypot(dx * 0.6, dy))  # labels are wide: horizontal room matters less
    c = room.center
    score = np.minimum(clear, 0.9) - 0.25 * np.hypot(X - c[0], Y - c[1])
    i = np.unravel_index(np.argmax(score), score.shape)
    return np.array([X[i], Y[i]])


def _legend(house: House, height: int) -> np.ndarray:
    panel = np.full((max(height, 10), LEGEND_W_PX, 3), 250, np.uint8)
    cats = sorted({o.category for o in house.objects}, key=category_id)
    y = 16
    title = f"house {house.split} {house.index}" if not hasattr(house, "content_hash") else f"scan {house.path.name[:18]}"
    _text(panel, title, (LEGEND_W_PX / 2, y), 0.42, (20, 20, 20), 1, False)
    y += 20
    for t in sorted({r.type for r in house.rooms}):
        cv2.rectangle(panel, (8, y - 7), (22, y + 7), ROOM_COLORS[t], -1)
        cv2.putText(panel, t.replace("_", " "), (28, y + 5), _FONT, 0.4, (30, 30, 30), 1, cv2.LINE_AA)
        y += 18
    y += 6
    for c in cats:
        if y > height - 8:
            break
        col = tuple(int(v * 0.8) for v in PALETTE[category_id(c)])
        cv2.rectangle(panel, (8, y - 6), (22, y + 6), col, -1)
        n = len(house.objects_of(c))
        cv2.putText(panel, f"{c.replace('_', ' ')} x{n}", (28, y + 5), _FONT, 0.4, (30, 30, 30), 1, cv2.LINE_AA)
        y += 17
    return panel
