"""Pictures of what a model tracks: validation episodes with the true goal pixel and the predicted one,
logged as images by the training loop (`policy/train.py`) through `policy/loggers.py`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pixnav_cli.sim.labels import draw_label


def track_picture(frames: np.ndarray, true_xy: np.ndarray, pred_xy: np.ndarray, visible: np.ndarray,
                  columns: int = 6, scale: int = 2) -> np.ndarray:
    """Frames of one episode, evenly picked, with the true goal pixel (green ring) and the predicted one
    (red dot): (h, columns * w, 3) uint8. frames (T, H, W, 3) u8; xy (T, 2) pixels; visible (T,) bool."""
    import cv2

    t = len(frames)
    picks = np.unique(np.linspace(0, t - 1, min(columns, t)).round().astype(int))
    tiles = []
    for i in picks:
        img = cv2.resize(np.ascontiguousarray(frames[i]), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        if visible[i]:
            cv2.circle(img, tuple(int(round(c * scale)) for c in true_xy[i]), 6, (40, 220, 40), 2, cv2.LINE_AA)
        if np.all(np.isfinite(pred_xy[i])):
            cv2.circle(img, tuple(int(round(c * scale)) for c in pred_xy[i]), 3, (230, 40, 40), -1, cv2.LINE_AA)
        draw_label(img, f"t={i}", (4, 14))
        tiles.append(img)
    while len(tiles) < columns:
        tiles.append(np.zeros_like(tiles[0]))
    return np.concatenate(tiles, axis=1)


def val_track_pictures(predict: Callable[[dict], np.ndarray | None], dataset, episodes: list[int], width: int,
                       height: int) -> list[np.ndarray]:
    """Predicted vs true tracks of a few validation episodes (one picture each). `predict(item)` gives the
    model's track for one dataset item, (T, 2) in [0, 1], or None for a model without a tracking head."""
    pictures = []
    scale = np.array([width - 1, height - 1], np.float32)
    for i in episodes:
        item = dataset[i]
        true_xy = item["track"] * scale
        pred = predict(item)
        pred_xy = pred * scale if pred is not None else np.full_like(true_xy, np.nan)
        frames = _full_frames(dataset, i, item)
        pictures.append(track_picture(frames, true_xy, pred_xy, item["track_visible"]))
    return pictures


def _full_frames(dataset, i: int, item: dict) -> np.ndarray:
    """The episode's frames at camera resolution (a frame cache holds them at the model's input size)."""
    frames = item["rgb"]
    if frames.shape[1:3] != item["goal_rgb"].shape[:2]:
        import cv2

        h, w = item["goal_rgb"].shape[:2]
        frames = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_LINEAR) for f in frames])
    return frames
