"""`DepthEstimator`: depth from one RGB frame, learned from the simulator's depth (issue #29's frozen-features
lever, not in the paper).

    rgb (N, h, w, 3) u8 at the policy's input size + the camera's height and FOV as two planes
      -> UNet (the segmenter's U-Net, `pixnav_cli.nets`, one output plane) -> log metres (N, h, w)

With `model.runner.depth_estimator` a model with `model.depth_input` takes its depth planes from this network run
on each RGB frame, not from a depth camera: the system's input is then RGB only (and the camera's known height and
FOV). The estimator is trained once on the stores' rendered depth (`train_depth_estimator`, L1 on log depth), then
frozen: a policy fine-tuned with the option gets, for every frame of its stores, the planes the estimator gives
(`estimated_depth_frames`, computed once and cached), so it trains on what it sees at inference.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically
from pixnav_cli.nets import UNet
from pixnav_cli.policy.model import DEPTH_MAX_M, DEPTH_MIN_M, resize_frames, resize_planes
from pixnav_cli.weights import read_weights, record_eval, resume_training, run_state, warmup_cosine

FORMAT = "pixnav-depth-estimator"
#: camera height (m) and horizontal FOV (deg) become planes (x - mean) / scale: the recipe's ranges 0.4-1.3 m, 60-100 deg
CAMERA_MEAN, CAMERA_SCALE = (0.85, 80.0), (0.3, 12.0)
FIX = "build one with `scripts/depth_estimator.py`, or set model.runner.depth_estimator to a file it wrote"


class DepthEstimator(nn.Module):
    def __init__(self, width: int = 16, input_size: tuple[int, int] = (64, 48)):
        super().__init__()
        self.width, self.input_size = width, tuple(input_size)  # (width, height), the policy's input size
        self.net = UNet(width, classes=1, input_size=self.input_size, extra_planes=2)

    def forward(self, rgb, camera):  # (N, h, w, 3) u8 at input_size, (N, 2) height m, FOV deg -> (N, h, w) log metres
        n, h, w, _ = rgb.shape
        cam = (camera.float() - camera.new_tensor(CAMERA_MEAN).float()) / camera.new_tensor(CAMERA_SCALE).float()
        planes = cam.view(n, 2, 1, 1).expand(n, 2, h, w)
        return self.net(rgb.permute(0, 3, 1, 2).float(), planes).squeeze(1)

    def small(self, rgb):  # (N, H, W, 3) u8 -> (N, h, w, 3) u8: the policy's own frame resize
        return resize_frames(rgb, self.input_size[::-1])


def save_estimator(path: str | Path, model: DepthEstimator, meta: dict) -> Path:
    from safetensors.torch import save_file

    tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    header = {"format": FORMAT, "width": str(model.width), "input_size": json.dumps(list(model.input_size)),
              "meta": json.dumps(meta)}
    return replace_atomically(path, lambda tmp: save_file(tensors, str(tmp), metadata=header), f"depth estimator {path}")


def read_estimator(path: str | Path) -> tuple[DepthEstimator, dict]:
    """A file written by `save_estimator` (refused with the fix when it is not one)."""
    path = Path(path).expanduser()
    header, state = read_weights(path, "depth estimator", FIX)
    if header.get("format") != FORMAT:
        raise InputError(f"{path} is not a pixnav depth estimator (format {header.get('format')!r}): {FIX}")
    try:
        model = DepthEstimator(int(header["width"]), tuple(json.loads(header["input_size"])))
        model.load_state_dict(state)
    except (ValueError, TypeError, KeyError, RuntimeError) as exc:
        raise InputError(f"{path} has a damaged depth estimator header or weights ({str(exc).splitlines()[0]}): {FIX}") from None
    return model.eval(), json.loads(header.get("meta", "{}"))


def file_hash(path: str | Path) -> str:
    return hashlib.sha256(Path(path).expanduser().read_bytes()).hexdigest()


class EstimatedDepth:
    """A depth estimator at inference: metres for a frame, at the policy's input size or at the frame's own."""

    def __init__(self, path: str | Path):
        self.path = Path(path).expanduser()
        self.model, self.meta = read_estimator(self.path)

    @torch.inference_mode()
    def log_depth(self, frame, camera: tuple[float, float]):  # (1, H, W, 3) u8 tensor -> (1, h, w) log metres
        return self.model(self.model.small(frame.cpu()), torch.tensor([camera], dtype=torch.float32))

    def planes(self, frame, camera):  # -> (1, h, w) f32 metres, what the policy's depth plane reads
        return torch.exp(self.log_depth(frame, camera))

    def full(self, frame, camera) -> np.ndarray:  # -> (H, W) f32 metres at the frame's size (odometry.goal_from_depth)
        logd = resize_planes(self.log_depth(frame, camera)[:, None], tuple(frame.shape[1:3]))
        return torch.exp(logd)[0, 0].numpy()


_LOADED: dict[Path, EstimatedDepth] = {}


def load_estimated_depth(path: str | Path) -> EstimatedDepth:
    """The estimator at `path` (model.runner.depth_estimator), loaded once per process."""
    path = Path(path).expanduser().resolve()
    if path not in _LOADED:
        _LOADED[path] = EstimatedDepth(path)
    return _LOADED[path]


# ----------------------------------------------------------------------------------------------------
# Frames, targets, scores


def _frames(ds, size: tuple[int, int]) -> np.ndarray:
    """(frames ds[i] returns, h, w, 3) u8 at `size` (h, w), in store order (`first_step_rows`)."""
    rows = ds.first_step_rows()
    if ds._cache is not None and ds._cache["frames"].shape[1:3] == tuple(size):
        return ds._cache["frames"][rows]
    from pixnav_cli.data.store import TrajectoryStore

    store, out = TrajectoryStore.open(ds.path), np.empty((len(rows), *size, 3), np.uint8)
    for s in range(0, len(rows), 2048):
        part = rows[s:s + 2048]
        raw = store.read("data/rgb", slice(int(part[0]), int(part[-1]) + 1))[part - part[0]]
        out[s:s + len(part)] = resize_frames(torch.from_numpy(raw), size).numpy()
    return out


def _cameras(ds) -> np.ndarray:
    """(frames ds[i] returns, 2) f32 each frame's camera height (m) and FOV (deg)."""
    rows = ds.first_step_rows()
    return ds.camera[np.searchsorted(ds.ends, rows, side="right")].astype(np.float32)


