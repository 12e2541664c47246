"""Camera sweep (the paper's Table 2): one policy, evaluated zero-shot under changed rendering cameras
(one pixel-goal `evaluate` per camera, on the episode harness).

The baseline camera is the config's; each variation changes the height or the field of view alone. The
policy is never retrained. Each camera gets the same episode slots (houses, seeds, start poses of the
first attempt), but goal pixels are drawn in that camera's first frame, so the goals differ as they
must: a pixel goal only exists in an image.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import ValidationError

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.config.loader import field_range
from pixnav_cli.config.sim import CameraConfig
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.evaluation.harness import EvalProgress, report_header

SWEEP_FORMAT = "pixnav-sweep"
#: the paper's Table 2 variations around its (0.88 m, 79 deg) camera
PAPER_HEIGHTS_M = (0.48, 1.28)
PAPER_HFOVS_DEG = (60.0, 100.0)
METRICS = ("sr", "spl", "dtg_m")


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


def sweep_camera(
    cfg: PixnavConfig,
    policy_name: str,
    cameras: list[CameraSetting],
    progress: Callable[[EvalProgress], None] | None = None,
) -> dict:
    """Evaluate `policy_name` under each camera; returns the sweep report (per-camera eval reports inside)."""
    per_camera = cfg.eval.episodes * len(cfg.eval.levels)
    results = []
    t0 = time.perf_counter()
    won = 0  # successes in the cameras already finished
    for i, cam in enumerate(cameras):
        c = with_overrides(cfg, **{"camera.height_m": cam.height_m, "camera.hfov_deg": cam.hfov_deg})

        def step(p: EvalProgress, i: int = i, won: int = won) -> None:
            if progress is not None:
                progress(EvalProgress(i * per_camera + p.done, len(cameras) * per_camera, won + p.successes,
                                      time.perf_counter() - t0))

        report = evaluate(c, policy_name, progress=step)
        won += sum(bool(r.get("success")) for r in report["episodes"])
        results.append((cam, report))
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
        "cameras": rows,
        "elapsed_s": time.perf_counter() - t0,
        "config": first["config"],
    }
