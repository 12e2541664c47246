"""Camera sweep (the paper's Table 2): one policy, evaluated zero-shot under changed rendering cameras
(one pixel-goal `evaluate` per camera, on the episode harness).

The baseline camera is the config's; each variation changes the height or the field of view alone. The
policy is never retrained. Each camera gets the same episode slots (houses, seeds, start poses of the
first attempt), but goal pixels are drawn in that camera's first frame, so the goals differ as they
must: a pixel goal only exists in an image.

A sweep is long (the paper's grid at 500 episodes is 10,000 episodes): `sweep_plan` says its size and
about how long it takes before it starts, and `run_sweep` writes the report and its plot as each camera
finishes, so an interrupted sweep keeps the cameras it finished (`"complete": false`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.config.loader import field_range
from pixnav_cli.config.sim import CameraConfig
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.evaluation.harness import EvalProgress, report_header, worker_count, write_report
from pixnav_cli.evaluation.plot import plot_sweep
from pixnav_cli.interrupts import deferred_signals, keeping

SWEEP_FORMAT = "pixnav-sweep"
#: the paper's Table 2 variations around its (0.88 m, 79 deg) camera
PAPER_HEIGHTS_M = (0.48, 1.28)
PAPER_HFOVS_DEG = (60.0, 100.0)
METRICS = ("sr", "spl", "dtg_m")
#: evaluation speed per worker process, for the estimate `sweep_plan` prints: the shipped (pretrained) policy
#: ran 3.13 episodes/s with 2 workers on a 2-core machine (`pixnav sweep-camera --height 0.48`, issue #32).
#: Other policies and --max-steps change it, so the estimate is "about".
EPISODES_PER_S_PER_WORKER = 1.6


@dataclass(frozen=True)
class CameraSetting:
    height_m: float
    hfov_deg: float
    baseline: bool = False

    @property
    def label(self) -> str:
        return f"{self.height_m:.2f} m / {self.hfov_deg:g} deg"


def camera_grid(cfg: PixnavConfig, heights: list[float] | None = None, hfovs: list[float] | None = None) -> list[CameraSetting]:
    """Baseline first, then each height at the baseline FOV and each FOV at the baseline height. With
    neither given: the paper's grid (0.48 and 1.28 m; 60 and 100 deg)."""
    if not heights and not hfovs:
        heights, hfovs = list(PAPER_HEIGHTS_M), list(PAPER_HFOVS_DEG)
    h0, f0 = cfg.camera.height_m, cfg.camera.hfov_deg
    grid = [CameraSetting(h0, f0, baseline=True)]
    seen = {(h0, f0)}
    for flag, key, values in (("--height", "height_m", heights or []), ("--hfov", "hfov_deg", hfovs or [])):
        for v in values:  # the whole grid is checked before the baseline is evaluated
            _check_camera_value(cfg, flag, key, v)
    for h, f in [(float(h), f0) for h in heights or []] + [(h0, float(f)) for f in hfovs or []]:
        if (h, f) not in seen:
            seen.add((h, f))
            grid.append(CameraSetting(h, f))
    return grid


def _check_camera_value(cfg: PixnavConfig, flag: str, key: str, value: float) -> None:
    try:
        CameraConfig.model_validate({**cfg.camera.model_dump(), key: value})
    except ValidationError as err:
        allowed = field_range(("camera", key))
        raise InputError(f"bad {flag} {value:g}: {err.errors()[0]['msg'].lower()}{'; ' + allowed if allowed else ''}") from None


def relative_change(value: float | None, base: float | None) -> float | None:
    """(value - base) / base; None where undefined (a zero or missing baseline)."""
    if value is None or base is None or value != value or base != base or base == 0:
        return None
    return (value - base) / base


def sweep_plan(cfg: PixnavConfig, cameras: list[CameraSetting]) -> str:
    """One line before a sweep starts: how many episodes, and about how long they take (local workers)."""
    levels, per_level = len(cfg.eval.levels), cfg.eval.episodes
    total = len(cameras) * levels * per_level
    size = (f"{_count(len(cameras), 'camera')} x {_count(levels, 'level')} x {_count(per_level, 'episode')} "
            f"= {_count(total, 'episode')}")
    if cfg.executor.kind != "local":
        return size  # a cluster's speed is not known here
    workers = worker_count(cfg.eval.workers)
    seconds = total / (EPISODES_PER_S_PER_WORKER * min(workers, os.cpu_count() or 1))  # more workers than cores: no faster
    return f"{size}, about {_duration(seconds)} at {_count(workers, 'worker')}"


