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

from pixnav_cli import odometry
from pixnav_cli.actions import NUM_ACTIONS, START_ACTION

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
#: log-metres of a depth plane (model.depth_input) are normalised by these (our frames: median depth about 1.4 m)
DEPTH_LOG_MEAN, DEPTH_LOG_STD = 0.4, 0.8
#: metres a depth plane is clipped to before the log (nearer than the near plane, or nothing hit)
DEPTH_MIN_M, DEPTH_MAX_M = 0.1, 20.0


#: fields of PixNavSizes taken from the `model` section as they are (the sizes come from its preset)
_SECTION_FIELDS = ("dropout", "max_steps", "goal_delta_px", "use_tracking", "use_distance", "use_fusion", "goal_coords",
                   "goal_mask", "goal_sigma_px", "early_fusion", "keypoints", "prev_action", "dead_reckoning",
                   "metric_heads", "action_between_frames", "depth_head", "depth_input")


@dataclass
class PixNavSizes:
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
    goal_mask: str = "box"
    goal_sigma_px: float = 4.0
    early_fusion: bool = False
    keypoints: int = 0
    prev_action: bool = False
    dead_reckoning: bool = False
    metric_heads: bool = False
    action_between_frames: bool = False
    depth_head: bool = False
    depth_input: bool = False

    @classmethod
    def from_section(cls, section) -> PixNavSizes:
        """Concrete sizes from the `model` config section (preset + overrides)."""
        return cls(**section.sizes(), **{name: getattr(section, name) for name in _SECTION_FIELDS})

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def d_obs(self) -> int:
        return self.d_model - self.d_goal if self.use_fusion else self.d_model

    @property
    def goal_channels(self) -> int:
        """Planes the goal encoder sees: goal RGB, goal mask, (goal_coords) x/y coordinates, (depth_input) depth."""
        return (6 if self.goal_coords else 4) + self.depth_input

    @property
    def obs_channels(self) -> int:
        """Planes the observation encoder sees: RGB, (early_fusion) goal RGB and mask, (depth_input) depth."""
        return (7 if self.early_fusion else 3) + self.depth_input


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


class SpatialSoftmax(nn.Module):
    """K keypoints from a feature map: a 1x1 conv to K maps, a softmax over positions, and each map's
    expected (x, y) in [-1, 1] (Levine et al. 2016). Position leaves the map as numbers, not as pooled channels."""

    def __init__(self, c_in: int, k: int):
        super().__init__()
        self.conv = nn.Conv2d(c_in, k, 1)

    def forward(self, x):  # (N, C, h, w) -> (N, 2K)
        n, _, h, w = x.shape
        attn = self.conv(x).flatten(2).softmax(-1)  # (N, K, h*w)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=x.device), torch.linspace(-1, 1, w, device=x.device), indexing="ij")
        grid = torch.stack([xs.flatten(), ys.flatten()], dim=-1).to(attn.dtype)  # (h*w, 2)
        return (attn @ grid).flatten(1)  # (N, K*2)


class ResNet18(nn.Module):
    def __init__(self, in_channels: int, width: int, out_dim: int, keypoints: int = 0):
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
        # keypoints read the stride-8 map (layer 2): at small inputs the last map is only 2x2
        self.keypoints = SpatialSoftmax(2 * width, keypoints) if keypoints else None
        self.fc = nn.Linear(8 * width + 2 * keypoints, out_dim)

    def forward(self, x):  # (N, C, H, W) -> (N, out_dim)
        return self.features(x)[0]

    def features(self, x):  # (N, C, H, W) -> (N, out_dim), and the stride-8 map (N, 2*width, H/8, W/8)
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        fmap = self.layers[1](self.layers[0](x))  # (N, 2*width, H/8, W/8)
        kp = self.keypoints(fmap) if self.keypoints is not None else None
        x = torch.flatten(F.adaptive_avg_pool2d(self.layers[3](self.layers[2](fmap)), 1), 1)  # (N, 8*width)
        return self.fc(x if kp is None else torch.cat([x, kp], dim=1)), fmap


# ----------------------------------------------------------------------------------------------------
# Decoder


