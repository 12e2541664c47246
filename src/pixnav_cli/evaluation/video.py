"""Episode videos: what the policy saw, with the goal and its predictions drawn, beside a top-down map.

The composer (`first_person_panel`, `TopDownTrack`, `write_panels`, `write_video`) is shared with the
ObjectNav videos (`objectnav.replay`); `write_episode_video` is the pixel-goal episode's.

Left: the RGB frame (upscaled), the true goal point's projection (green ring; in the first frame it is
the goal pixel itself), the policy's tracked goal pixel (red cross; learned policies only), the step,
the action and the predicted steps to Stop. Right: the house from above with the shortest path (red),
the path walked so far (blue), the start (green), the goal target (orange) and the agent (arrow).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from pathlib import Path

import numpy as np

from pixnav_cli.actions import ACTION_NAMES
from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import free_bytes, replace_atomically
from pixnav_cli.sim.labels import draw_label

PANEL_H = 360  # output height, pixels
FONT_SCALE = 0.5
PX_PER_M = 40.0  # top-down maps are drawn at this scale, then fitted to PANEL_H


# -- the composer: panels both episode videos (pixel goals, ObjectNav) are made of ----------------------
def label(img: np.ndarray, lines: list[str], org_y: int = 18) -> None:
    """Light text on a dark box (readable on light walls), one line per 18 px from `org_y` down."""
    for i, text in enumerate(lines):
        draw_label(img, text, (6, org_y + 18 * i), FONT_SCALE)


def first_person_panel(rgb: np.ndarray, goal_uv, lines: list[str], track=None) -> np.ndarray:
    """The frame upscaled to PANEL_H with the goal's projection (green ring), a tracked pixel (red
    cross) when given and finite, and the text lines."""
    import cv2

    h, w = rgb.shape[:2]
    scale = PANEL_H / h
    img = cv2.resize(rgb, (int(round(w * scale)), int(round(h * scale))), interpolation=cv2.INTER_NEAREST)
    img = np.ascontiguousarray(img)

    def px(uv) -> tuple[int, int]:
        return int(round((uv[0] + 0.5) * scale - 0.5)), int(round((uv[1] + 0.5) * scale - 0.5))

    if goal_uv is not None:
        cv2.circle(img, px(goal_uv), int(3 * scale), (40, 220, 40), 2, cv2.LINE_AA)
    if track is not None and all(math.isfinite(v) for v in track):
        x, y = px(track)
        r = int(2.5 * scale)
        cv2.line(img, (x - r, y - r), (x + r, y + r), (230, 40, 40), 2, cv2.LINE_AA)
        cv2.line(img, (x - r, y + r), (x + r, y - r), (230, 40, 40), 2, cv2.LINE_AA)
    label(img, lines)
    return img


class TopDownTrack:
    """A top-down map fitted to PANEL_H and the path walked on it: `frame(t)` draws the path up to
    position t (blue), any dots, and the agent as an arrow."""

    def __init__(self, topdown: np.ndarray, house, xy, yaw: list[float]):
        import cv2

        self.scale = PANEL_H / topdown.shape[0]
        size = (int(round(topdown.shape[1] * self.scale)), PANEL_H)
        self.base = cv2.resize(topdown, size, interpolation=cv2.INTER_AREA)
        self.house = house
        self.xy = np.asarray(xy, float)
        self.yaw = yaw
        self.uv = self.to_panel(self.xy)

    def to_panel(self, xy) -> np.ndarray:
        """World xy (..., 2) -> panel pixels."""
        from pixnav_cli.sim.topdown import world_to_map  # (sim.topdown imports cv2)

        return world_to_map(xy, self.house, PX_PER_M) * self.scale

    def walked(self, t: int | None = None) -> np.ndarray:
        """The map with the path walked up to position t (all of it when None)."""
        import cv2

        img = self.base.copy()
        pts = np.round(self.uv if t is None else self.uv[: t + 1]).astype(np.int32)
        if len(pts) >= 2:
            cv2.polylines(img, [pts], False, (40, 90, 230), 2, cv2.LINE_AA)
        return img

    def frame(self, t: int, dots=()) -> np.ndarray:
        import cv2

        img = self.walked(t)
        for at in dots:
            cv2.circle(img, tuple(int(v) for v in np.round(at)), 4, (240, 140, 20), -1, cv2.LINE_AA)
        yaw = self.yaw[t]
        tail = np.round(self.uv[t]).astype(np.int32)
        tip = self.to_panel(self.xy[t] + 0.4 * np.array([math.cos(yaw), math.sin(yaw)]))
        cv2.arrowedLine(img, tuple(int(v) for v in tail), tuple(int(round(v)) for v in tip), (20, 20, 20), 2,
                        cv2.LINE_AA, tipLength=0.4)
        return img


def write_panels(path: Path, frames: int, left, right, fps: float) -> Path:
    """A video of `frames` frames, each `left(t)` beside `right(t)`."""
    return write_video(path, [np.concatenate([left(t), right(t)], axis=1) for t in range(frames)], fps)


# -- pixel-goal episodes -----------------------------------------------------------------------------------
def write_episode_video(path: Path, trace, world, spec, row: dict, cfg) -> Path:
    """Write one episode's video (RGB panel + top-down panel), `cfg.eval.video_fps` frames per second."""
    import cv2

    from pixnav_cli.sim.topdown import draw_topdown  # (sim.topdown imports cv2)

    house, grid = world.house, world.navgrid
    start, goal = np.array([spec.start.x, spec.start.y]), np.array(spec.goal_target)
    topdown = draw_topdown(house, grid, paths=[grid.shortest_path(start, goal)],
                           points=[(start, (40, 170, 40)), (goal, (240, 140, 20))], px_per_m=PX_PER_M, labels=False)
    track = TopDownTrack(topdown, house, trace.xy, [p.yaw for p in trace.pose])
    verdict = f"{'SUCCESS' if row['success'] else 'failure'}  DTG {row['dtg_m']:.2f} m" if row["dtg_m"] is not None else "failure"
    n = len(trace.rgb)

    def left(t: int) -> np.ndarray:
        lines = [f"t={t + 1} {ACTION_NAMES[trace.action[t]]}"]
        if trace.distance[t] is not None and math.isfinite(trace.distance[t]):
            lines.append(f"steps to stop: {trace.distance[t]:.1f}")
        return first_person_panel(trace.rgb[t], spec.goal_pixel if t == 0 else trace.goal_uv[t], lines, trace.track[t])

    def right(t: int) -> np.ndarray:
        img = track.frame(t)
        if t == n - 1:
            cv2.putText(img, verdict, (8, PANEL_H - 10), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE, (0, 0, 0), 1, cv2.LINE_AA)
        return img

    return write_panels(path, n, left, right, float(cfg.eval.video_fps))


