"""`--target bed`: look around by turning in place, ask the planner for a pixel goal, face that view.

On the sim robot the panorama is `planner.panorama.capture_panorama` (rendered views at the exact
headings, with the ground truth the offline `prior` planner and `sim` grounding use); the robot does not
move while it is captured. On a real robot it turns left `turns_per_view` actions between views and
keeps the (adapted) camera frame of each, so views are `k * turns_per_view * actions.turn_deg` apart.
Then it turns (the shorter way) to the chosen view's heading; the goal pixel is in that view, which is
what the camera sees again once it faces that heading.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pixnav_cli.actions import Action
from pixnav_cli.planner.panorama import capture_panorama
from pixnav_cli.planner.pipeline import plan
from pixnav_cli.planner.types import Panorama, View
from pixnav_cli.robot.safety import FrameSource


def view_turns(cfg: Any) -> tuple[int, float]:
    """(turn actions between views, the resulting view spacing in degrees)."""
    turn = cfg.actions.turn_deg
    k = max(1, round(cfg.planner.view_spacing_deg / turn))
    return k, k * turn


def capture_by_turning(robot: Any, frames: FrameSource, cfg: Any, *, move: bool = True) -> tuple[Any, float]:
    """Returns (Panorama, the robot's heading now relative to view 0, degrees)."""
    k, spacing = view_turns(cfg)
    if getattr(robot, "world", None) is not None:
        return capture_panorama(robot.world, num_views=cfg.planner.num_views, spacing_deg=spacing), 0.0
    num_views = cfg.planner.num_views if move else 1
    views, heading = [], 0.0
    for i in range(num_views):
        views.append(View(angle_deg=heading, rgb=frames.read()))
        if i < num_views - 1:
            for _ in range(k):
                robot.act(Action.TURN_LEFT)
            heading += spacing
    return Panorama(views=views, source="images", meta={"robot": robot.type, "turns_per_view": k}), heading


def turn_to(robot: Any, heading_deg: float, goal_deg: float, turn_deg: float) -> int:
    """Turn the shorter way from `heading_deg` to `goal_deg`; returns the signed number of turns (+ left)."""
    delta = (goal_deg - heading_deg + 180.0) % 360.0 - 180.0
    n = round(abs(delta) / turn_deg)
    action = Action.TURN_LEFT if delta > 0 else Action.TURN_RIGHT
    for _ in range(n):
        robot.act(action)
    return n if delta > 0 else -n


def plan_pixel_goal(robot: Any, frames: FrameSource, cfg: Any, target: str, *, dry_run: bool = False,
                    on_note: Callable[[str], None] = lambda _m: None) -> tuple[tuple[float, float], dict]:
    """Panorama -> planner -> (goal pixel for the next frame, a summary of the plan)."""
    pano, heading = capture_by_turning(robot, frames, cfg, move=not dry_run)
    on_note(f"panorama: {len(pano.views)} views ({pano.source}); planning '{target}' with the {cfg.planner.type} planner")
    result = plan(target, pano, cfg.planner)
    goal = result.goal
    turns = 0 if dry_run else turn_to(robot, heading, goal.angle_deg, cfg.actions.turn_deg)
    info = {"target": result.target, "view_id": goal.view_id, "angle_deg": goal.angle_deg, "pixel": list(goal.pixel),
            "query": goal.query, "source": goal.source, "planner": result.planner, "turns": turns,
            "reason": getattr(result.decision, "reason", None)}
    on_note(f"plan: view {goal.view_id} at {goal.angle_deg:g} deg, pixel {goal.pixel} ({goal.query}, {goal.source}); turned {turns:+d}")
    return (float(goal.pixel[0]), float(goal.pixel[1])), {k: v for k, v in info.items() if v is not None and not (isinstance(v, float) and math.isnan(v))}
