"""One `pixnav drive` run end to end: policy, robot, camera, the drive loop, and the recording.

With `teleop=True` the policy is the keyboard (`robot.teleop.TeleopPolicy`, fed by `keys`), the goal pixel
is optional (recorded when given) and the run is recorded like any other: a demonstration."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.errors import ConfigError, InputError
from pixnav_cli.interrupts import write_image, writing
from pixnav_cli.planner.pipeline import check_target
from pixnav_cli.policy.interface import PixelGoalPolicy, uses_depth
from pixnav_cli.policy.registry import make_policy
from pixnav_cli.policy.runner import CheckpointPolicy
from pixnav_cli.robot.base import OfflineRobot, make_robot
from pixnav_cli.robot.camera import frame_adapter, make_camera
from pixnav_cli.robot.drive import DriveResult, StepInfo, drive
from pixnav_cli.robot.keys import KeyReader
from pixnav_cli.robot.pixel_grid import pixel_grid_picture
from pixnav_cli.robot.recording import DriveRecorder, SimGoalTruth
from pixnav_cli.robot.safety import FrameSource, StopSender, stop_on_signal
from pixnav_cli.robot.sim import sim_oracle
from pixnav_cli.robot.target import plan_pixel_goal
from pixnav_cli.robot.teleop import TeleopPolicy

#: the goal of a teleoperated run without --pixel (none is recorded)
NO_GOAL = (math.nan, math.nan)


def align_to_policy(cfg: Any, policy_cfg: Any) -> tuple[Any, list[str]]:
    """Use the camera and action sizes the policy was trained with; returns (cfg, notes on what changed)."""
    notes = []
    update = {}
    for section in ("camera", "actions"):
        ours, theirs = getattr(cfg, section), getattr(policy_cfg, section)
        if ours != theirs:
            diff = [f"{k} {getattr(ours, k)}->{getattr(theirs, k)}" for k in type(ours).model_fields if getattr(ours, k) != getattr(theirs, k)]
            notes.append(f"{section} set from the checkpoint: {', '.join(diff)}")
            update[section] = theirs
    return (cfg.model_copy(update=update) if update else cfg), notes


def save_frame(rgb: np.ndarray, path: Path, grid: bool = False) -> Path:
    """The frame as an image file; `grid`: enlarged, with pixel ticks and coordinates to pick `--pixel` from."""
    return write_image(path, pixel_grid_picture(rgb) if grid else rgb)


def run_drive(
    cfg: Any,
    policy: str | PixelGoalPolicy | None,
    goal_pixel: tuple[float, float] | None,
    *,
    teleop: bool = False,
    keys: KeyReader | None = None,
    on_warning: Callable[[str], None] | None = None,
    target: str | None = None,
    dry_run: bool = False,
    confirm: Callable[[], bool] | None = None,
    on_step: Callable[[StepInfo], None] | None = None,
    on_note: Callable[[str], None] = lambda _msg: None,
    record: str | Path | None = None,
    first_frame_path: str | Path | None = None,
    robot_kwargs: dict | None = None,
    device: str = "cpu",
    pick: Callable[[np.ndarray], tuple[float, float] | None] | None = None,
) -> DriveResult:
    """Drive `policy` (a name for `policy.registry.make_policy`: 'expert', 'heuristic', a checkpoint path...,
    or a PixelGoalPolicy) to `goal_pixel` in the first frame, or (with `target`) to the pixel the planner
    picks from a panorama taken by turning in place. `teleop`: the keyboard drives (`keys` must be a
    terminal). `keys` also gives the e-stop (space or q); `on_warning` hears of every undelivered stop."""
    if teleop:
        policy = TeleopPolicy(on_note=on_note)
    if isinstance(policy, str):
        cfg, policy = _policy_by_name(cfg, policy, device, on_note)
    teleop = isinstance(policy, TeleopPolicy)
    if teleop and (keys is None or not keys.active):
        raise InputError("--teleop reads single keys from the terminal: run it in a terminal, not with stdin from a pipe or a file")
    _check_before_connecting(cfg, policy, goal_pixel)
    if target is not None:
        note = check_target(target, cfg.planner, "images")  # the robot's panorama is images, even in the sim
        if note:
            on_note(note)
    robot = make_robot(cfg, **(robot_kwargs or {}))
    if dry_run and not robot.capabilities.camera:  # it never moves and gives no frames: it need not be there
        robot = OfflineRobot(robot)
    stopper = StopSender(robot, on_warning)
    with robot:
        camera = make_camera(cfg, robot)
        with camera:
            adapter = None if camera.in_process else frame_adapter(cfg, camera)
            frames = FrameSource(camera, adapter, cfg.robot.safety.frame_stall_s)
            try:
                first = frames.read()
                if adapter is not None and adapter.warning:
                    on_note(adapter.warning)
                plan_info = None
                if target:
                    if confirm is not None and not dry_run and not confirm():
                        return DriveResult(reason="declined", steps=0, message="not confirmed: the robot did not move")
                    confirm = None
                    planned = _plan_target(robot, frames, cfg, target, dry_run, on_note, stopper)
                    if isinstance(planned, DriveResult):
                        return planned
                    goal_pixel, plan_info = planned
                    first = frames.read()
                if teleop and goal_pixel is None and not first_frame_path:
                    goal_pixel = NO_GOAL  # a demonstration without a goal pixel: none is recorded
                else:
                    goal_pixel = _goal_in(first, goal_pixel, pick, first_frame_path, on_note)
                sim = getattr(robot, "world", None) is not None
                has_goal = all(math.isfinite(v) for v in goal_pixel)
                truth = SimGoalTruth(robot, cfg, goal_pixel) if sim and has_goal else None
                oracle = sim_oracle(robot, cfg, goal_pixel) if policy.privileged else None
                split = cfg.scene.split if sim else "real"  # sim: the house split, so `data show` can rebuild it
                recorder = DriveRecorder(record, cfg, split=split, truth=truth) if record else None
                result = drive(robot, frames, policy, goal_pixel, cfg.robot.safety, oracle=oracle, dry_run=dry_run,
                               confirm=confirm, on_step=on_step, recorder=recorder, first_frame=first, keys=keys,
                               stopper=stopper)
                _complete(result, robot, policy, goal_pixel, plan_info, truth, recorder, sim)
                return result
            finally:
                frames.close()


def _plan_target(robot, frames, cfg: Any, target: str, dry_run: bool, on_note: Callable[[str], None],
                 stopper: StopSender) -> tuple[tuple[float, float], dict] | DriveResult:
    """`--target`: look around and let the planner pick the pixel goal -> (goal pixel, plan info); Ctrl-C
    while planning stops the robot and gives the run's result instead."""
    try:
        with stop_on_signal(stopper):
            return plan_pixel_goal(robot, frames, cfg, target, dry_run=dry_run, on_note=on_note)
    except KeyboardInterrupt:
        delivered = stopper.stop("after an interrupt while planning")
        return DriveResult(reason="interrupted", steps=0, message="interrupted while planning: the robot was stopped",
                           stops_sent=stopper.sent, stops_undelivered=stopper.undelivered, final_stop_delivered=delivered)


