"""The PixNav policy network, nanoGPT style.

As in the paper and its public code: a goal encoder (ResNet-18 on the first frame + a goal-pixel mask,
4 channels) and an observation encoder (a second ResNet-18 on each RGB frame); the goal feature is
concatenated to every observation token (goal fusion) and, projected to d_model, is the decoder's single
memory token; a causal transformer decoder with learned positions; three heads on every output token:
action logits, tracking (the goal's pixel in this frame, normalised) and temporal distance (steps to Stop).

Callers pass raw uint8 frames (B, T, H, W, 3) and goal pixels in image convention; normalisation and
resizing to (input_height, input_width) happen here. Decoder blocks are pre-norm with GELU (nanoGPT) rather
than torch's post-norm ReLU layer; parameter counts are the same up to the two extra LayerNorms.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from pixnav_cli.actions import NUM_ACTIONS

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class PixNavConfig:
    resnet_width: int = 64
    d_goal: int = 256
    d_model: int = 768
    n_head: int = 4
    n_layer: int = 4
    d_ffn: int = 2048
    input_width: int = 160
    input_height: int = 120
    dropout: float = 0.1
    max_steps: int = 64
    goal_delta_px: int = 2
    use_tracking: bool = True
    use_distance: bool = True
    use_fusion: bool = True
    goal_coords: bool = False

    @classmethod
    def from_section(cls, section) -> PixNavConfig:
        """Concrete sizes from the `model` config section (preset + overrides)."""
        return cls(
            **section.sizes(),
            dropout=section.dropout,
            max_steps=section.max_steps,
            goal_delta_px=section.goal_delta_px,
            use_tracking=section.use_tracking,
            use_distance=section.use_distance,
            use_fusion=section.use_fusion,
            goal_coords=section.goal_coords,
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def d_obs(self) -> int:
        return self.d_model - self.d_goal if self.use_fusion else self.d_model


# ----------------------------------------------------------------------------------------------------
# ResNet-18 (torchvision layout, configurable stem width and input channels)


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.downsample = None
        if stride != 1 or c_in != c_out:
            self.downsample = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        x = F.relu(self.bn1(self.conv1(x)))
        x = self.bn2(self.conv2(x))
        return F.relu(x + identity)


class ResNet18(nn.Module):
    def __init__(self, in_channels: int, width: int, out_dim: int):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, width, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        widths = [width, 2 * width, 4 * width, 8 * width]
        layers, c_in = [], width
        for i, w in enumerate(widths):
            stride = 1 if i == 0 else 2
            layers.append(nn.Sequential(BasicBlock(c_in, w, stride), BasicBlock(w, w, 1)))
            c_in = w
        self.layers = nn.Sequential(*layers)
        self.fc = nn.Linear(8 * width, out_dim)

    def forward(self, x):  # (N, C, H, W) -> (N, out_dim)
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        x = self.layers(x)
        return self.fc(torch.flatten(F.adaptive_avg_pool2d(x, 1), 1))


# ----------------------------------------------------------------------------------------------------
# Decoder


class CausalSelfAttention(nn.Module):
    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        assert cfg.d_model % cfg.n_head == 0, "d_model must be divisible by n_head"
        self.n_head = cfg.n_head
        self.c_attn = nn.Linear(cfg.d_model, 3 * cfg.d_model)
        self.c_proj = nn.Linear(cfg.d_model, cfg.d_model)
        self.dropout = cfg.dropout
        self.resid_dropout = nn.Dropout(cfg.dropout)

    def forward(self, x, cache: dict | None = None):
        B, T, C = x.shape
        q, k, v = self.c_attn(x).split(C, dim=2)
        q, k, v = (t.view(B, T, self.n_head, C // self.n_head).transpose(1, 2) for t in (q, k, v))  # (B, nh, T, hs)
        causal = True
        if cache is not None:
            if "k" in cache:  # new tokens attend to every cached one: only the new block needs a mask
                k, v = torch.cat([cache["k"], k], dim=2), torch.cat([cache["v"], v], dim=2)
                causal = T > 1
            cache["k"], cache["v"] = k, v
        p = self.dropout if self.training else 0.0
        if causal and k.size(2) != T:  # a block of T>1 new tokens after a cache: explicit offset mask
            t0 = k.size(2) - T
            mask = torch.ones(T, k.size(2), dtype=torch.bool, device=x.device).tril(diagonal=t0)
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=p)
        else:
            y = F.scaled_dot_product_attention(q, k, v, is_causal=causal, dropout_p=p)
        y = y.transpose(1, 2).contiguous().view(B, T, C)
        return self.resid_dropout(self.c_proj(y))


class CrossAttention(nn.Module):
    """Attention from the tokens to the memory (the goal token)."""

    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.n_head = cfg.n_head
        self.q = nn.Linear(cfg.d_model, cfg.d_model)
        self.kv = nn.Linear(cfg.d_model, 2 * cfg.d_model)
        self.c_proj = nn.Linear(cfg.d_model, cfg.d_model)
        self.dropout = cfg.dropout
        self.resid_dropout = nn.Dropout(cfg.dropout)

    def forward(self, x, memory):
        B, T, C = x.shape
        S = memory.size(1)
        q = self.q(x).view(B, T, self.n_head, C // self.n_head).transpose(1, 2)  # (B, nh, T, hs)
        k, v = self.kv(memory).split(C, dim=2)
        k, v = (t.view(B, S, self.n_head, C // self.n_head).transpose(1, 2) for t in (k, v))  # (B, nh, S, hs)
        y = F.scaled_dot_product_attention(q, k, v, dropout_p=self.dropout if self.training else 0.0)
        return self.resid_dropout(self.c_proj(y.transpose(1, 2).contiguous().view(B, T, C)))


class MLP(nn.Module):
    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.c_fc = nn.Linear(cfg.d_model, cfg.d_ffn)
        self.c_proj = nn.Linear(cfg.d_ffn, cfg.d_model)
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(self, x):
        return self.dropout(self.c_proj(F.gelu(self.c_fc(x))))


class Block(nn.Module):
    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.ln_1 = nn.LayerNorm(cfg.d_model)
        self.attn = CausalSelfAttention(cfg)
        self.ln_2 = nn.LayerNorm(cfg.d_model)
        self.cross = CrossAttention(cfg)
        self.ln_3 = nn.LayerNorm(cfg.d_model)
        self.mlp = MLP(cfg)

    def forward(self, x, memory, cache: dict | None = None):
        x = x + self.attn(self.ln_1(x), cache)
        x = x + self.cross(self.ln_2(x), memory)
        return x + self.mlp(self.ln_3(x))


# ----------------------------------------------------------------------------------------------------
# Goal fusion and heads


class GoalFusion(nn.Module):
    """Observation features + goal feature -> decoder tokens (with positions) and the memory token."""

    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.use_fusion = cfg.use_fusion
        self.memory_proj = nn.Linear(cfg.d_goal, cfg.d_model)
        self.wpe = nn.Embedding(cfg.max_steps, cfg.d_model)
        self.drop = nn.Dropout(cfg.dropout)

    def memory(self, goal):  # (B, d_goal) -> (B, 1, d_model)
        return self.memory_proj(goal).unsqueeze(1)

    def forward(self, obs, goal, t0: int = 0):  # (B, T, d_obs), (B, d_goal) -> (B, T, d_model)
        B, T, _ = obs.shape
        if self.use_fusion:
            obs = torch.cat([obs, goal.unsqueeze(1).expand(B, T, goal.size(-1))], dim=-1)
        pos = torch.arange(t0, t0 + T, device=obs.device)
        return self.drop(obs + self.wpe(pos))


class TrackingHead(nn.Module):
    """The goal's pixel in the current frame, as (x, y) / (W - 1, H - 1)."""

    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.proj = nn.Linear(cfg.d_model, 2)

    def forward(self, h):
        return self.proj(h)  # (B, T, 2)


