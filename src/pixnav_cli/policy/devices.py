"""Where training runs: the device (`train.device`), torchrun's process group, mixed precision."""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

from pixnav_cli.errors import ConfigError


def pick_device(name: str) -> str:
    """`train.device` (auto | cpu | cuda) -> the device to use; cuda without a GPU is refused."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device=cuda but torch sees no GPU: pass --device cpu or --device auto")
    return name


@dataclass
class Dist:
    """This process's place in a torchrun job (rank 0 of 1 without torchrun)."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed(device: str) -> Dist:
    """torchrun sets WORLD_SIZE/RANK/LOCAL_RANK; without them this is a single process."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return Dist()
    import torch
    import torch.distributed as dist

    d = Dist(int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"]), int(os.environ.get("LOCAL_RANK", "0")))
    if device == "cuda":
        torch.cuda.set_device(d.local_rank)
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device == "cuda" else "gloo")
    return d


def autocast_factory(device: str, amp: bool):
    """A context factory for the forward pass: bf16 autocast on a GPU that has it and `train.amp`, else none."""
    import torch

    if device == "cuda" and amp and torch.cuda.is_bf16_supported():
        return lambda: torch.autocast("cuda", dtype=torch.bfloat16)
    return contextlib.nullcontext
