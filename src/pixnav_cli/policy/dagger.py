"""The learner of `pixnav gen --relabel-with CKPT` (DAgger, `data/relabel.py`): a trained checkpoint drives
while the expert labels every state it visits. Generation lives below the policy layer, so it gets the
learner through this source instead of importing policy/."""

from __future__ import annotations

from pixnav_cli.data.relabel import LearnerSource
from pixnav_cli.policy.checkpoint import checkpoint_hash, resolve_checkpoint
from pixnav_cli.policy.runner import PolicyRunner


def load_learner(checkpoint: str) -> PolicyRunner:
    """The checkpoint as a runner, with one torch thread (generation workers are processes, one per core)."""
    import torch

    torch.set_num_threads(1)
    return PolicyRunner.load(resolve_checkpoint(checkpoint))


def describe_learner(checkpoint: str) -> dict:
    """What a DAgger store records about its learner; a missing checkpoint raises CheckpointError."""
    return {"sha256": checkpoint_hash(resolve_checkpoint(checkpoint))}


#: the learner source for a checkpoint name or path (`gen.relabel_with`)
CHECKPOINT_LEARNER = LearnerSource(load=load_learner, describe=describe_learner)