class DepthFrames:
    """Every frame of some stores at the policy's input size, its camera, and its rendered log depth (the
    depth-input planes `policy.depth.depth_frames` renders, cached in `cache_dir`)."""

    def __init__(self, stores: list, size: tuple[int, int], max_steps: int, cache_dir, log=None):
        from pixnav_cli.policy.dataset import EpisodeDataset
        from pixnav_cli.policy.depth import depth_frames

        rgb, cam, logd = [], [], []
        for p in stores:
            ds = EpisodeDataset(p, max_steps, cache_size=tuple(size))
            rgb.append(_frames(ds, size))
            cam.append(_cameras(ds))
            logd.append(np.log(np.clip(depth_frames(ds, size, cache_dir, log).astype(np.float32), DEPTH_MIN_M, DEPTH_MAX_M)))
        self.rgb, self.camera, self.log_depth = np.concatenate(rgb), np.concatenate(cam), np.concatenate(logd)
        if not len(self.rgb):
            raise InputError(f"{stores} hold no frames: generate episodes with `pixnav gen`")

    def batch(self, idx: np.ndarray, rng: np.random.Generator | None = None, jitter: float = 0.0):
        """-> rgb (B, h, w, 3) u8, camera (B, 2), log depth (B, h, w); with `rng`, a photometric jitter and, half
        the time, a horizontal flip of frame and depth alike."""
        rgb, cam, y = (torch.from_numpy(np.ascontiguousarray(a[idx])) for a in (self.rgb, self.camera, self.log_depth))
        if rng is not None:
            b = len(idx)
            gain = torch.from_numpy(rng.uniform(1 - jitter, 1 + jitter, (b, 1, 1, 3))).float()
            shift = torch.from_numpy(rng.uniform(-40 * jitter, 40 * jitter, (b, 1, 1, 1))).float()
            rgb = (rgb.float() * gain + shift).clamp(0, 255).to(torch.uint8)
            flip = torch.from_numpy(rng.random(b) < 0.5)
            rgb[flip], y[flip] = rgb[flip].flip(2), y[flip].flip(2)
        return rgb, cam, y


