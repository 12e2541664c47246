"""Every policy `pixnav eval`, object navigation and `pixnav drive` can run, by name.

    expert | random | heuristic | heuristic-depth | heuristic-map    the baselines (`policy.baselines`), registered by name
    anything else                  a checkpoint (`policy.runner.CheckpointPolicy`): a .safetensors file, a
                                   stem, a run directory, or a shipped name such as `pretrained`
"""

from __future__ import annotations

from pathlib import Path

from pixnav_cli.config import PixnavConfig
from pixnav_cli.errors import CheckpointError, unknown_name
from pixnav_cli.policy.baselines import (
    ExpertPolicy,
    HeuristicDepthPolicy,
    HeuristicMapPolicy,
    HeuristicPolicy,
    RandomPolicy,
)
from pixnav_cli.policy.checkpoint import PRETRAINED, resolve_checkpoint
from pixnav_cli.policy.interface import EpisodeRules, PixelGoalPolicy
from pixnav_cli.policy.runner import CheckpointPolicy

#: the baselines by name (each class carries its own `name`); `register_policy` adds more
_REGISTRY: dict[str, type] = {cls.name: cls for cls in (ExpertPolicy, RandomPolicy, HeuristicPolicy, HeuristicDepthPolicy,
                                                  HeuristicMapPolicy)}


def register_policy(name: str):
    """Class decorator: `make_policy(name, cfg, rules)` builds `cls(cfg, rules)`."""

    def deco(cls: type) -> type:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def baseline_names() -> list[str]:
    return sorted(_REGISTRY)


def check_policy_name(name: str) -> None:
    """Raise the one-line CheckpointError now if `name` is neither a baseline nor a resolvable checkpoint,
    so a command refuses before it builds houses or starts workers."""
    if name in _REGISTRY:
        return
    path = Path(name)
    if not path.exists() and not path.suffix and len(path.parts) == 1 and name not in PRETRAINED:  # a bare name
        raise CheckpointError(unknown_name("policy", name, sorted(_REGISTRY) + sorted(PRETRAINED),
                                           also=", or a checkpoint (a .safetensors file or a `pixnav train --out` folder)"))
    resolve_checkpoint(name)


def make_policy(name: str, cfg: PixnavConfig, rules: EpisodeRules | None = None, *, device: str = "cpu") -> PixelGoalPolicy:
    """A baseline by name, else a checkpoint resolved by `policy.checkpoint.resolve_checkpoint`. `rules` are
    the episode loop's (an evaluation's protocol); None on a robot."""
    if name in _REGISTRY:
        return _REGISTRY[name](cfg, rules)
    return CheckpointPolicy(name, cfg, rules, device=device)
