"""`pixnav drive`: run a policy on a robot (simulated or real) toward a pixel goal; the terminal pieces
(source selection, live status, clicking the goal, confirmation).

The library is imported in the command body (as in `cli.eval`: it loads numpy, scipy and the simulator)."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.live import Live
from rich.markup import escape
from rich.text import Text

from pixnav_cli.cli.common import console, out, parse_pixel, resolve_config
from pixnav_cli.errors import PixnavError

if TYPE_CHECKING:
    from pixnav_cli.robot.drive import DriveResult, StepInfo

app = typer.Typer()

#: the keys of `--teleop` (robot.teleop.TELEOP_KEYS; kept here so `--help` imports no library)
TELEOP_HELP = ("Drive with the keyboard and record it with --record as a demonstration: w/up ahead, a/left turn left, "
               "d/right turn right, r/f look up/down (where the robot can), space/q stop and end")


@app.callback(invoke_without_command=True)
def drive(
    ctx: typer.Context,
    robot: str | None = typer.Option(None, "--robot", help="sim | create3 | ros2 (default: robot.backend.type, sim)"),
    camera: str | None = typer.Option(None, "--camera", help="sim | oakd | ros:/TOPIC (a ROS image topic over rosbridge) | device index | URL | video file (default: sim)"),
    policy: str | None = typer.Option(None, "--policy", help="pretrained (the shipped skill, the default), a checkpoint path, heuristic or random (the baselines), or 'expert' (sim only: the shortest-path oracle)"),
    teleop: bool = typer.Option(False, "--teleop", help=TELEOP_HELP),
    pixel: str | None = typer.Option(None, "--pixel", help="Goal pixel X,Y in the first frame (omit to save the frame and pick one; optional with --teleop)"),
    target: str | None = typer.Option(None, "--target", help="Object goal, e.g. bed: turn in place, plan a pixel (planner.*), then drive"),
    dry_run: bool = typer.Option(False, "--dry-run", help="Run camera and policy, print the actions, never move"),
    yes: bool = typer.Option(False, "--yes", "-y", help="Do not ask before the first motion (Ctrl-C stops the robot; on a terminal, so do space and q)"),
    max_steps: int | None = typer.Option(None, "--max-steps", help="Stop after N actions (robot.safety.max_steps)"),
    max_duration: float | None = typer.Option(None, "--max-duration", help="Stop after S seconds (robot.safety.max_duration_s)"),
    record: Path | None = typer.Option(None, "--record", help="Append this run to a trajectory store in DIR"),
    first_frame: Path | None = typer.Option(None, "--first-frame", help="Save the first frame here (always saved, to ./pixnav_first_frame.png, when --pixel is missing: then enlarged, with pixel coordinates every 20 px)"),
    device: str = typer.Option("cpu", "--device", help="Torch device for a checkpoint policy"),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON"),
) -> None:
    """Drive toward a pixel goal: live status on stderr, the result on stdout, Stop on every exit. On a
    terminal, space or q is an e-stop (the robot stops at once, the run ends with reason estop)."""
    from pixnav_cli.robot.keys import KeyReader
    from pixnav_cli.robot.session import run_drive

    cfg = choose_sources(resolve_config(ctx, robot__safety__max_steps=max_steps, robot__safety__max_duration_s=max_duration), robot, camera)
    if pixel and target:
        raise PixnavError("give either --pixel X,Y or --target NAME, not both")
    if teleop and (policy or target or dry_run):
        raise PixnavError("--teleop is the policy (the keyboard): drop --policy, --target and --dry-run")
    goal = parse_pixel(pixel) if pixel else None
    keys = KeyReader(sys.stdin)
    confirm = None if (yes or dry_run or not cfg.robot.safety.confirm or cfg.robot.backend.type == "sim") else _confirm(cfg, keys.active)
    with LiveStatus(console) as status:
        if teleop:
            status.note(f"teleop: {TELEOP_HELP}")
        elif keys.active:
            status.note("space or q: e-stop")
        result = run_drive(cfg, policy or "pretrained", goal, teleop=teleop, keys=keys, on_warning=status.warn, target=target,
                           dry_run=dry_run, confirm=confirm, on_step=status.update, on_note=status.note, record=record,
                           first_frame_path=first_frame, device=device, pick=None if teleop else pick_pixel)
    if as_json:
        out.print_json(json.dumps(result.as_dict()))
    else:
        out.print(status.summary(result), markup=False, highlight=False)
    if result.reason == "interrupted":
        raise typer.Exit(result.exit_code or 130)
    if not result.ok:
        raise PixnavError(result.message or f"drive ended: {result.reason}")


def _confirm(cfg, keys: bool):
    def ask() -> bool:
        b, where = cfg.robot.backend, getattr(cfg.robot.backend, "url", None) or getattr(cfg.robot.backend, "name", None) or ""
        how = "Ctrl-C, space or q stops it" if keys else "Ctrl-C stops it"
        try:
            return typer.confirm(f"Drive the {b.type} robot {where} now (max {cfg.robot.safety.max_steps} steps)? {how}", err=True)
        except typer.Abort:
            return False

    return ask


def choose_sources(cfg: Any, robot: str | None, camera: str | None) -> Any:
    """Apply --robot / --camera. A --robot equal to the configured type keeps its settings (from --config)."""
    from pixnav_cli.config import with_overrides
    from pixnav_cli.robot.base import check_robot_type
    from pixnav_cli.robot.camera import camera_config_from_source

    if robot is not None:
        check_robot_type(robot)
    if robot is not None and robot != cfg.robot.backend.type:
        cfg = with_overrides(cfg, **{"robot.backend": {"type": robot}})
    if camera is not None:
        wanted = camera_config_from_source(camera)
        current = cfg.robot.camera.model_dump()
        if current.get("type") == wanted["type"]:
            wanted = {**current, **wanted}  # keep e.g. hfov_deg from the config file
        cfg = with_overrides(cfg, **{"robot.camera": wanted})
    elif cfg.robot.backend.type != "sim" and cfg.robot.camera.type == "sim":
        cfg = with_overrides(cfg, **{"robot.camera": {"type": "opencv", "source": "0"}})
    return cfg


def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.1f}"


def pose_text(pose: tuple | None) -> str:
    """An odometry pose (x_m, y_m, yaw_rad, ...) with its units: 'x 0.25 m  y 0.00 m  yaw 30 deg'."""
    if pose is None:
        return "no odometry"
    return f"x {pose[0]:.2f} m  y {pose[1]:.2f} m  yaw {math.degrees(pose[2]):.0f} deg"


class LiveStatus:
    """rich Live status on a terminal; one line per step otherwise (logs, CI)."""

    def __init__(self, console: Any) -> None:
        self.console = console
        self.live: Any = None
        self.last: StepInfo | None = None

    def __enter__(self) -> LiveStatus:
        return self  # Live starts at the first step, after any confirmation prompt

    def __exit__(self, *exc) -> None:
        if self.live is not None:
            self.live.__exit__(*exc)

    def line(self, s: StepInfo) -> str:
        """One step once done: the action, how it went (BUMP, ok, or not run in a dry run), the pose after it,
        then what the policy predicted (goal pixel, temporal distance) and the control rate."""
        outcome = "BUMP" if s.bumped else "ok" if s.moved else "dry run"
        return (f"step {s.step:3d}  {s.action_name:<10} {outcome:<7} -> {pose_text(s.pose)}  "
                f"track ({_fmt(s.track[0])}, {_fmt(s.track[1])})  distance {_fmt(s.distance)}  {s.fps:.1f} fps")

    def update(self, s: StepInfo) -> None:
        self.last = s
        if self.live is None and self.console.is_terminal:
            self.live = Live(console=self.console, refresh_per_second=8, transient=False)
            self.live.__enter__()
        if self.live is not None:
            self.live.update(Text(self.line(s)))
        else:
            self.console.print(self.line(s), markup=False, highlight=False, soft_wrap=True)

    def note(self, msg: str) -> None:
        self.console.print(f"[dim]{escape(msg)}[/]" if self.console.is_terminal else escape(msg), highlight=False, soft_wrap=True)

    def warn(self, msg: str) -> None:
        """One red line (an undelivered stop): printed at once, above the live status."""
        self.console.print(f"[bold red]{escape(msg)}[/]", highlight=False, soft_wrap=True)

    def summary(self, r: DriveResult) -> str:
        pose = "" if r.final_pose is None else f", final pose {pose_text(r.final_pose)}"
        extra = "".join(f" {k}={v}" for k, v in r.extra.items())
        rec = f" recorded as episode {r.episode_index}" if r.episode_index is not None else ""
        lost = f", {r.stops_undelivered} stops NOT delivered" if r.stops_undelivered else ""
        return f"{r.reason}: {r.steps} steps, {r.collisions} collisions, {r.duration_s:.1f} s{lost}{pose}{extra}{rec}"


def pick_pixel(rgb: Any) -> tuple[float, float] | None:
    """Let the user click the goal on the first frame in an OpenCV window; None without a display or GUI.

    opencv-python-headless (the default install) has no GUI: then the frame is only saved to a file.
    """
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None
    import cv2

    from pixnav_cli.robot.pixel_grid import view_scale

    title = "pixnav: click the goal (Esc cancels)"
    clicked: list[tuple[float, float]] = []
    scale = view_scale(rgb.shape[1])
    big = cv2.resize(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    try:
        cv2.namedWindow(title)
        cv2.setMouseCallback(title, lambda ev, x, y, *_: clicked.append((x / scale, y / scale)) if ev == cv2.EVENT_LBUTTONDOWN else None)
        while not clicked:
            cv2.imshow(title, big)
            if cv2.waitKey(30) == 27:
                break
        cv2.destroyWindow(title)
    except cv2.error:  # no GUI backend
        return None
    return (float(round(clicked[0][0])), float(round(clicked[0][1]))) if clicked else None
