"""The Stop module (issue #29's lever, not in the paper; L2Stop, arXiv 2009.13112): a network of its own that
answers one question, "is the goal within reach?", so the policy's Stop can be vetoed.

The policy's failure on our houses is a confident wrong Stop about 1.5-2 m (geodesic) short of the goal,
often within about 1.2 m of it in a straight line, with furniture between. The Stop module is trained on
single frames with hard negatives, labelled by the geodesic distance the success test measures (each
frame's stored pose, the episode's navigable target, the house's walkable grid): frames from 0 to
POSITIVE_M are Stop, frames from NEGATIVE_M to HARD_M are hard not-Stop, frames farther away are easy
not-Stop (a fraction of each batch), and frames in between are never trained on. Each batch holds as many Stop as
not-Stop frames (the Stop class weighted). Frames come from trajectory stores: expert episodes, and DAgger
rounds, whose learner-visited states include the learner's own wrong Stops.

Input: the current frame, the goal frame and its goal heatmap stacked (early fusion, as the policy's), and
the dead-reckoned goal vector (`odometry`); output: one logit. `PolicyRunner` asks it when the policy first
chooses Stop (`model.runner.stop_module`) and masks Stop while p(arrived) < `stop_module_min_p`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from pixnav_cli import odometry
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically
from pixnav_cli.policy.dataset import ConcatEpisodes, EpisodeDataset
from pixnav_cli.policy.model import IMAGENET_MEAN, IMAGENET_STD, ResNet18, goal_heatmap, resize_frames
from pixnav_cli.sim.scenes import load_scene, scene_navgrid
from pixnav_cli.weights import read_weights, record_eval, resume_training, run_state, warmup_cosine

FORMAT = "pixnav-stop-module"
#: (width, height) frames are resized to; at 96x72 a width-16 ResNet-18 step of 64 frames takes 0.21 s on one core here
INPUT_SIZE = (96, 72)
#: frames at most this far (geodesic metres) from the goal's navigable target are Stop (success is within 1.0 m)
POSITIVE_M = 0.85
#: frames at least this far are not-Stop; from here to HARD_M they are the hard negatives
NEGATIVE_M = 1.15
HARD_M = 3.0
#: of each batch's not-Stop half, the share drawn from frames beyond HARD_M
EASY_SHARE = 0.2
GOAL_SIGMA_PX = 8.0


class StopNet(nn.Module):
    def __init__(self, width: int = 16, input_size: tuple[int, int] = INPUT_SIZE, keypoints: int = 16):
        super().__init__()
        self.width, self.input_size, self.keypoints = width, tuple(input_size), keypoints
        self.encoder = ResNet18(7, width, 64, keypoints)
        self.head = nn.Sequential(nn.Linear(64 + odometry.FEATURES, 64), nn.ReLU(), nn.Linear(64, 1))
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def small(self, rgb):  # (N, H, W, 3) u8 -> (N, h, w, 3) u8 at input_size, the policy's own resize
        w, h = self.input_size
        return resize_frames(rgb, (h, w))

    def forward(self, rgb, goal_rgb, goal_pixel, src_hw: tuple[int, int], odo):
        """rgb, goal_rgb (N, h, w, 3) u8 at input_size (see `small`), goal_pixel (N, 2) in src_hw pixels,
        odo (N, FEATURES) f32 -> (N,) logits of 'the goal is within reach'."""
        w, h = self.input_size
        pix = torch.cat([rgb, goal_rgb], dim=-1).permute(0, 3, 1, 2).float() / 255.0  # (N, 6, h, w)
        pix = (pix.view(-1, 2, 3, h, w) - self.mean[:, None]) / self.std[:, None]
        heat = goal_heatmap(goal_pixel, src_hw, (h, w), GOAL_SIGMA_PX).to(pix.dtype)  # (N, 1, h, w)
        x = torch.cat([pix.view(-1, 6, h, w), heat], dim=1)  # (N, 7, h, w)
        return self.head(torch.cat([self.encoder(x), odo], dim=1)).squeeze(1)


# ----------------------------------------------------------------------------------------------------
# Frames from stores


def label_distances(dist_m: np.ndarray) -> np.ndarray:
    """(N,) geodesic metres -> (N,) int8: 1 Stop, 0 hard not-Stop, -1 easy not-Stop (beyond HARD_M or
    unreachable), -2 not trained on."""
    out = np.full(dist_m.shape, -2, np.int8)
    out[dist_m <= POSITIVE_M] = 1
    out[(dist_m >= NEGATIVE_M) & (dist_m <= HARD_M)] = 0
    out[dist_m > HARD_M] = -1
    return out


def frame_geodesics(path: str | Path, ends: np.ndarray, pose: np.ndarray, goal_target: np.ndarray) -> np.ndarray:
    """(N,) geodesic metres from each stored frame's pose to its episode's navigable target, on the walkable grid
    of the episode's scene (rebuilt from the store's config and house index, as evaluation measures dtg). An
    episode from no known scene (house index -1: a robot's or a synthetic store) gets the floor-plane distance."""
    store = TrajectoryStore.open(path)
    cfg, houses = store.config, store.meta("house_index")[: len(ends)]
    starts = np.concatenate([[0], ends[:-1]]).astype(np.int64)
    out = np.empty(int(ends[-1]) if len(ends) else 0, np.float32)
    grids: dict[int, object] = {}
    for e in np.argsort(houses, kind="stable"):  # one grid per house
        h = int(houses[e])
        rows = slice(int(starts[e]), int(ends[e]))
        if h < 0:
            out[rows] = np.hypot(*(goal_target[e][None, :] - pose[rows, :2]).T)
            continue
        if h not in grids:
            grids.clear()
            grids[h] = scene_navgrid(load_scene(cfg, cfg.scene.split, h), cfg)
        target = goal_target[e].astype(np.float64)
        for t in range(int(starts[e]), int(ends[e])):
            out[t] = grids[h].geodesic(pose[t, :2].astype(np.float64), target, limit_m=HARD_M + 1.0)
    return out


class StopFrames:
    """Every labelled frame of some stores, in RAM at the module's input size: rgb (N, h, w, 3) u8, goal
    (E, h, w, 3) u8 per episode, episode (N,), goal_pixel (E, 2), odo (N, FEATURES), dist_m (N,) geodesic
    metres to the goal's navigable target, label (N,) (`label_distances`)."""

    def __init__(self, paths: list[str | Path], input_size: tuple[int, int] = INPUT_SIZE, max_steps: int = 64):
        w, h = input_size
        parts = [EpisodeDataset(p, max_steps, cache_size=(h, w)) for p in paths]
        data = ConcatEpisodes(parts)
        self.src_hw = (parts[0].height, parts[0].width)
        rgb, goal, episode, odo, pixel = [], [], [], [], []
        for i in range(len(data)):
            it = data[i]
            rgb.append(it["rgb"])
            goal.append(it["goal_rgb"])
            episode.append(np.full(len(it["rgb"]), i, np.int64))
            odo.append(it["odometry"])
            pixel.append(it["goal_pixel"])
        self.rgb = np.concatenate(rgb)
        self.goal = resize_frames(torch.from_numpy(np.stack(goal)), (h, w)).numpy()
        self.episode, self.odo, self.goal_pixel = np.concatenate(episode), np.concatenate(odo), np.stack(pixel).astype(np.float32)
        self.dist_m = np.concatenate([frame_geodesics(p.path, p.ends, p.pose, p.goal_target)[p.first_step_rows()] for p in parts])
        self.label = label_distances(self.dist_m)
        #: frame indices per label: Stop, hard not-Stop, easy not-Stop (what `batch_indices` draws from)
        self.pools = [np.flatnonzero(self.label == k) for k in (1, 0, -1)]
        self.paths = [str(p) for p in paths]

    def counts(self) -> dict:
        return {"frames": len(self.label), "stop": int((self.label == 1).sum()), "hard": int((self.label == 0).sum()),
                "easy": int((self.label == -1).sum()), "ignored": int((self.label == -2).sum())}

    def tensors(self, idx: np.ndarray) -> tuple:
        ep = self.episode[idx]
        return (torch.from_numpy(self.rgb[idx]), torch.from_numpy(self.goal[ep]), torch.from_numpy(self.goal_pixel[ep]),
                torch.from_numpy(self.odo[idx]), torch.from_numpy((self.label[idx] == 1).astype(np.float32)))


def batch_indices(frames: StopFrames, seed: int, step: int, size: int) -> np.ndarray:
    """A balanced batch for `step` (a pure function of seed and step, so a resumed run sees the same batches):
    half Stop frames, half not-Stop, of which EASY_SHARE from beyond HARD_M."""
    rng = np.random.default_rng([seed, step])
    pools = frames.pools
    if any(len(p) == 0 for p in pools[:2]):
        raise InputError("the stores hold no Stop frames or no hard not-Stop frames: generate more episodes with `pixnav gen`")
    n_pos = size // 2
    n_easy = int(round((size - n_pos) * EASY_SHARE)) if len(pools[2]) else 0
    parts = [rng.choice(pools[0], n_pos), rng.choice(pools[1], size - n_pos - n_easy)]
    if n_easy:
        parts.append(rng.choice(pools[2], n_easy))
    return np.concatenate(parts)


@torch.no_grad()
def score(model: StopNet, frames: StopFrames, batch: int = 256) -> dict:
    """Precision and recall of Stop at p >= 0.5 over the labelled frames (the easy ones included), the mean
    p(arrived) on hard negatives, and the balanced accuracy."""
    model.eval()
    idx = np.flatnonzero(frames.label >= -1)
    probs = []
    for s in range(0, len(idx), batch):
        rgb, goal, pixel, odo, _ = frames.tensors(idx[s:s + batch])
        probs.append(torch.sigmoid(model(rgb, goal, pixel, frames.src_hw, odo)).numpy())
    model.train()
    p, y = np.concatenate(probs), frames.label[idx]
    return summarise(p, y)


def summarise(p: np.ndarray, y: np.ndarray, threshold: float = 0.5) -> dict:
    """p(arrived) and labels (label_distances) -> the scores `score` reports."""
    pos, neg, hard = y == 1, y <= 0, y == 0
    said = p >= threshold
    tp = int((said & pos).sum())
    recall = tp / max(1, int(pos.sum()))
    precision = tp / max(1, int(said.sum()))
    specificity = float((~said & neg).sum()) / max(1, int(neg.sum()))
    return {"threshold": threshold, "precision": round(precision, 4), "recall": round(recall, 4),
            "hard_negative_rate": round(float(said[hard].mean()) if hard.any() else 0.0, 4),
            "balanced_accuracy": round((recall + specificity) / 2, 4), "frames": int(len(y)), "stop_frames": int(pos.sum())}


# ----------------------------------------------------------------------------------------------------
# Files


def save_stop_module(path: str | Path, model: StopNet, meta: dict) -> Path:
    from safetensors.torch import save_file

    tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    header = {"format": FORMAT, "width": str(model.width), "keypoints": str(model.keypoints),
              "input_size": json.dumps(list(model.input_size)), "meta": json.dumps(meta)}
    return replace_atomically(path, lambda tmp: save_file(tensors, str(tmp), metadata=header), f"stop module {path}")


def read_stop_module(path: str | Path) -> tuple[StopNet, dict]:
    """A file written by `save_stop_module` (refused with the fix when it is not one)."""
    path = Path(path).expanduser()
    fix = "build one with `scripts/stop_module.py`, or set model.runner.stop_module to a file it wrote"
    header, state = read_weights(path, "Stop module", fix)
    if header.get("format") != FORMAT:
        raise InputError(f"{path} is not a pixnav Stop module (format {header.get('format')!r}): {fix}")
    try:
        model = StopNet(int(header["width"]), tuple(json.loads(header["input_size"])), int(header["keypoints"]))
        model.load_state_dict(state)
    except (ValueError, TypeError, KeyError, RuntimeError) as exc:
        raise InputError(f"{path} has a damaged Stop module header or weights ({str(exc).splitlines()[0]}): {fix}") from None
    return model.eval(), json.loads(header.get("meta", "{}"))


class StopJudge:
    """A Stop module at inference: `reset` with the episode's goal, then `p_arrived` per frame."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.model, self.meta = read_stop_module(path)

    def reset(self, first_rgb: np.ndarray, goal_pixel: tuple[float, float]) -> None:
        self._hw = first_rgb.shape[:2]
        self._goal = self.model.small(torch.from_numpy(np.ascontiguousarray(first_rgb))[None])
        self._pixel = torch.tensor([goal_pixel], dtype=torch.float32)

    @torch.inference_mode()
    def p_arrived(self, rgb: np.ndarray, odo: np.ndarray) -> float:
        frame = self.model.small(torch.from_numpy(np.ascontiguousarray(rgb))[None])
        logit = self.model(frame, self._goal, self._pixel, self._hw, torch.from_numpy(np.asarray(odo, np.float32))[None])
        return float(torch.sigmoid(logit)[0])


# ----------------------------------------------------------------------------------------------------
# Training


def train_stop_module(train: list[str | Path], val: list[str | Path], out: str | Path, *, steps: int = 4000,
                      batch: int = 64, lr: float = 2e-3, width: int = 16, seed: int = 0, eval_every: int = 500,
                      log: Callable[[str], None] = print) -> Path:
    """Train a StopNet on the stores `train`, keeping the checkpoint with the best val balanced accuracy as
    `out/best.safetensors`; a killed run resumes from `out/last.pt` (refused if its settings differ)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"train": [str(p) for p in train], "val": [str(p) for p in val], "steps": steps, "batch": batch, "lr": lr,
                "width": width, "seed": seed, "input_size": list(INPUT_SIZE), "positive_m": POSITIVE_M,
                "negative_m": NEGATIVE_M, "hard_m": HARD_M, "easy_share": EASY_SHARE}
    log_path = out / "metrics.jsonl"
    state = run_state(out, settings, "Stop module")  # refused before the frames load
    t0 = time.time()
    frames, val_frames = StopFrames(train), StopFrames(val)
    settings_counts = {"train_counts": frames.counts(), "val_counts": val_frames.counts()}
    log(json.dumps({"loaded_s": round(time.time() - t0, 1), **settings_counts}))
    torch.manual_seed(seed)
    model = StopNet(width)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    step, best = 0, -1.0
    if state is not None:
        step, best = resume_training(state, model, opt, log_path, log)
    model.train()
    t0 = time.time()
    while step < steps:
        warmup_cosine(opt, lr, step, steps)
        rgb, goal, pixel, odo, y = frames.tensors(batch_indices(frames, seed, step, batch))
        loss = F.binary_cross_entropy_with_logits(model(rgb, goal, pixel, frames.src_hw, odo), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        if step % eval_every == 0 or step == steps:
            val_score = score(model, val_frames)
            if val_score["balanced_accuracy"] > best:
                best = val_score["balanced_accuracy"]
                save_stop_module(out / "best.safetensors", model, {**settings, **settings_counts, "step": step, "val": val_score})
            record_eval(out, loss, val_score, model, opt, step, best, settings, time.time() - t0, log)
    write_bytes_atomically(out / "done.json", json.dumps({"step": step, "best_val_balanced_accuracy": best}))
    return out / "best.safetensors"
