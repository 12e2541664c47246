"""Training `SegNet` on a frame set (resumable: rerun the same command and it goes on from `last.pt`).

Batches are a pure function of (seed, step): a resumed run sees the same batches as an uninterrupted one.
Each image gets a photometric jitter (brightness, contrast, per-channel gain) and, half the time, a
horizontal flip with its labels. The loss is cross-entropy weighted by 1 / sqrt(class frequency), so the
small objects (plants, monitors) are not drowned by walls and floor. Every `eval_every` steps the val set
is scored; `best.safetensors` keeps the best mean IoU over the six ObjectNav categories.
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
import torch.nn.functional as F

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically
from pixnav_cli.segmentation.frames import load_frame_set
from pixnav_cli.segmentation.metrics import DETECT_PIXELS, confusion, detections, objectnav_ids, summary
from pixnav_cli.segmentation.model import (
    CLASSES,
    INPUT_SIZE,
    SegNet,
    predict,
    read_segmenter,
    save_segmenter,
    to_input,
    to_target,
)
from pixnav_cli.weights import resume_training, run_state


def class_weights(label: np.ndarray) -> torch.Tensor:
    counts = np.bincount(label[:, ::4, ::4].ravel(), minlength=len(CLASSES)).astype(float) + 1.0
    w = 1.0 / np.sqrt(counts / counts.sum())
    return torch.tensor(w / w.mean(), dtype=torch.float32)


def batch_at(rgb: np.ndarray, label: np.ndarray, seed: int, step: int, size: int, jitter: float,
             input_size: tuple[int, int] = INPUT_SIZE):
    """The batch of `step`: (inputs (B, 3, H, W) float 0-255, labels (B, H, W) long) at `input_size`."""
    rng = np.random.default_rng([seed, step, 5])
    idx = rng.integers(len(rgb), size=size)
    x, y = to_input(rgb[idx], input_size), to_target(label[idx], input_size)
    gain = torch.from_numpy(rng.uniform(1 - jitter, 1 + jitter, (size, 3, 1, 1))).float()
    contrast = torch.from_numpy(rng.uniform(1 - jitter, 1 + jitter, (size, 1, 1, 1))).float()
    shift = torch.from_numpy(rng.uniform(-40 * jitter, 40 * jitter, (size, 1, 1, 1))).float()
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = ((x - mean) * contrast + mean) * gain + shift
    flip = torch.from_numpy(rng.random(size) < 0.5)
    x[flip], y[flip] = x[flip].flip(-1), y[flip].flip(-1)
    return x.clamp(0, 255), y


@torch.no_grad()
def score(model: SegNet, rgb: np.ndarray, label: np.ndarray, batch: int = 64) -> dict:
    """Confusion and detection counts of `model` on frames, as `metrics.summary`."""
    model.eval()
    conf = np.zeros((len(CLASSES), len(CLASSES)), np.int64)
    det = {c: np.zeros(3, np.int64) for c in objectnav_ids()}
    min_px = int(round(DETECT_PIXELS * label.shape[1] * label.shape[2] / (160 * 120)))
    for i in range(0, len(rgb), batch):
        pred = predict(model, rgb[i:i + batch])
        truth = label[i:i + batch]
        conf += confusion(pred, truth, len(CLASSES))
        for c, v in detections(pred, truth, list(det), min_px).items():
            det[c] += v
    model.train()
    return summary(conf, det, CLASSES)


def train_segmenter(train_dir: str | Path, val_dir: str | Path, out: str | Path, *, steps: int = 6000,
                    batch: int = 16, lr: float = 3e-3, width: int = 16, seed: int = 0, jitter: float = 0.2,
                    eval_every: int = 500, init: str | Path | None = None, input_size: tuple[int, int] = INPUT_SIZE,
                    log: Callable[[str], None] = print) -> Path:
    """Train a `SegNet` on `train_dir`'s frames, keeping the checkpoint with the best val mean IoU over the six
    ObjectNav categories as `out/best.safetensors`. `init` starts from another checkpoint's weights (a
    fine-tune, with its own schedule; the network is fully convolutional, so it may change `input_size`); a
    killed run resumes from `out/last.pt`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rgb, label, train_meta = load_frame_set(train_dir)
    val_rgb, val_label, val_meta = load_frame_set(val_dir)
    settings = {"train": str(train_dir), "val": str(val_dir), "steps": steps, "batch": batch, "lr": lr, "width": width,
                "seed": seed, "jitter": jitter, "input_size": list(input_size), "train_frames": len(rgb), "train_split": train_meta["split"],
                "val_frames": len(val_rgb), "val_split": val_meta["split"]}
    torch.manual_seed(seed)
    model = SegNet(width=width, input_size=tuple(input_size))
    if init is not None:
        start, _ = read_segmenter(init)
        if start.width != width:
            raise InputError(f"{init} is a width-{start.width} segmenter: train with width={start.width} to start from it")
        model.load_state_dict(start.state_dict())
        settings["init"] = {"path": str(init), "sha256": hashlib.sha256(Path(init).read_bytes()).hexdigest()}
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    weights = class_weights(label)
    step, best = 0, -1.0
    last, log_path = out / "last.pt", out / "metrics.jsonl"
    state = run_state(out, settings, "segmenter")
    if state is not None:
        step, best = resume_training(state, model, opt, log_path, log)
    model.train()
    t0 = time.time()
    while step < steps:
        frac = step / steps
        for g in opt.param_groups:
            g["lr"] = lr * min(1.0, (step + 1) / 200) * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * frac)))
        x, y = batch_at(rgb, label, seed, step, batch, jitter, tuple(input_size))
        loss = F.cross_entropy(model(x), y, weight=weights)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        if step % eval_every == 0 or step == steps:
            val = score(model, val_rgb, val_label)
            row = {"step": step, "loss": float(loss.detach()), "val_miou_objectnav": val["miou_objectnav"],
                   "val_miou_all": val["miou_all"], "s": round(time.time() - t0, 1)}
            with open(log_path, "a") as f:
                f.write(json.dumps(row) + "\n")
            if val["miou_objectnav"] > best:
                best = val["miou_objectnav"]
                save_segmenter(out / "best.safetensors", model, {**settings, "step": step, "val": val})
            state = {"model": model.state_dict(), "opt": opt.state_dict(), "step": step, "best": best, "settings": settings}
            replace_atomically(last, lambda tmp, state=state: torch.save(state, tmp))
            log(json.dumps(row))
    write_bytes_atomically(out / "done.json", json.dumps({"step": step, "best_val_miou_objectnav": best}))
    return out / "best.safetensors"
