"""Augmentation of training batches (neither is in the paper).

Photometric (`train.augment`): each episode gets one brightness, contrast and per-channel colour gain,
applied to its goal frame and to every observation alike (one camera, one lighting per episode); geometry
is not changed.

Random shift (`train.random_shift`, DrQ / RAD: Kostrikov et al. arXiv 2004.13649, Laskin et al. arXiv
2004.14990): every frame is moved by a few whole pixels (edges replicated), the goal frame with its goal
pixel and each observation with its tracking label, so the labels stay exact for the shifted pixels. No
flips: a flip would need Left and Right swapped.

Position offsets (`train.position_offsets`, issue #29's step-index check): each episode's learned positions
start at a random step in [0, max_steps - its length] instead of 0, so the position cannot tell how far
an episode has come and Stop cannot be keyed to the step number. At inference positions start at 0, one
of the offsets seen in training.

Every draw is a pure function of (seed, step): a resumed run sees the same batches as an uninterrupted one.
"""

from __future__ import annotations


def augment_batch(batch: dict, seed: int, step: int, strength: float) -> dict:
    """Return `batch` with `rgb` (B,T,h,w,3) and `goal_rgb` (B,H,W,3) uint8 jittered by `strength` (0 = off).

    Per episode: contrast around the goal frame's mean, then brightness and a colour gain, folded into
    one scale and offset per channel, so each frame tensor is touched once (about 30 ms for a batch of
    32 tiny-preset episodes on one core)."""
    import torch

    if strength <= 0:
        return batch
    g = torch.Generator().manual_seed(seed * 1_000_003 + step)
    B = batch["rgb"].shape[0]
    brightness = 1 + strength * (2 * torch.rand(B, 1, generator=g) - 1)  # (B, 1)
    contrast = 1 + strength * (2 * torch.rand(B, 1, generator=g) - 1)
    gain = 1 + 0.3 * strength * (2 * torch.rand(B, 3, generator=g) - 1)  # (B, 3)
    mean = batch["goal_rgb"].float().mean(dim=(1, 2, 3))[:, None]  # (B, 1)
    scale = contrast * brightness * gain  # (B, 3): ((x - m) * contrast + m) * brightness * gain
    offset = mean * (1 - contrast) * brightness * gain + 0.5  # + 0.5: the uint8 cast truncates
    out = dict(batch)
    for key in ("rgb", "goal_rgb"):
        x = batch[key]
        view = (B,) + (1,) * (x.dim() - 2) + (3,)
        y = torch.addcmul(offset.view(view), x.float(), scale.view(view))
        out[key] = y.clamp_(0, 255).to(torch.uint8)
    return out


def shift_batch(batch: dict, seed: int, step: int, fraction: float) -> dict:
    """Return `batch` with every frame shifted by up to +-`fraction` of its size (0 = off): `goal_rgb`
    (B,H,W,3) with `goal_pixel` (B,2) pixels, and `rgb` (B,T,h,w,3) with `track` (B,T,2) normalised by (w-1, h-1)."""
    import torch
    import torch.nn.functional as F

    if fraction <= 0:
        return batch
    g = torch.Generator().manual_seed(seed * 1_000_033 + step + 7)
    out = dict(batch)

    def shifted(x, n):  # (N, H, W, 3) u8 -> the same frames shifted, and the (N, 2) shifts (dx, dy) in pixels
        H, W = x.shape[1:3]
        px, py = max(1, round(fraction * W)), max(1, round(fraction * H))
        d = torch.stack([torch.randint(-px, px + 1, (n,), generator=g), torch.randint(-py, py + 1, (n,), generator=g)], 1)
        padded = F.pad(x.permute(0, 3, 1, 2).float(), (px, px, py, py), mode="replicate")  # (N, 3, H+2py, W+2px)
        crops = [padded[i, :, py - dy : py - dy + H, px - dx : px - dx + W] for i, (dx, dy) in enumerate(d.tolist())]
        return torch.stack(crops).permute(0, 2, 3, 1).to(torch.uint8), d

    out["goal_rgb"], d = shifted(batch["goal_rgb"], batch["goal_rgb"].shape[0])
    out["goal_pixel"] = batch["goal_pixel"] + d.to(batch["goal_pixel"].dtype)
    B, T, h, w = batch["rgb"].shape[:4]
    frames, d = shifted(batch["rgb"].reshape(B * T, h, w, 3), B * T)
    out["rgb"] = frames.view(B, T, h, w, 3)
    out["track"] = batch["track"] + (d.view(B, T, 2).float() / d.new_tensor([w - 1, h - 1]).float())
    return out


def offset_positions(batch: dict, seed: int, step: int, max_steps: int) -> dict:
    """Return `batch` with `t0` (B,) i64: each episode's first position, uniform in [0, max_steps - length]."""
    import torch

    g = torch.Generator().manual_seed(seed * 1_000_037 + step + 11)
    room = max_steps - batch["valid"].sum(1)  # (B,) >= 0: episodes are cut to max_steps
    out = dict(batch)
    out["t0"] = (torch.rand(room.shape, generator=g) * (room + 1).float()).long().clamp_(max=room)
    return out
