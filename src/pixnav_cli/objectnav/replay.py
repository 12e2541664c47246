"""ObjectNav episode videos (the paper's Figure 5): what the robot saw, its current pixel goal, and the
whole trajectory on a top-down map with the rooms labelled (drawn with `evaluation.video`'s composer).

Left: the first-person frame before each action (upscaled), the current pixel goal's projection (green
ring, when in view and not occluded), the step, the phase (panorama, face, policy, level, stop) and the
action. Right: `sim.topdown.draw_topdown` with room names, the target's viewpoints (green dots), the path
walked so far (blue), the points where the robot planned (orange) and the agent (arrow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pixnav_cli.actions import ACTION_NAMES
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.video import (
    PANEL_H,
    PX_PER_M,
    TopDownTrack,
    first_person_panel,
    label,
    write_panels,
)

PHASE_NAMES = {"L": "level", "P": "panorama", "F": "face", "N": "policy", "S": "stop"}


def trajectory_track(world, vp, episode, trace) -> TopDownTrack:
    """The labelled map with the viewpoints and start drawn, and the trace's path on it."""
    from pixnav_cli.sim.topdown import draw_topdown  # (sim.topdown imports cv2)

    pts = vp.points()
    step = max(1, len(pts) // 400)
    points = [(p, (60, 200, 90)) for p in pts[::step]] + [(np.array([episode.start.x, episode.start.y]), (40, 140, 40))]
    topdown = draw_topdown(world.house, world.navgrid, points=points, px_per_m=PX_PER_M, labels=True, legend=False)
    return TopDownTrack(topdown, world.house, trace.xy, trace.yaw)


def write_objectnav_video(path: Path, trace, world, episode, vp, row: dict, cfg) -> Path:
    """One episode's video: first-person panel beside the labelled top-down trajectory."""
    if not trace.frames:
        raise InputError("the trace holds no frames: run the agent with record_frames=True to write a video")
    track = trajectory_track(world, vp, episode, trace)
    plans = [(e["step"], track.to_panel(np.array(e["pose"][:2]))) for e in trace.events if e["kind"] == "panorama"]
    verdict = f"{'SUCCESS' if row['success'] else 'failure'} ({row['end']}), DTG {row['dtg_m']:.2f} m" if row["dtg_m"] is not None else "failure"
    n = len(trace.frames)

    def left(t: int) -> np.ndarray:
        phase = PHASE_NAMES[trace.phases[t]]
        lines = [f"find {episode.target}", f"t={t + 1} {phase}: {ACTION_NAMES[trace.actions[t]]}", f"cycle {trace.cycles[t]}"]
        return first_person_panel(trace.frames[t], trace.goal_uv[t], lines)

    def right(t: int) -> np.ndarray:
        img = track.frame(t, dots=[at for step, at in plans if step <= t])
        if t == n - 1:
            label(img, [verdict], PANEL_H - 12)
        return img

    return write_panels(path, n, left, right, float(cfg.objectnav.video_fps))


def save_trajectory_map(path: Path, trace, world, episode, vp) -> Path:
    """The final top-down trajectory as a PNG (the last video frame's right panel, full size)."""
    import cv2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), trajectory_track(world, vp, episode, trace).walked()[:, :, ::-1])
    return path
