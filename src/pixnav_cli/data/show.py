"""Pictures of stored episodes: annotated frames as a video or a contact sheet, beside a top-down path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pixnav_cli.actions import ACTION_NAMES
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import InputError
from pixnav_cli.sim.labels import draw_label
from pixnav_cli.sim.scenes import load_scene, scene_navgrid
from pixnav_cli.sim.topdown import draw_topdown

GOAL_COLOUR = (255, 60, 60)  # RGB: the goal pixel's true position (label)
PRED_COLOUR = (60, 160, 255)  # RGB: a predicted track, when there is one


def annotate_frame(rgb: np.ndarray, track, visible: bool, text: str, scale: int = 3, pred=None) -> np.ndarray:
    """Upscale a frame and draw the goal's tracked position (circle; hollow when occluded/out of view)."""
    import cv2

    img = cv2.resize(rgb, (rgb.shape[1] * scale, rgb.shape[0] * scale), interpolation=cv2.INTER_NEAREST).copy()
    h, w = img.shape[:2]
    for pt, colour, filled in ((track, GOAL_COLOUR, visible), (pred, PRED_COLOUR, True)):
        if pt is None or not np.all(np.isfinite(np.asarray(pt, dtype=float))):
            continue
        x, y = (float(pt[0]) + 0.5) * scale, (float(pt[1]) + 0.5) * scale
        cx, cy = int(np.clip(x, 4, w - 5)), int(np.clip(y, 4, h - 5))
        cv2.circle(img, (cx, cy), 3 * scale, colour, -1 if filled else 2, lineType=cv2.LINE_AA)
        cv2.circle(img, (cx, cy), 3 * scale + 1, (255, 255, 255), 1, lineType=cv2.LINE_AA)
    draw_label(img, text, (4, 12))
    return img


def episode_topdown(store: TrajectoryStore, i: int, height_px: int) -> np.ndarray | None:
    """Top-down map of the episode's house with its path, or None for stores not made in our houses."""
    import cv2

    rec = store.read_episode(i, fields_=("pose",))
    if rec.house_index < 0:
        return None
    cfg = store.config
    house = load_scene(cfg, store.split, rec.house_index)
    grid = scene_navgrid(house, cfg)
    img = draw_topdown(house, grid, paths=[rec.pose[:, :2]], points=[rec.goal_point[:2], rec.goal_target])
    scale = height_px / img.shape[0]
    return cv2.resize(img, (max(1, int(img.shape[1] * scale)), height_px), interpolation=cv2.INTER_AREA)


#: an empty cell of a frame grid (RGB): a neutral grey, so a sheet has no black areas
EMPTY_CELL = (128, 128, 128)


def frame_grid(frames: list[np.ndarray], columns: int) -> np.ndarray:
    """Frames in reading order on as few rows as `columns` allows, the rows as even as they can be: at most
    (rows - 1) empty cells, in the last row, filled with EMPTY_CELL."""
    rows = -(-len(frames) // columns)
    per_row = -(-len(frames) // rows)
    blank = np.empty_like(frames[0])
    blank[:] = EMPTY_CELL
    cells = frames + [blank] * (rows * per_row - len(frames))
    return np.concatenate([np.concatenate(cells[r * per_row:(r + 1) * per_row], axis=1) for r in range(rows)], axis=0)


def render_episode(store: TrajectoryStore, i: int, out: Path, fps: int = 4, columns: int = 8) -> Path:
    """Write episode `i` as a video (.mp4/.avi) or a contact sheet (.png/.jpg)."""
    import cv2

    out = Path(out)
    video = out.suffix.lower() in (".mp4", ".avi")
    if not video and out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"unknown output type {out.suffix!r}: use .mp4, .avi, .png or .jpg")
    rec = store.read_episode(i)
    frames = [
        annotate_frame(rec.rgb[k], rec.track[k], bool(rec.track_visible[k]), f"t={k} {ACTION_NAMES[rec.action[k]]} d={rec.distance[k]}")
        for k in range(rec.length)
    ]
    fh, fw = frames[0].shape[:2]
    out.parent.mkdir(parents=True, exist_ok=True)
    if video:
        top = episode_topdown(store, i, fh)
        side = top if top is not None else np.zeros((fh, 1, 3), np.uint8)
        size = (fw + side.shape[1], fh)
        fourcc = cv2.VideoWriter_fourcc(*("mp4v" if out.suffix.lower() == ".mp4" else "MJPG"))
        tmp = out.with_name(out.stem + ".partial" + out.suffix)
        writer = cv2.VideoWriter(str(tmp), fourcc, fps, size)
        if not writer.isOpened():
            raise InputError(f"OpenCV cannot write {out.suffix} video here: use --out {out.with_suffix('.png')} for a contact sheet")
        for f in frames:
            writer.write(cv2.cvtColor(np.concatenate([f, side], axis=1), cv2.COLOR_RGB2BGR))
        writer.release()
        tmp.replace(out)
        return out
    sheet = frame_grid(frames, columns)
    top = episode_topdown(store, i, sheet.shape[0])
    if top is not None:  # the map right of the frames (as in the video), as tall as their grid
        sheet = np.concatenate([sheet, top], axis=1)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)
    cv2.imwrite(str(tmp), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    tmp.replace(out)
    return out