class CausalSelfAttention(nn.Module):
    def __init__(self, cfg: PixNavSizes):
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

    def __init__(self, cfg: PixNavSizes):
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
    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.c_fc = nn.Linear(cfg.d_model, cfg.d_ffn)
        self.c_proj = nn.Linear(cfg.d_ffn, cfg.d_model)
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(self, x):
        return self.dropout(self.c_proj(F.gelu(self.c_fc(x))))


class Block(nn.Module):
    def __init__(self, cfg: PixNavSizes):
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


def previous_actions(action):  # (B, T) action ids -> (B, T): START_ACTION, then the action of the step before
    return torch.cat([torch.full_like(action[:, :1], START_ACTION), action[:, :-1]], dim=1)


class GoalFusion(nn.Module):
    """Observation features + goal feature -> decoder tokens (with positions) and the memory token.
    With `prev_action` (not in the paper) each token also gets an embedding of the previous action, and with
    `dead_reckoning` (not in the paper) a projection of the dead-reckoned goal vector (pixnav_cli.odometry)."""

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.use_fusion = cfg.use_fusion
        self.memory_proj = nn.Linear(cfg.d_goal, cfg.d_model)
        self.wpe = nn.Embedding(cfg.max_steps, cfg.d_model)
        self.wae = nn.Embedding(NUM_ACTIONS + 1, cfg.d_model) if cfg.prev_action else None
        self.wodo = nn.Linear(odometry.FEATURES, cfg.d_model) if cfg.dead_reckoning else None
        self.drop = nn.Dropout(cfg.dropout)

    def memory(self, goal):  # (B, d_goal) -> (B, 1, d_model)
        return self.memory_proj(goal).unsqueeze(1)

    def forward(self, obs, goal, t0=0, prev=None, odo=None):  # (B,T,d_obs), (B,d_goal), int or (B,), (B,T), (B,T,F) -> (B,T,d_model)
        B, T, _ = obs.shape
        if self.use_fusion:
            obs = torch.cat([obs, goal.unsqueeze(1).expand(B, T, goal.size(-1))], dim=-1)
        if isinstance(t0, torch.Tensor):  # a first position per episode (train.position_offsets)
            # (B, T); an episode shorter than T is right-padded, and its padding may run past the last position
            pos = (t0.view(B, 1) + torch.arange(T, device=obs.device)).clamp_(max=self.wpe.num_embeddings - 1)
        else:
            pos = torch.arange(t0, t0 + T, device=obs.device)
        x = obs + self.wpe(pos)
        if self.wae is not None:
            assert prev is not None, "model.prev_action needs the previous actions (see previous_actions)"
            x = x + self.wae(prev)
        if self.wodo is not None:
            assert odo is not None, "model.dead_reckoning needs the odometry features (see pixnav_cli.odometry)"
            x = x + self.wodo(odo)
        return self.drop(x)


class TrackingHead(nn.Module):
    """The goal's pixel in the current frame, as (x, y) / (W - 1, H - 1)."""

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.proj = nn.Linear(cfg.d_model, 2)

    def forward(self, h):
        return self.proj(h)  # (B, T, 2)


class TemporalDistanceHead(nn.Module):
    """Steps remaining to Stop. The linear layer predicts steps / max_steps, so its bias starts in range."""

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.proj = nn.Linear(cfg.d_model, 1)
        self.scale = float(cfg.max_steps)

    def forward(self, h):
        return self.proj(h).squeeze(-1) * self.scale  # (B, T)


class MetricHead(nn.Module):
    """Not in the paper (Marza et al., arXiv 2107.06011): the goal's floor-plane range in metres and its
    bearing in the robot frame as (sin, cos), from simulator truth. The range is predicted / RANGE_SCALE_M."""

    RANGE_SCALE_M = 5.0

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.proj = nn.Linear(cfg.d_model, 3)

    def forward(self, h):  # (B, T, C) -> (B, T) metres, (B, T, 2) sin and cos of the bearing
        y = self.proj(h)
        return y[..., 0] * self.RANGE_SCALE_M, y[..., 1:]


class ActionBetweenFramesHead(nn.Module):
    """Not in the paper (Ye et al., arXiv 2007.04561, "action between frames"): from the observation features
    of frames t and t+1, the action executed between them, with a MoveAhead that bumped as its own class
    (`between_labels`). A dense auxiliary task for the observation encoder; inference never runs it."""

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.fc = nn.Linear(2 * cfg.d_obs, cfg.d_obs)
        self.proj = nn.Linear(cfg.d_obs, NUM_ACTIONS)

    def forward(self, obs):  # (B, T, d_obs) -> (B, T-1, NUM_ACTIONS) logits
        return self.proj(F.gelu(self.fc(torch.cat([obs[:, :-1], obs[:, 1:]], dim=-1))))