@torch.no_grad()
def score(model: DepthEstimator, frames: DepthFrames, limit: int = 20000, batch: int = 512) -> dict:
    """Mean |log error|, mean relative error and the share within 1.25x over (up to `limit`, evenly spaced) frames."""
    model.eval()
    idx = np.linspace(0, len(frames.rgb) - 1, min(limit, len(frames.rgb))).astype(np.int64)
    err = []
    for s in range(0, len(idx), batch):
        rgb, cam, y = frames.batch(idx[s:s + batch])
        err.append((model(rgb, cam) - y).flatten())
    model.train()
    e = torch.cat(err)
    return {"abs_log": round(float(e.abs().mean()), 4), "abs_rel": round(float((1 - torch.exp(-e)).abs().mean()), 4),
            "within_1.25": round(float((e.abs() < math.log(1.25)).float().mean()), 4), "frames": int(len(idx))}


def train_depth_estimator(train: list, val: list, out: str | Path, *, steps: int = 6000, batch: int = 64,
                          lr: float = 2e-3, width: int = 16, size: tuple[int, int] = (48, 64), max_steps: int = 64,
                          seed: int = 0, jitter: float = 0.2, eval_every: int = 500, cache_dir=None,
                          log: Callable[[str], None] = print) -> Path:
    """Fit a DepthEstimator to the rendered depth of the stores `train` (L1 on log depth), keeping the checkpoint
    with the lowest val |log error| as `out/best.safetensors`; a killed run resumes from `out/last.pt` (refused if
    its settings differ). Batches are a pure function of (seed, step)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"train": [str(p) for p in train], "val": [str(p) for p in val], "steps": steps, "batch": batch, "lr": lr,
                "width": width, "size": list(size), "max_steps": max_steps, "seed": seed, "jitter": jitter}
    log_path = out / "metrics.jsonl"
    state = run_state(out, settings, "depth estimator")  # refused before the frames load
    t0 = time.time()
    cache = Path(cache_dir) if cache_dir else out / "depth-labels"
    frames, val_frames = DepthFrames(train, size, max_steps, cache, log), DepthFrames(val, size, max_steps, cache, log)
    counts = {"train_frames": len(frames.rgb), "val_frames": len(val_frames.rgb)}
    log(json.dumps({"loaded_s": round(time.time() - t0, 1), **counts}))
    torch.manual_seed(seed)
    model = DepthEstimator(width, (size[1], size[0]))
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    step, best = 0, -math.inf  # best: minus the val |log error| (resume_training keeps "higher is better")
    if state is not None:
        step, best = resume_training(state, model, opt, log_path, log)
    model.train()
    t0 = time.time()
    while step < steps:
        warmup_cosine(opt, lr, step, steps)
        rng = np.random.default_rng([seed, step])
        rgb, cam, y = frames.batch(rng.integers(len(frames.rgb), size=batch), rng, jitter)
        loss = F.l1_loss(model(rgb, cam), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        if step % eval_every == 0 or step == steps:
            val_score = score(model, val_frames)
            if -val_score["abs_log"] > best:
                best = -val_score["abs_log"]
                save_estimator(out / "best.safetensors", model, {**settings, **counts, "step": step, "val": val_score})
            record_eval(out, loss, val_score, model, opt, step, best, settings, time.time() - t0, log)
    write_bytes_atomically(out / "done.json", json.dumps({"step": step, "best_val_abs_log": -best}))
    return out / "best.safetensors"


# ----------------------------------------------------------------------------------------------------
# The planes a policy trains on


def estimated_depth_frames(ds, path: str | Path, size: tuple[int, int], cache_dir, log=None, batch: int = 512) -> np.ndarray:
    """(frames of `ds`, *size) float16 metres: the estimator at `path` run on every frame `ds[i]` returns, in store
    order (model.depth_input's planes under model.runner.depth_estimator), cached in `cache_dir` by the estimator's
    hash."""
    from pixnav_cli.policy.depth import _cached

    model, _ = read_estimator(path)
    if tuple(model.input_size[::-1]) != tuple(size):
        raise InputError(f"the depth estimator {path} works at {model.input_size[0]}x{model.input_size[1]} but the model's "
                         f"input is {size[1]}x{size[0]}: train one at that size with `scripts/depth_estimator.py --size`")

    def run(rows):
        rgb, cam = _frames(ds, size), _cameras(ds)
        got = np.empty((len(rgb), *size), np.float16)
        with torch.inference_mode():
            for s in range(0, len(rgb), batch):
                x = torch.from_numpy(np.ascontiguousarray(rgb[s:s + batch]))
                got[s:s + batch] = torch.exp(model(x, torch.from_numpy(cam[s:s + batch]))).numpy()
        return got

    return _cached(ds, cache_dir, f"estimated-{file_hash(path)[:16]}", tuple(size), run, log)