@contextlib.contextmanager
def _quiet_stderr():
    """Silence the C-level stderr (file descriptor 2) for a moment; our own check reports failures."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


#: episode videos are VP9 in WebM: it plays in every browser (OpenCV's default mp4v does not play in Chromium)
VIDEO_SUFFIX = ".webm"


def write_video(path: Path, frames: list[np.ndarray], fps: float, hold_s: float = 1.0) -> Path:
    """Write RGB frames as a VP9 WebM video, holding the last frame for `hold_s` seconds."""
    import cv2

    path = Path(path)
    H, W = frames[0].shape[:2]
    shown = frames + [frames[-1]] * int(fps * hold_s)

    def write(tmp: Path) -> None:
        video = tmp.with_suffix(VIDEO_SUFFIX)  # OpenCV picks the container by the suffix
        try:
            with _quiet_stderr():  # OpenCV prints that WebM stores no codec tag (true, harmless) on every open
                writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"VP90"), fps, (W, H))
            if not writer.isOpened():
                raise InputError(f"OpenCV cannot write {path}: check the folder is writable (videos are VP9 in WebM)")
            try:
                for f in shown:
                    writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
            finally:
                writer.release()
            video.replace(tmp)
        finally:
            video.unlink(missing_ok=True)
        _check_frames(tmp, len(shown))

    return replace_atomically(path, write, f"the video {path}")


def _check_frames(path: Path, expected: int) -> None:
    """OpenCV's writer says nothing when a write fails (a full disk): read the file back and count."""
    import errno

    import cv2

    with _quiet_stderr():  # FFmpeg says "File ended prematurely" about a cut-short file: we say it in one line
        cap = cv2.VideoCapture(str(path))
        n = 0
        while cap.grab():
            n += 1
        cap.release()
    if n < expected:
        free = free_bytes(path.parent)
        if free is not None and free < 1 << 20:  # what a full disk looks like
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        raise InputError(f"OpenCV wrote {n} of {expected} frames of {path}: check the folder (videos are VP9 in WebM)")