class TemporalDistanceHead(nn.Module):
    """Steps remaining to Stop. The linear layer predicts steps / max_steps, so its bias starts in range."""

    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.proj = nn.Linear(cfg.d_model, 1)
        self.scale = float(cfg.max_steps)

    def forward(self, h):
        return self.proj(h).squeeze(-1) * self.scale  # (B, T)


# ----------------------------------------------------------------------------------------------------
# Pixels and frames


def goal_mask(goal_pixel, height: int, width: int, delta: int):
    """(B, 2) pixels (x, y) -> (B, 1, H, W) float mask, 1 within +-delta px of the rounded goal pixel."""
    g = torch.round(goal_pixel.float())
    xs = torch.arange(width, device=g.device, dtype=torch.float32)
    ys = torch.arange(height, device=g.device, dtype=torch.float32)
    in_x = (xs[None, :] - g[:, 0:1]).abs() <= delta  # (B, W)
    in_y = (ys[None, :] - g[:, 1:2]).abs() <= delta  # (B, H)
    return (in_y[:, :, None] & in_x[:, None, :]).float().unsqueeze(1)


def normalise_pixel(xy, width: int, height: int):
    """Pixels (x, y) in image convention -> [0, 1] coordinates (works on tensors and arrays)."""
    return xy / xy.new_tensor([width - 1, height - 1]) if torch.is_tensor(xy) else xy / [width - 1, height - 1]


def denormalise_pixel(uv, width: int, height: int):
    return uv * uv.new_tensor([width - 1, height - 1]) if torch.is_tensor(uv) else uv * [width - 1, height - 1]


# ----------------------------------------------------------------------------------------------------