def _complete(result: DriveResult, robot, policy: PixelGoalPolicy, goal_pixel: tuple[float, float], plan_info: dict | None,
              truth: SimGoalTruth | None, recorder: DriveRecorder | None, sim: bool) -> None:
    """Add the plan and (sim) the geodesic distances to the result, and save the run when recording."""
    if plan_info is not None:
        result.extra["plan"] = plan_info
    if truth is not None:
        result.extra["start_geodesic_m"] = round(truth.start_geodesic_m, 3)
        result.extra["final_geodesic_m"] = round(truth.geodesic_m(), 3)
    if recorder is not None and len(recorder):
        info = {**_run_info(result, robot.type), "policy": policy.name}
        with writing(f"the recording {recorder.path} (the robot was stopped first)", None, recorder.path):
            result.episode_index = recorder.save(goal_pixel, info, **_goal_meta(truth, robot if sim else None))


def _policy_by_name(cfg: Any, name: str, device: str, on_note: Callable[[str], None]) -> tuple[Any, PixelGoalPolicy]:
    """`make_policy(name)`; a checkpoint's camera and action sizes replace the run's (a note says what changed)."""
    policy = make_policy(name, cfg, device=device)
    if isinstance(policy, CheckpointPolicy):
        cfg, notes = align_to_policy(cfg, policy.runner.cfg)
        for note in notes:
            on_note(note)
        policy.camera = cfg.camera  # this robot's calibration places the goal (models with model.dead_reckoning)
    return cfg, policy