class DepthHead(nn.Module):
    """Not in the paper (Mirowski et al., arXiv 1611.03673, depth as an auxiliary task): each frame's log depth
    (metres) on the observation encoder's stride-8 grid, from that map. Labels are rendered at the stored poses
    (`policy.depth`); a dense auxiliary task for the encoder, so it learns what lies between the robot and the
    goal. Inference never runs it: the policy's input stays RGB."""

    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        c = 2 * cfg.resnet_width
        self.conv1 = nn.Conv2d(c, c, 3, 1, 1)
        self.conv2 = nn.Conv2d(c, 1, 1)

    def forward(self, fmap):  # (N, 2*width, h, w) -> (N, h, w) log-metres
        return self.conv2(F.relu(self.conv1(fmap))).squeeze(1)


def between_labels(prev_action, collided):
    """(B, T) previous actions (`previous_actions`) and (B, T) whether the action before each step bumped ->
    (B, T-1) the class of the action between frames t and t+1: the action id, with a MoveAhead that bumped
    as 0 (Stop's id: Stop never comes between two frames); -1 where nothing was executed (START_ACTION)."""
    nxt, bumped = prev_action[:, 1:], collided[:, 1:]
    labels = torch.where((nxt == 1) & bumped, torch.zeros_like(nxt), nxt)
    return torch.where((nxt >= 1) & (nxt < NUM_ACTIONS), labels, torch.full_like(nxt, -1))


# ----------------------------------------------------------------------------------------------------
# Pixels and frames


def goal_heatmap(goal_pixel, src_hw: tuple[int, int], out_hw: tuple[int, int], sigma_px: float):
    """(B, 2) pixels (x, y) of a src_hw image -> (B, 1, *out_hw) Gaussian heatmap drawn at the output size.

    The pixel is mapped with the same half-pixel convention bilinear resizing uses; sigma_px is in source
    pixels. Drawn at the output size, the peak survives any downscaling (a 5x5 box at 160x120 is a faint
    2x2 smudge at 64x48)."""
    (H, W), (h, w) = src_hw, out_hw
    sx, sy = w / W, h / H
    g = goal_pixel.float()
    gx, gy = (g[:, 0:1] + 0.5) * sx - 0.5, (g[:, 1:2] + 0.5) * sy - 0.5  # (B, 1) in output pixels
    xs = torch.arange(w, device=g.device, dtype=torch.float32)
    ys = torch.arange(h, device=g.device, dtype=torch.float32)
    ex = torch.exp(-((xs[None, :] - gx) ** 2) / (2 * (sigma_px * sx) ** 2))  # (B, w)
    ey = torch.exp(-((ys[None, :] - gy) ** 2) / (2 * (sigma_px * sy) ** 2))  # (B, h)
    return (ey[:, :, None] * ex[:, None, :]).unsqueeze(1)


def goal_mask(goal_pixel, height: int, width: int, delta: int):
    """(B, 2) pixels (x, y) -> (B, 1, H, W) float mask, 1 within +-delta px of the rounded goal pixel."""
    g = torch.round(goal_pixel.float())
    xs = torch.arange(width, device=g.device, dtype=torch.float32)
    ys = torch.arange(height, device=g.device, dtype=torch.float32)
    in_x = (xs[None, :] - g[:, 0:1]).abs() <= delta  # (B, W)
    in_y = (ys[None, :] - g[:, 1:2]).abs() <= delta  # (B, H)
    return (in_y[:, :, None] & in_x[:, None, :]).float().unsqueeze(1)


def resize_planes(x, size: tuple[int, int]):
    """(N, C, H, W) -> (N, C, *size): antialiased bilinear, the one resize the model and the frame cache share."""
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)


def resize_frames(rgb, size: tuple[int, int]):
    """(N, H, W, 3) uint8 -> (N, *size, 3) uint8, exactly as the model resizes frames before encoding them."""
    return resize_planes(rgb.permute(0, 3, 1, 2), size).permute(0, 2, 3, 1).contiguous()