class PixNavPolicy(nn.Module):
    def __init__(self, cfg: PixNavConfig):
        super().__init__()
        self.cfg = cfg
        self.goal_encoder = ResNet18(6 if cfg.goal_coords else 4, cfg.resnet_width, cfg.d_goal)
        self.obs_encoder = ResNet18(3, cfg.resnet_width, cfg.d_obs)
        self.fusion = GoalFusion(cfg)
        self.blocks = nn.ModuleList([Block(cfg) for _ in range(cfg.n_layer)])
        self.ln_f = nn.LayerNorm(cfg.d_model)
        self.action_head = nn.Linear(cfg.d_model, NUM_ACTIONS)
        self.tracking_head = TrackingHead(cfg) if cfg.use_tracking else None
        self.distance_head = TemporalDistanceHead(cfg) if cfg.use_distance else None
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.apply(self._init_weights)
        for name, p in self.named_parameters():  # nanoGPT: scaled init of residual projections
            if name.endswith("c_proj.weight") and name.startswith("blocks"):
                nn.init.normal_(p, 0.0, 0.02 / math.sqrt(3 * cfg.n_layer))

    @staticmethod
    def _init_weights(m):
        if isinstance(m, nn.Linear):
            nn.init.normal_(m.weight, 0.0, 0.02)
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.Embedding):
            nn.init.normal_(m.weight, 0.0, 0.02)
        elif isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def num_params(self) -> int:
        """All parameters (both encoders, fusion, positions, decoder, heads); buffers are not counted."""
        return sum(p.numel() for p in self.parameters())

    # -- pieces the runner reuses -----------------------------------------------------------------
    def _resize(self, x):  # (N, C, H, W) -> (N, C, input_height, input_width)
        size = (self.cfg.input_height, self.cfg.input_width)
        if tuple(x.shape[-2:]) == size:
            return x
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)

    def _pixels(self, rgb):  # (N, H, W, 3) uint8 -> (N, 3, h, w) normalised float, resized as uint8 (fast path)
        x = self._resize(rgb.permute(0, 3, 1, 2)).float()
        x = (x / 255.0 - self.mean) / self.std
        return x.contiguous(memory_format=torch.channels_last) if x.is_cuda else x.contiguous()

    def encode_goal(self, goal_rgb, goal_pixel):  # (B, H, W, 3) u8, (B, 2) px -> (B, d_goal)
        _, H, W, _ = goal_rgb.shape
        mask = self._resize(goal_mask(goal_pixel, H, W, self.cfg.goal_delta_px)).to(self.mean.dtype)
        planes = [self._pixels(goal_rgb), mask]
        if self.cfg.goal_coords:  # CoordConv: x, y in [-1, 1], so the goal's position survives global pooling
            n, _, h, w = mask.shape
            ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
            planes.append(torch.stack([xs, ys]).to(mask)[None].expand(n, 2, h, w))
        return self.goal_encoder(torch.cat(planes, dim=1))

    def encode_frames(self, rgb):  # (N, H, W, 3) u8 -> (N, d_obs)
        return self.obs_encoder(self._pixels(rgb))

    def decode(self, tokens, memory, caches: list[dict] | None = None):  # (B, T, C) -> (B, T, C)
        x = tokens
        for i, block in enumerate(self.blocks):
            x = block(x, memory, None if caches is None else caches[i])
        return self.ln_f(x)

    def heads(self, h) -> dict:
        out = {"action_logits": self.action_head(h)}  # (B, T, 6)
        if self.tracking_head is not None:
            out["track"] = self.tracking_head(h)  # (B, T, 2) normalised
        if self.distance_head is not None:
            out["distance"] = self.distance_head(h)  # (B, T) steps
        return out

    # -- the full-sequence forward ----------------------------------------------------------------
    def forward(self, goal_rgb, goal_pixel, rgb, valid=None) -> dict:
        """goal_rgb (B,H,W,3) u8, goal_pixel (B,2), rgb (B,T,H,W,3) u8, valid (B,T) bool (right padding)."""
        B, T = rgb.shape[:2]
        assert T <= self.cfg.max_steps, f"sequence of {T} steps is longer than model.max_steps={self.cfg.max_steps}"
        goal = self.encode_goal(goal_rgb, goal_pixel)  # (B, d_goal)
        flat = rgb.reshape(B * T, *rgb.shape[2:])
        if valid is None:
            obs = self.encode_frames(flat)
        else:  # encode only real frames, so padding never enters BatchNorm statistics
            keep = valid.reshape(-1)
            enc = self.encode_frames(flat[keep])
            obs = enc.new_zeros(B * T, enc.size(-1)).index_copy(0, keep.nonzero().squeeze(1), enc)
        tokens = self.fusion(obs.view(B, T, -1), goal)  # (B, T, d_model)
        return self.heads(self.decode(tokens, self.fusion.memory(goal)))
