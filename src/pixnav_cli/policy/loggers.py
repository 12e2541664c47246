"""Where a training run's numbers go: metrics.jsonl always, TensorBoard and Weights & Biases on request.

A `RunLogger` takes scalars per step and split (`log(record)`, the same dicts metrics.jsonl holds) and
pictures (`image(tag, step, rgb)`). `make_loggers` builds the ones `train.logger` names:

- `jsonl`: metrics.jsonl, the record every other tool reads (`pixnav runs show`); always on.
- `tensorboard`: event files in the run directory through torch's SummaryWriter (needs the
  `tensorboard` package: `pip install 'pixnav-cli[tensorboard]'`). `auto` uses it when it is installed.
- `wandb`: a Weights & Biases run (`pip install 'pixnav-cli[wandb]'`); `WANDB_MODE=offline` keeps it on disk.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pixnav_cli.errors import missing_extra

#: keys of a record that are not metrics
_NOT_METRICS = {"step", "split"}


def scalars(record: dict) -> dict[str, float]:
    """The finite numeric metrics of a record (bools and non-numbers left out)."""
    return {k: float(v) for k, v in record.items()
            if k not in _NOT_METRICS and isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)}


class RunLogger:
    """One destination for a run's metrics and pictures."""

    def log(self, record: dict) -> None:
        """A metrics record: {"step": int, "split": "train" | "val", name: value, ...}."""

    def image(self, tag: str, step: int, rgb: np.ndarray) -> None:
        """An (H, W, 3) uint8 picture."""

    def close(self) -> None:
        pass


class JsonlLogger(RunLogger):
    def __init__(self, path: Path) -> None:
        self.path = path

    def log(self, record: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")


class TensorBoardLogger(RunLogger):
    """Scalars as `<split>/<metric>` (so train and val curves of a metric sit side by side)."""

    def __init__(self, run_dir: Path, purge_step: int | None = None) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise missing_extra("tensorboard", "tensorboard") from None
        # purge_step: a resumed run drops the events a killed run wrote past its checkpoint
        self.writer = SummaryWriter(log_dir=str(run_dir), purge_step=purge_step)

    def log(self, record: dict) -> None:
        split, step = record.get("split", "train"), int(record["step"])
        for k, v in scalars(record).items():
            self.writer.add_scalar(f"{split}/{k}", v, step)
        self.writer.flush()

    def image(self, tag: str, step: int, rgb: np.ndarray) -> None:
        self.writer.add_image(tag, np.ascontiguousarray(rgb), step, dataformats="HWC")
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


class WandbLogger(RunLogger):
    def __init__(self, run_dir: Path, config: dict, resume: bool) -> None:
        try:
            import wandb
        except ImportError:
            raise missing_extra("wandb", "wandb") from None
        self.wandb = wandb
        self.run = wandb.init(project="pixnav", name=run_dir.name, dir=str(run_dir), config=config,
                              id=_wandb_id(run_dir), resume="allow" if resume else None)

    def log(self, record: dict) -> None:
        split = record.get("split", "train")
        self.run.log({f"{split}/{k}": v for k, v in scalars(record).items()}, step=int(record["step"]))

    def image(self, tag: str, step: int, rgb: np.ndarray) -> None:
        self.run.log({tag: self.wandb.Image(rgb)}, step=step)

    def close(self) -> None:
        self.run.finish()


def _wandb_id(run_dir: Path) -> str:
    """One W&B run per run directory, kept across --resume (stored beside metrics.jsonl)."""
    import uuid

    path = run_dir / "wandb_id.txt"
    if not path.is_file():
        path.write_text(uuid.uuid4().hex[:12])
    return path.read_text().strip()


def tensorboard_available() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_logger(name: str) -> list[str]:
    """`train.logger` -> the destinations besides metrics.jsonl ("auto": TensorBoard when installed).
    Raises the install hint, before any step, for one that is asked for and missing."""
    if name == "auto":
        return ["tensorboard"] if tensorboard_available() else []
    if name == "none":
        return []
    packages = {"tensorboard": ("tensorboard", "tensorboard"), "wandb": ("wandb", "wandb")}
    import importlib.util

    package, extra = packages[name]
    if importlib.util.find_spec(package) is None:
        raise missing_extra(package, extra)
    return [name]


class Loggers(RunLogger):
    """Every destination at once (only on the main process of a distributed run)."""

    def __init__(self, loggers: list[RunLogger]) -> None:
        self.loggers = loggers

    def log(self, record: dict) -> None:
        for lg in self.loggers:
            lg.log(record)

    def image(self, tag: str, step: int, rgb: np.ndarray) -> None:
        for lg in self.loggers:
            lg.image(tag, step, rgb)

    def close(self) -> None:
        for lg in self.loggers:
            lg.close()


def make_loggers(run_dir: Path, names: list[str], config: dict, resume_step: int | None, enabled: bool) -> Loggers:
    """metrics.jsonl plus `names`; `resume_step`: the first step a resumed run logs (later events are dropped)."""
    if not enabled:
        return Loggers([])
    loggers: list[RunLogger] = [JsonlLogger(run_dir / "metrics.jsonl")]
    for name in names:
        if name == "tensorboard":
            loggers.append(TensorBoardLogger(run_dir, purge_step=resume_step))
        elif name == "wandb":
            loggers.append(WandbLogger(run_dir, config, resume=resume_step is not None))
    return Loggers(loggers)
