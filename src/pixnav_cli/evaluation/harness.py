"""The episode harness every evaluation runs on: pixel goals (`evaluation.evaluate`, and through it the
camera sweep), object navigation (`objectnav.benchmark`) and the planner score (`objectnav.planner_eval`).

An `EpisodeTask` names its slots, the house of each slot's first attempt, the worker state it needs
(a `WorldCache` and, say, a policy), how one slot becomes one report row, and how the rows become its
report. `evaluate_task` describes what runs (failing before any work), then `run_task` groups the slots
by that house (a worker rebuilds a house only when it moves to another one), runs the groups with
`evaluation.parallel.run_groups` (in process, a spawn pool or Ray), reports progress per row and sorts
the rows back into report order. Every slot's row depends only on the task and the slot, so the rows are
identical for any worker count and any scheduling.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pixnav_cli import __version__
from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.executor import ExecutorConfig
from pixnav_cli.evaluation.parallel import run_groups
from pixnav_cli.interrupts import write_bytes_atomically
from pixnav_cli.sim.scenes import load_scene
from pixnav_cli.sim.world import World


@dataclass
class EvalProgress:
    """What a progress display shows after each finished slot."""

    done: int
    total: int
    successes: int
    elapsed_s: float


class WorldCache:
    """Holds the World of the last house used (house builds are the expensive part of a slot).

    Houses come from `split` (default: the eval split)."""

    def __init__(self, cfg: PixnavConfig, split: str | None = None) -> None:
        self.cfg = cfg
        self.split = split or cfg.eval.split
        self.house_index: int | None = None
        self.world = None

    def get(self, house_index: int):
        if house_index != self.house_index:
            self.close()
            house = load_scene(self.cfg, self.split, house_index)
            self.world = World(house, self.cfg)
            self.house_index = house_index
        return self.world

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
        self.world, self.house_index = None, None


class EpisodeTask(ABC):
    """One evaluation's slots and how a worker runs them.

    Subclasses are module-level frozen dataclasses holding the resolved config as JSON (`cfg_json`) and
    names: they travel to worker processes and Ray tasks, and equal tasks share a worker's state."""

    cfg_json: str
    #: most slots per group sent to a worker (smaller: smoother progress; larger: fewer house rebuilds);
    #: None: all the slots of a house
    chunk: ClassVar[int | None] = None

    @abstractmethod
    def slots(self, cfg: PixnavConfig) -> list[Hashable]:
        """Every slot of the run, in report order."""

    @abstractmethod
    def house(self, cfg: PixnavConfig, slot: Hashable) -> int:
        """The house index of the slot's first attempt (the grouping key)."""

    @abstractmethod
    def open(self, cfg: PixnavConfig) -> dict[str, Any]:
        """A worker's state for this task; its `worlds` (a WorldCache) is closed when the state goes."""

    @abstractmethod
    def run_slot(self, state: dict[str, Any], slot: Hashable, video_dir: Path | None) -> dict:
        """One slot's report row (writing its video into `video_dir` when given)."""

    @abstractmethod
    def row_order(self, cfg: PixnavConfig) -> Callable[[dict], Any]:
        """The sort key that puts rows back into report order."""

    @abstractmethod
    def report(self, cfg: PixnavConfig, info: dict, rows: list[dict], *, elapsed_s: float, workers: int) -> dict:
        """The results report of the rows (in report order); `info` is `describe`'s."""

    def describe(self, cfg: PixnavConfig) -> dict:
        """What runs (a policy's or an agent's description), built in the parent before any slot, so a bad
        checkpoint or a missing endpoint fails before any work."""
        return {}

    def workers(self, cfg: PixnavConfig) -> int:
        """The configured worker processes (0: every core)."""
        return 1

    def executor(self, cfg: PixnavConfig) -> ExecutorConfig | None:
        """Where groups run (`executor.kind`); None: here."""
        return cfg.executor

    def video_slots(self, cfg: PixnavConfig, max_videos: int | None) -> set:
        """The slots that get a video (`max_videos` None: the config's count)."""
        return set()


# -- worker side -------------------------------------------------------------------------------------
_STATE: dict = {}


def worker_state(task: EpisodeTask) -> dict[str, Any]:
    """This process's state for `task` (built once per task; another task's state is closed first)."""
    if _STATE.get("task") != task:
        close_state()
        cfg = PixnavConfig.model_validate_json(task.cfg_json)
        _STATE.update(task.open(cfg), task=task, cfg=cfg)
    return _STATE


