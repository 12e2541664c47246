"""Photometric augmentation of training batches (not in the paper).

Each episode gets one brightness, contrast and per-channel colour gain, applied to its goal frame and to
every observation alike (one camera, one lighting per episode). Geometry is never changed, so the goal
pixel and the tracking labels stay exact. The draw is a pure function of (seed, step): a resumed run sees
the same augmented batches as an uninterrupted one.
"""

from __future__ import annotations


def augment_batch(batch: dict, seed: int, step: int, strength: float) -> dict:
    """Return `batch` with `rgb` (B,T,h,w,3) and `goal_rgb` (B,H,W,3) uint8 jittered by `strength` (0 = off)."""
    import torch

    if strength <= 0:
        return batch
    g = torch.Generator().manual_seed(seed * 1_000_003 + step)
    B = batch["rgb"].shape[0]
    brightness = 1 + strength * (2 * torch.rand(B, generator=g) - 1)  # (B,)
    contrast = 1 + strength * (2 * torch.rand(B, generator=g) - 1)
    gain = 1 + 0.3 * strength * (2 * torch.rand(B, 3, generator=g) - 1)  # (B, 3)
    out = dict(batch)
    for key in ("rgb", "goal_rgb"):
        x = batch[key].float()
        shape = (B,) + (1,) * (x.dim() - 2)  # broadcast over (T,) h, w
        mean = x.mean(dim=tuple(range(1, x.dim())), keepdim=True)
        x = (x - mean) * contrast.view(*shape, 1) + mean
        x = x * (brightness.view(*shape, 1) * gain.view(B, *(1,) * (x.dim() - 2), 3))
        out[key] = x.clamp_(0, 255).round_().to(torch.uint8)
    return out