def normalise_pixel(xy, width: int, height: int):
    """Pixels (x, y) in image convention -> [0, 1] coordinates (works on tensors and arrays)."""
    return xy / xy.new_tensor([width - 1, height - 1]) if torch.is_tensor(xy) else xy / [width - 1, height - 1]


def denormalise_pixel(uv, width: int, height: int):
    return uv * uv.new_tensor([width - 1, height - 1]) if torch.is_tensor(uv) else uv * [width - 1, height - 1]


# ----------------------------------------------------------------------------------------------------


class PixNavPolicy(nn.Module):
    def __init__(self, cfg: PixNavSizes):
        super().__init__()
        self.cfg = cfg
        self.goal_encoder = ResNet18(cfg.goal_channels, cfg.resnet_width, cfg.d_goal)
        # early fusion (not in the paper): each observation is stacked with the goal frame and its mask
        self.obs_encoder = ResNet18(cfg.obs_channels, cfg.resnet_width, cfg.d_obs, cfg.keypoints)
        self.fusion = GoalFusion(cfg)
        self.blocks = nn.ModuleList([Block(cfg) for _ in range(cfg.n_layer)])
        self.ln_f = nn.LayerNorm(cfg.d_model)
        self.action_head = nn.Linear(cfg.d_model, NUM_ACTIONS)
        self.tracking_head = TrackingHead(cfg) if cfg.use_tracking else None
        self.distance_head = TemporalDistanceHead(cfg) if cfg.use_distance else None
        self.metric_head = MetricHead(cfg) if cfg.metric_heads else None
        self.between_head = ActionBetweenFramesHead(cfg) if cfg.action_between_frames else None
        self.depth_head = DepthHead(cfg) if cfg.depth_head else None
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.apply(self._init_weights)
        for name, p in self.named_parameters():  # nanoGPT: scaled init of residual projections
            if name.endswith("c_proj.weight") and name.startswith("blocks"):
                nn.init.normal_(p, 0.0, 0.02 / math.sqrt(3 * cfg.n_layer))
        if self.fusion.wodo is not None:  # starts silent: a model fine-tuned from one without it starts where that one was
            nn.init.zeros_(self.fusion.wodo.weight)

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
        return resize_planes(x, (self.cfg.input_height, self.cfg.input_width))

    def _pixels(self, rgb):  # (N, H, W, 3) uint8 -> (N, 3, h, w) normalised float, resized as uint8 (fast path)
        x = self._resize(rgb.permute(0, 3, 1, 2)).float()
        x = (x / 255.0 - self.mean) / self.std
        return x.contiguous(memory_format=torch.channels_last) if x.is_cuda else x.contiguous()

    def depth_plane(self, depth_m):  # (N, H, W) metres -> (N, 1, h, w) normalised log depth (model.depth_input)
        x = torch.log(depth_m.float().clamp(DEPTH_MIN_M, DEPTH_MAX_M)).unsqueeze(1)
        return ((self._resize(x) - DEPTH_LOG_MEAN) / DEPTH_LOG_STD).to(self.mean.dtype)

    def goal_planes(self, goal_rgb, goal_pixel, goal_depth=None):  # (B, H, W, 3) u8, (B, 2) px -> (B, goal_channels, h, w)
        """goal_depth (B, H, W) metres: the goal frame's depth, needed with model.depth_input."""
        _, H, W, _ = goal_rgb.shape
        size = (self.cfg.input_height, self.cfg.input_width)
        if self.cfg.goal_mask == "gaussian":
            mask = goal_heatmap(goal_pixel, (H, W), size, self.cfg.goal_sigma_px).to(self.mean.dtype)
        else:  # the paper's box, drawn at the camera resolution, then resized with the frame
            mask = self._resize(goal_mask(goal_pixel, H, W, self.cfg.goal_delta_px)).to(self.mean.dtype)
        planes = [self._pixels(goal_rgb), mask]
        if self.cfg.goal_coords:  # CoordConv: x, y in [-1, 1], so the goal's position survives global pooling
            n, _, h, w = mask.shape
            ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
            planes.append(torch.stack([xs, ys]).to(mask)[None].expand(n, 2, h, w))
        if self.cfg.depth_input:  # not in the paper: the goal frame's depth, the last plane
            assert goal_depth is not None, "model.depth_input needs the goal frame's depth"
            planes.append(self.depth_plane(goal_depth))
        return torch.cat(planes, dim=1)

    def encode_goal(self, planes):  # (B, goal_channels, h, w) -> (B, d_goal)
        return self.goal_encoder(planes)

    def encode_frames(self, rgb, planes=None, index=None, with_map=False, depth=None):  # (N, H, W, 3) u8 -> (N, d_obs)
        """`planes` (B, goal_channels, h, w) and `index` (N,) episode of each frame: needed with early fusion;
        `depth` (N, H, W) metres: needed with model.depth_input. with_map: also return the encoder's stride-8 map
        (N, 2*width, h/8, w/8)."""
        x = self._pixels(rgb)  # (N, 3, h, w)
        if self.cfg.early_fusion:
            goal = planes[:, :4] if index is None else planes[index, :4]  # goal RGB + mask, (N, 4, h, w)
            x = torch.cat([x, goal.expand(x.size(0), -1, -1, -1)], dim=1)  # (N, 7, h, w)
        if self.cfg.depth_input:  # not in the paper: the frame's depth, the last plane
            assert depth is not None, "model.depth_input needs each frame's depth"
            x = torch.cat([x, self.depth_plane(depth)], dim=1)  # (N, obs_channels, h, w)
        obs, fmap = self.obs_encoder.features(x)
        return (obs, fmap) if with_map else obs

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
        if self.metric_head is not None:
            out["goal_range"], out["goal_bearing"] = self.metric_head(h)  # (B, T) metres, (B, T, 2) sin, cos
        return out

    # -- the full-sequence forward ----------------------------------------------------------------
    def forward(self, goal_rgb, goal_pixel, rgb, valid=None, prev_action=None, odometry=None, t0=None, depth_m=None) -> dict:
        """goal_rgb (B,H,W,3) u8, goal_pixel (B,2), rgb (B,T,H,W,3) u8, valid (B,T) bool (right padding),
        prev_action (B,T) ids (`previous_actions(action)`; only used with cfg.prev_action), odometry (B,T,F)
        f32 (`odometry.episode_features`; only used with cfg.dead_reckoning), t0 (B,) i64 each episode's
        first position (None: 0, as at inference), depth_m (B,T,H,W) f32 metres (only used with cfg.depth_input; the
        goal frame is frame 0). With cfg.depth_head, out["depth_log"] (N, h/8, w/8) is the log depth of
        every real frame (valid, in row-major order; all B*T frames when valid is None)."""
        B, T = rgb.shape[:2]
        assert T <= self.cfg.max_steps, f"sequence of {T} steps is longer than model.max_steps={self.cfg.max_steps}"
        planes = self.goal_planes(goal_rgb, goal_pixel, None if depth_m is None else depth_m[:, 0])  # (B, goal_channels, h, w)
        goal = self.encode_goal(planes)  # (B, d_goal)
        flat = rgb.reshape(B * T, *rgb.shape[2:])
        episode = torch.arange(B, device=rgb.device).repeat_interleave(T)  # (B*T,)
        want_map = self.depth_head is not None  # the depth head reads the encoder's stride-8 map
        flat_d = None if depth_m is None else depth_m.reshape(B * T, *depth_m.shape[2:])  # (B*T, H, W)
        if valid is None:
            enc = self.encode_frames(flat, planes, episode, with_map=want_map, depth=flat_d)
            obs = enc[0] if want_map else enc
        else:  # encode only real frames, so padding never enters BatchNorm statistics
            keep = valid.reshape(-1)
            enc = self.encode_frames(flat[keep], planes, episode[keep], with_map=want_map, depth=None if flat_d is None else flat_d[keep])
            feats = enc[0] if want_map else enc
            obs = feats.new_zeros(B * T, feats.size(-1)).index_copy(0, keep.nonzero().squeeze(1), feats)
        obs = obs.view(B, T, -1)  # (B, T, d_obs)
        tokens = self.fusion(obs, goal, t0=0 if t0 is None else t0, prev=prev_action, odo=odometry)  # (B, T, d_model)
        out = self.heads(self.decode(tokens, self.fusion.memory(goal)))
        if self.between_head is not None and T > 1:
            out["between_logits"] = self.between_head(obs)  # (B, T-1, NUM_ACTIONS)
        if want_map:
            out["depth_log"] = self.depth_head(enc[1])  # (N, h/8, w/8) log-metres
        return out
