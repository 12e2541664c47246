"""Choosing good camera poses and turning observations into pictures (colour-mapped depth and semantics,
contact sheets)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.elements import SceneObject
from pixnav_cli.sim.house import House
from pixnav_cli.sim.labels import draw_label
from pixnav_cli.sim.semantics import CATEGORIES, PALETTE


def _segment_hits_boxes(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(M,) whether segment a-b (2-D) crosses each axis-aligned box [lo, hi] (M, 2) (slab test)."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - a) / d
        t2 = (hi - a) / d
    tmin = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    tmax = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
    inside = (d == 0) & ((a < lo) | (a > hi))
    tmin[inside], tmax[inside] = np.inf, -np.inf
    enter = np.max(tmin, axis=1)
    leave = np.min(tmax, axis=1)
    return (enter <= leave) & (leave >= 0) & (enter <= 1)


def line_of_sight(house: House, a, b, ignore: int | None = None, objects: bool = True) -> bool:
    """Whether the floor-plane segment a-b passes no full-height wall (and, with `objects`, no object
    taller than 1 m other than instance `ignore`); in a scan, whether a line 1 m above the floor hits nothing
    before instance `ignore`'s box."""
    a, b = np.asarray(a, float)[:2], np.asarray(b, float)[:2]
    if hasattr(house, "segment_clear"):  # a scan: its mesh is what blocks the view, 1 m above the floor
        return house.segment_clear(a, b if ignore is None else _short_of(a, b, house.object(ignore)))
    boxes = [((w.x0, w.y0), (w.x1, w.y1)) for w in house.walls if w.z0 <= 0.0]
    if objects:
        boxes += [(tuple(o.bbox_min[:2]), tuple(o.bbox_max[:2])) for o in house.objects if o.id != ignore and o.bbox_max[2] > 1.0]
    lo = np.array([bx[0] for bx in boxes])
    hi = np.array([bx[1] for bx in boxes])
    return not bool(_segment_hits_boxes(a, b, lo, hi).any())


def _short_of(a: np.ndarray, b: np.ndarray, obj: SceneObject) -> np.ndarray:
    """Where the segment a-b enters the object's footprint (so the object itself does not block its view)."""
    lo, hi = obj.bbox_min[:2], obj.bbox_max[:2]
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - a) / d, (hi - a) / d
    enter = np.nanmax(np.minimum(t1, t2))
    t = float(np.clip(enter if np.isfinite(enter) else 1.0, 0.0, 1.0))
    return a + max(0.0, t - 0.02) * d


def look_at_pose(house: House, grid, target, rng: np.random.Generator, camera_cfg, actions_cfg=None,
                 dist_m: tuple[float, float] = (1.2, 3.0), ignore: int | None = None, tries: int = 60) -> AgentPose | None:
    """A navigable pose (largest component) from which the camera looks straight at 3-D point `target`."""
    target = np.asarray(target, float)
    wide = (max(0.5, dist_m[0] - 0.6), dist_m[1] + 1.5)
    for k in range(2 * tries):
        ang = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(*(dist_m if k < tries else wide))  # then a wider ring
        xy = target[:2] + r * np.array([np.cos(ang), np.sin(ang)])
        if not grid.is_navigable(xy) or not grid.in_largest(xy):
            continue
        if not line_of_sight(house, xy, target[:2], ignore=ignore):
            continue
        d = target[:2] - xy
        yaw = math.atan2(d[1], d[0])
        pitch = math.atan2(target[2] - camera_cfg.height_m, float(np.linalg.norm(d)))
        if actions_cfg is not None:
            pitch = float(np.clip(pitch, math.radians(actions_cfg.min_pitch_deg), math.radians(actions_cfg.max_pitch_deg)))
        return AgentPose(float(xy[0]), float(xy[1]), yaw, pitch)
    return None


def object_view_pose(house: House, grid, obj: SceneObject, rng, camera_cfg, actions_cfg=None) -> AgentPose | None:
    """A pose 1-2.5 m (plus the object's half size) from the object, looking at its centre."""
    half = float(np.linalg.norm(obj.bbox_max[:2] - obj.bbox_min[:2])) / 2
    return look_at_pose(house, grid, obj.center, rng, camera_cfg, actions_cfg, dist_m=(0.9 + half, 2.2 + half), ignore=obj.id)


def colorize_depth(depth: np.ndarray, max_m: float = 6.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB: near bright, far dark (cv2 'magma' map)."""
    t = 1.0 - np.clip(depth / max_m, 0.0, 1.0)
    bgr = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_MAGMA)
    return bgr[:, :, ::-1].copy()


def colorize_semantic(semantic: np.ndarray) -> np.ndarray:
    lut = np.array(PALETTE, np.uint8)
    return lut[np.clip(semantic, 0, len(lut) - 1)]


def contact_sheet(obs, title: str = "", scale: int = 2, max_depth_m: float = 6.0) -> np.ndarray:
    """RGB | depth | semantic side by side, upscaled, with a title bar and category names on the semantic panel."""
    H, W = obs.rgb.shape[:2]
    size = (W * scale, H * scale)
    panels = [
        cv2.resize(obs.rgb, size, interpolation=cv2.INTER_NEAREST),
        cv2.resize(colorize_depth(obs.depth, max_depth_m), size, interpolation=cv2.INTER_NEAREST),
    ]
    if obs.semantic is not None:
        sem = cv2.resize(colorize_semantic(obs.semantic), size, interpolation=cv2.INTER_NEAREST)
        for cid in np.unique(obs.semantic):
            if cid == 0:
                continue
            ys, xs = np.nonzero(obs.semantic == cid)
            if len(xs) < 12:
                continue
            c = (int(np.median(xs) * scale), int(np.median(ys) * scale))
            draw_label(sem, CATEGORIES[cid - 1].replace("_", " "), c, centre=True)
        panels.append(sem)
    sep = np.full((size[1], 4, 3), 255, np.uint8)
    row = panels[0]
    for pnl in panels[1:]:
        row = np.hstack([row, sep, pnl])
    bar = np.full((22, row.shape[1], 3), 255, np.uint8)
    labels = ["rgb", f"depth (0-{max_depth_m:g} m)", "semantic"][: len(panels)]
    for i, lab in enumerate(labels):
        x = i * (size[0] + 4) + 6
        cv2.putText(bar, (title + "  " if i == 0 and title else "") + lab, (x, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
    return np.vstack([bar, row])
