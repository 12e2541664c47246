"""ObjectNav episode videos (the paper's Figure 5): what the robot saw, its current pixel goal, and the
whole trajectory on a top-down map with the rooms labelled.

Left: the first-person frame before each action (upscaled), the current pixel goal's projection (green
ring, when in view and not occluded), the step, the phase (panorama, face, policy, level, stop) and the
action. Right: `sim.topdown.draw_topdown` with room names, the target's viewpoints (green dots), the path
walked so far (blue), the points where the robot planned (orange) and the agent (arrow).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pixnav_cli.actions import ACTION_NAMES
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.video import write_video

PANEL_H = 360
PHASE_NAMES = {"L": "level", "P": "panorama", "F": "face", "N": "policy", "S": "stop"}


def _label(img: np.ndarray, lines: list[str], org_y: int = 18) -> None:
    import cv2

    for i, text in enumerate(lines):
        org = (6, org_y + 18 * i)
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)


def first_person_panel(rgb: np.ndarray, goal_uv, lines: list[str]) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    s = PANEL_H / h
    img = np.ascontiguousarray(cv2.resize(rgb, (int(round(w * s)), PANEL_H), interpolation=cv2.INTER_NEAREST))
    if goal_uv is not None:
        c = (int(round((goal_uv[0] + 0.5) * s - 0.5)), int(round((goal_uv[1] + 0.5) * s - 0.5)))
        cv2.circle(img, c, int(3 * s), (40, 220, 40), 2, cv2.LINE_AA)
    _label(img, lines)
    return img


def trajectory_base(world, vp, episode, px_per_m: float = 40.0) -> tuple[np.ndarray, float]:
    """The labelled map with the viewpoints and start drawn, scaled to PANEL_H; (image, scale)."""
    import cv2

    from pixnav_cli.sim.topdown import draw_topdown

    pts = vp.points()
    step = max(1, len(pts) // 400)
    points = [(p, (60, 200, 90)) for p in pts[::step]] + [(np.array([episode.start.x, episode.start.y]), (40, 140, 40))]
    base = draw_topdown(world.house, world.navgrid, points=points, px_per_m=px_per_m, labels=True, legend=False)
    scale = PANEL_H / base.shape[0]
    return cv2.resize(base, (int(round(base.shape[1] * scale)), PANEL_H), interpolation=cv2.INTER_AREA), scale


def write_objectnav_video(path: Path, trace, world, episode, vp, row: dict, cfg) -> Path:
    """One episode's mp4: first-person panel beside the labelled top-down trajectory."""
    import cv2

    from pixnav_cli.sim.topdown import world_to_map

    if not trace.frames:
        raise InputError("the trace holds no frames: run the agent with record_frames=True to write a video")
    px_per_m = 40.0
    base, scale = trajectory_base(world, vp, episode, px_per_m)
    xy = np.asarray(trace.xy, float)
    uv = world_to_map(xy, world.house, px_per_m) * scale
    plans = [(e["step"], world_to_map(np.array(e["pose"][:2]), world.house, px_per_m) * scale)
             for e in trace.events if e["kind"] == "panorama"]
    verdict = f"{'SUCCESS' if row['success'] else 'failure'} ({row['end']}), DTG {row['dtg_m']:.2f} m" if row["dtg_m"] is not None else "failure"
    frames = []
    for t, rgb in enumerate(trace.frames):
        phase = PHASE_NAMES[trace.phases[t]]
        lines = [f"find {episode.target}", f"t={t + 1} {phase}: {ACTION_NAMES[trace.actions[t]]}", f"cycle {trace.cycles[t]}"]
        left = first_person_panel(rgb, trace.goal_uv[t], lines)
        right = base.copy()
        pts = np.round(uv[: t + 1]).astype(np.int32)
        if len(pts) >= 2:
            cv2.polylines(right, [pts], False, (40, 90, 230), 2, cv2.LINE_AA)
        for step, at in plans:
            if step <= t:
                cv2.circle(right, tuple(int(v) for v in np.round(at)), 4, (240, 140, 20), -1, cv2.LINE_AA)
        yaw = trace.yaw[t]
        tip = world_to_map(xy[t] + 0.4 * np.array([math.cos(yaw), math.sin(yaw)]), world.house, px_per_m) * scale
        cv2.arrowedLine(right, tuple(int(v) for v in pts[-1]), tuple(int(round(v)) for v in tip), (20, 20, 20), 2,
                        cv2.LINE_AA, tipLength=0.4)
        if t == len(trace.frames) - 1:
            _label(right, [verdict], PANEL_H - 12)
        frames.append(np.concatenate([left, right], axis=1))
    return write_video(path, frames, float(cfg.objectnav.video_fps))


def save_trajectory_map(path: Path, trace, world, episode, vp) -> Path:
    """The final top-down trajectory as a PNG (the last video frame's right panel, full size)."""
    import cv2

    from pixnav_cli.sim.topdown import world_to_map

    base, scale = trajectory_base(world, vp, episode)
    uv = np.round(world_to_map(np.asarray(trace.xy, float), world.house, 40.0) * scale).astype(np.int32)
    cv2.polylines(base, [uv], False, (40, 90, 230), 2, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), base[:, :, ::-1])
    return path