def _count(n: int, noun: str) -> str:
    return f"{n:,} {noun}" + ("" if n == 1 else "s")


def _duration(seconds: float) -> str:
    if seconds < 60:
        return f"{max(1, round(seconds))} s"
    if seconds < 90 * 60:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"


def run_sweep(
    cfg: PixnavConfig,
    policy_name: str,
    cameras: list[CameraSetting],
    report_path: Path,
    plot_path: Path,
    progress: Callable[[EvalProgress], None] | None = None,
) -> dict:
    """`sweep_camera`, writing the report (JSON) and its plot (PNG), each atomically, as every camera finishes:
    an interrupted sweep leaves both holding the cameras it finished; a stop's one line says so."""
    saved: list[dict] = []

    def save(report: dict) -> None:
        with deferred_signals():  # a stop waits for the pair: the note below never lags the files
            write_report(report, report_path)
            plot_sweep(report, plot_path)
            saved[:] = [report]

    def note() -> str:
        if not saved:
            return "rerun the command (no camera had finished: nothing was written)"
        done = saved[0]["cameras_finished"]
        return (f"rerun the command for the whole sweep ({report_path} and {plot_path} keep the {len(done)} of "
                f"{len(cameras)} cameras that finished: {'; '.join(done)})")

    with keeping(note):
        return sweep_camera(cfg, policy_name, cameras, progress, on_camera=save)


def sweep_camera(
    cfg: PixnavConfig,
    policy_name: str,
    cameras: list[CameraSetting],
    progress: Callable[[EvalProgress], None] | None = None,
    on_camera: Callable[[dict], None] | None = None,
) -> dict:
    """Evaluate `policy_name` under each camera, in order (the baseline first); returns the sweep report
    (per-camera eval reports inside). `on_camera` gets the report so far after each camera."""
    per_camera = cfg.eval.episodes * len(cfg.eval.levels)
    results: list[tuple[CameraSetting, dict]] = []
    t0 = time.perf_counter()
    won = 0  # successes in the cameras already finished
    sweep: dict = {}
    for i, cam in enumerate(cameras):
        c = with_overrides(cfg, **{"camera.height_m": cam.height_m, "camera.hfov_deg": cam.hfov_deg})

        def step(p: EvalProgress, i: int = i, won: int = won) -> None:
            if progress is not None:
                progress(EvalProgress(i * per_camera + p.done, len(cameras) * per_camera, won + p.successes,
                                      time.perf_counter() - t0))

        report = evaluate(c, policy_name, progress=step)
        won += sum(bool(r.get("success")) for r in report["episodes"])
        results.append((cam, report))
        sweep = sweep_report(cameras, results, time.perf_counter() - t0)
        if on_camera is not None:
            on_camera(sweep)
    return sweep


def sweep_report(cameras: list[CameraSetting], results: list[tuple[CameraSetting, dict]], elapsed_s: float) -> dict:
    """The sweep report of the cameras finished so far (`results`, the baseline's among them) out of `cameras`."""
    base = next(r for cam, r in results if cam.baseline)
    rows = []
    for cam, report in results:
        rel = {level: {m: relative_change(s[m], base["levels"][level][m]) for m in METRICS}
               for level, s in report["levels"].items()}
        rows.append({"height_m": cam.height_m, "hfov_deg": cam.hfov_deg, "baseline": cam.baseline, "label": cam.label,
                     "levels": report["levels"], "relative_to_baseline": rel, "episodes": report["episodes"],
                     "run": report["run"]})
    first = results[0][1]
    protocol = {k: v for k, v in first["protocol"].items() if k != "camera"}
    return {
        **report_header(SWEEP_FORMAT, 1),
        "policy": first["policy"],
        "protocol": protocol,
        "baseline_camera": {"height_m": cameras[0].height_m, "hfov_deg": cameras[0].hfov_deg},
        "complete": len(results) == len(cameras),
        "cameras_planned": [cam.label for cam in cameras],
        "cameras_finished": [cam.label for cam, _ in results],
        "cameras": rows,
        "elapsed_s": elapsed_s,
        "config": first["config"],
    }