def close_state() -> None:
    """Close the in-process state (its pybullet client) now rather than at exit."""
    if _STATE.get("worlds") is not None:
        _STATE["worlds"].close()
    _STATE.clear()


def _run_group(args: tuple) -> list[dict]:
    task, slots, video_dir, videos = args
    state = worker_state(task)
    return [task.run_slot(state, s, video_dir if s in videos else None) for s in slots]


def house_groups(task: EpisodeTask, cfg: PixnavConfig) -> list[list]:
    """The task's slots grouped by the house of their first attempt, in chunks of at most `task.chunk`."""
    keyed = sorted(task.slots(cfg), key=lambda s: (task.house(cfg, s), s))
    chunks = []
    for _, group in groupby(keyed, key=lambda s: task.house(cfg, s)):
        group = list(group)
        size = task.chunk or len(group)
        chunks += [group[i : i + size] for i in range(0, len(group), size)]
    return chunks


# -- parent side -------------------------------------------------------------------------------------
def evaluate_task(task: EpisodeTask, cfg: PixnavConfig, *, video_dir: Path | None = None,
                  max_videos: int | None = None, progress: Callable[[EvalProgress], None] | None = None) -> dict:
    """Describe what runs (failing early), run every slot (videos into `video_dir` when given), and
    return the task's report."""
    info = task.describe(cfg)
    workers = worker_count(task.workers(cfg))
    videos = task.video_slots(cfg, max_videos) if video_dir is not None else set()
    rows, elapsed_s = run_task(task, cfg, workers, video_dir=video_dir, videos=videos, progress=progress)
    return task.report(cfg, info, rows, elapsed_s=elapsed_s, workers=workers)


def run_task(
    task: EpisodeTask,
    cfg: PixnavConfig,
    workers: int,
    *,
    video_dir: Path | None = None,
    videos: set | frozenset = frozenset(),
    progress: Callable[[EvalProgress], None] | None = None,
) -> tuple[list[dict], float]:
    """Run every slot of `task`; returns (rows in report order, elapsed seconds)."""
    if video_dir is not None:
        Path(video_dir).mkdir(parents=True, exist_ok=True)
    total = len(task.slots(cfg))
    rows: list[dict] = []
    t0 = time.perf_counter()

    def on_rows(new: list[dict]) -> None:
        rows.extend(new)
        if progress is not None:
            progress(EvalProgress(len(rows), total, sum(bool(r.get("success")) for r in rows), time.perf_counter() - t0))

    groups = house_groups(task, cfg)
    video_path = Path(video_dir) if video_dir else None
    try:
        run_groups(_run_group, lambda g: (task, g, video_path, videos), groups, workers, on_rows, task.executor(cfg))
    finally:  # the in-process state of a one-worker run: close its pybullet client now
        close_state()
    rows.sort(key=task.row_order(cfg))
    return rows, time.perf_counter() - t0


def worker_count(configured: int) -> int:
    """A section's `workers` setting: 0 means every core."""
    return configured or (os.cpu_count() or 1)


# -- reports -----------------------------------------------------------------------------------------
def report_header(report_format: str, version: int) -> dict:
    """The keys every results file starts with."""
    return {
        "format": report_format,
        "version": version,
        "pixnav_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def run_block(cfg: PixnavConfig, workers: int, episodes: int, elapsed_s: float) -> dict:
    """A report's `run` entry: where and how fast it ran."""
    return {"workers": workers, "executor": cfg.executor.kind, "elapsed_s": elapsed_s,
            "episodes_per_s": episodes / elapsed_s if elapsed_s > 0 else None}


def write_report(report: dict, path: Path) -> Path:
    """Write a report as JSON atomically (temp file in the same folder, then rename); gzip-compressed when
    the name ends in .gz (a 500-episode report is about 1 MB of JSON, 0.2 MB compressed)."""
    path = Path(path)
    text = json.dumps(finite_json(report), indent=1, allow_nan=False, default=_json_default)
    data = gzip.compress(text.encode(), mtime=0) if path.suffix == ".gz" else text.encode()
    return write_bytes_atomically(path, data, f"the report {path}")


def read_report(path: Path) -> object:
    """The JSON of a report written by write_report (gzip-compressed or not, whatever its name)."""
    raw = Path(path).read_bytes()
    return json.loads(gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw)


def finite_json(obj):
    """NaN and infinities become null (strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    return obj


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
