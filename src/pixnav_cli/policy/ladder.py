"""The learnability ladder: three rungs a PixNav policy must climb, in order (docs/policy.md).

1. frame-0 tracking: at t=0 the current frame *is* the goal frame, so the tracking head only has to give
   back the goal pixel it was handed. A model that misses this cannot carry the goal's position at all.
2. tracking through an episode: the goal's pixel in every later frame where it is visible.
3. expert actions: the expert's action at each step, given the frames (teacher forcing).

Each rung is a metric of `policy_loss`, measured in eval mode on a store, with the threshold the tiny
recipe must reach when fitting a small generated store (`tests/policy/test_ladder.py`). A change that
breaks learning shows up as the first rung that fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pixnav_cli.policy.dataset import EpisodeDataset, SequentialBatches
from pixnav_cli.policy.loading import make_loader
from pixnav_cli.policy.train import evaluate


@dataclass(frozen=True)
class Rung:
    name: str
    metric: str  # key in policy_loss's metrics
    unit: str
    lower_is_better: bool

    def passes(self, value: float, threshold: float) -> bool:
        return value <= threshold if self.lower_is_better else value >= threshold


RUNGS = (
    Rung("frame-0 tracking", "track_px_t0", "px", True),
    Rung("tracking through an episode", "track_px", "px", True),
    Rung("expert actions", "action_acc", "", False),
)


def measure_ladder(model, cfg, store: str | Path, episodes: int | None = None, batch_size: int = 8) -> dict[str, float]:
    """Each rung's metric for `model` on `store` (eval mode, frame-weighted), plus the store's majority-action share."""
    import contextlib

    import numpy as np

    ds = EpisodeDataset(store, cfg.model.max_steps, episodes=episodes)
    loader = make_loader(ds, SequentialBatches(len(ds), batch_size), cfg.train, "cpu", 0)
    m = evaluate(model, loader, cfg.train, cfg.camera.width, cfg.camera.height, "cpu", contextlib.nullcontext)
    counts = np.bincount(ds.action, minlength=6)
    return {r.metric: float(m[r.metric]) for r in RUNGS} | {"majority_action": float(counts.max() / max(1, counts.sum()))}