def _goal_in(first: np.ndarray, goal_pixel: tuple[float, float] | None, pick: Callable | None,
             first_frame_path: str | Path | None, on_note: Callable[[str], None]) -> tuple[float, float]:
    """The goal pixel in the first frame: the given one, else a picked one; the frame is saved when asked for
    or when there is no goal (then with a pixel grid, so one can be picked on it)."""
    if goal_pixel is None and pick is not None:
        goal_pixel = pick(first)
    if goal_pixel is None or first_frame_path:
        grid = goal_pixel is None
        frame_file = save_frame(first, Path(first_frame_path or "pixnav_first_frame.png"), grid=grid)
        on_note(f"first frame saved to {frame_file}" + (" (enlarged; its ticks and numbers are frame pixels)" if grid else ""))
    if goal_pixel is None:
        raise InputError(f"no goal: pick a pixel on {frame_file} ({first.shape[1]}x{first.shape[0]}) and pass --pixel X,Y")
    x, y = goal_pixel
    if not (0 <= x <= first.shape[1] - 1 and 0 <= y <= first.shape[0] - 1):
        raise InputError(f"--pixel {x:g},{y:g} is outside the {first.shape[1]}x{first.shape[0]} frame: pick one inside it")
    return goal_pixel


def _check_before_connecting(cfg: Any, policy: PixelGoalPolicy, goal_pixel: tuple[float, float] | None) -> None:
    """Fail on a wrong flag before a robot is woken up."""
    if policy.privileged and cfg.robot.backend.type != "sim":
        raise ConfigError(f"--policy expert needs the simulator's map: use --robot sim, or pass a checkpoint for --robot {cfg.robot.backend.type}")
    if uses_depth(policy):  # not in the paper: model.depth_input, heuristic-depth, heuristic-map without an estimator; robots here stream RGB only
        raise ConfigError(f"--policy {getattr(policy, 'name', policy)} takes depth frames, and `pixnav drive` has no depth "
                          "source yet: drive an RGB policy (pretrained, heuristic), or evaluate this one with `pixnav eval`")
    w, h = cfg.camera.width, cfg.camera.height
    if goal_pixel is not None and not (0 <= goal_pixel[0] <= w - 1 and 0 <= goal_pixel[1] <= h - 1):
        raise InputError(f"--pixel {goal_pixel[0]:g},{goal_pixel[1]:g} is outside the policy's {w}x{h} frame: pick one inside it")


def _run_info(result: DriveResult, robot_type: str) -> dict:
    return {"robot": robot_type, "reason": result.reason, "steps": result.steps, "collisions": result.collisions,
            "duration_s": round(result.duration_s, 3), "dry_run": result.dry_run}


def _goal_meta(truth: SimGoalTruth | None, robot: Any) -> dict:
    """The sim goal's ground truth (when there is a goal) and the house (on the sim robot, `robot` not None)."""
    meta: dict = {}
    if truth is not None:
        g = truth.start_geodesic_m
        meta.update(goal_point=truth.point, goal_target=truth.target, geodesic_m=g if math.isfinite(g) else math.nan)
    if robot is not None:
        house = robot.house
        meta["scene_seed"] = int(house.seed)
        meta["house_index"] = int(getattr(house, "index", -1))
        if hasattr(house, "content_hash"):  # a scan (sim.scan.scan.Scan)
            meta.update(scan=str(house.path), scan_sha256=house.content_hash)
    return meta
