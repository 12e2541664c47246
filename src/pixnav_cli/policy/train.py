"""Training the PixNav policy on a trajectory store (`pixnav train`).

Loss = CE(action) + tracking_weight * MSE(tracking, visible steps) + distance_weight * MSE(distance)
(+ metric_weight * (MSE(range / 5 m) + MSE(bearing sin, cos)) with model.metric_heads, + between_weight *
CE(action between frames) with model.action_between_frames, both not in the paper),
all masked to real (unpadded) steps. AdamW with linear warmup and cosine decay, gradient clipping, one
seed for init, data order and dropout. Under `torchrun` (WORLD_SIZE set) it runs DDP, one process per GPU.

Run directory layout (docs/policy.md): metrics.jsonl, last.{safetensors,json,optim.pt}, best.{safetensors,json}.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.data.location import store_name
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.errors import CheckpointError, ConfigError, StoreError
from pixnav_cli.interrupts import check_space, keeping, replace_atomically
from pixnav_cli.policy.augment import augment_batch, offset_positions, shift_batch
from pixnav_cli.policy.checkpoint import read_header, resolve_checkpoint, save_checkpoint, stem_of
from pixnav_cli.policy.dataset import (
    collate_episodes,
)
from pixnav_cli.policy.devices import autocast_factory, init_distributed, pick_device
from pixnav_cli.policy.loading import prefetch, train_and_val_loaders, use_prefetch
from pixnav_cli.policy.loggers import make_loggers, resolve_logger
from pixnav_cli.policy.model import MetricHead, PixNavPolicy, PixNavSizes, between_labels
from pixnav_cli.policy.pictures import val_track_pictures

#: the files a run writes in its directory (`--force` deletes exactly these)
RUN_FILES = ("metrics.jsonl", "last.safetensors", "last.json", "last.optim.pt", "best.safetensors", "best.json")


@dataclass
class TrainSummary:
    step: int
    params: int
    last: Path
    best: Path | None
    train: dict = field(default_factory=dict)  # the last logged training metrics
    val: dict = field(default_factory=dict)  # the last validation metrics (empty without --val)


# ----------------------------------------------------------------------------------------------------
# pieces


def check_store(path: str | Path, cfg: PixnavConfig) -> None:
    """Refuse, before any step, an empty store or one whose camera resolution is not the run's."""
    store = TrajectoryStore.open(path)
    if store.num_episodes == 0:
        raise StoreError(f"{path} holds no episodes: generate some with `pixnav gen --out {path}`, or pass another store")
    cam = store.config.camera
    if (cam.width, cam.height) != (cfg.camera.width, cfg.camera.height):
        raise StoreError(
            f"{path} holds {cam.width}x{cam.height} frames but this run's camera is {cfg.camera.width}x{cfg.camera.height}: "
            f"pass --set camera.width={cam.width} --set camera.height={cam.height}, or use a store generated with the run's camera"
        )


def policy_loss(out: dict, batch: dict, tcfg, width: int, height: int):
    """-> (loss tensor, dict of float metrics). Every term is masked to valid steps."""
    import torch.nn.functional as F

    valid = batch["valid"]
    logits = out["action_logits"][valid].float()
    action = batch["action"][valid]
    per_step = F.cross_entropy(logits, action, reduction="none")
    ce = per_step.mean()
    loss = ce
    if tcfg.wrong_stop_weight != 1.0:  # not in the paper: the "not here" label after a learner's wrong Stop counts more
        w = 1.0 + (tcfg.wrong_stop_weight - 1.0) * batch["wrong_stop"][valid].float()
        loss = (per_step * w).sum() / w.sum()
    m = {"action_ce": ce.detach(), "action_acc": (logits.argmax(-1) == action).float().mean()}
    if "track" in out:
        vis = valid & batch["track_visible"]
        err = out["track"][vis].float() - batch["track"][vis]
        track_mse = (err**2).mean() if err.numel() else err.sum()
        loss = loss + tcfg.tracking_weight * track_mse
        px = err.detach() * err.new_tensor([width - 1, height - 1])
        m["track_mse"] = track_mse.detach()
        m["track_px"] = px.norm(dim=-1).mean() if err.numel() else px.sum()
        # rung 1 of the learnability ladder: at t=0 the frame is the goal frame, the answer is the goal pixel
        err0 = out["track"][:, 0].detach().float() - batch["track"][:, 0]
        m["track_px_t0"] = (err0 * err0.new_tensor([width - 1, height - 1])).norm(dim=-1).mean()
    if "distance" in out:
        d_err = out["distance"][valid].float() - batch["distance"][valid]
        d_mse = (d_err**2).mean()
        loss = loss + tcfg.distance_weight * d_mse
        m["distance_mse"], m["distance_mae"] = d_mse.detach(), d_err.detach().abs().mean()
    if "goal_range" in out:  # not in the paper (model.metric_heads): range and bearing from simulator truth
        r_err = (out["goal_range"][valid].float() - batch["goal_range"][valid]) / MetricHead.RANGE_SCALE_M
        b_err = out["goal_bearing"][valid].float() - batch["goal_bearing"][valid]
        r_mse, b_mse = (r_err**2).mean(), (b_err**2).sum(-1).mean()
        loss = loss + tcfg.metric_weight * (r_mse + b_mse)
        m["range_mae_m"] = r_err.detach().abs().mean() * MetricHead.RANGE_SCALE_M
        m["bearing_mse"] = b_mse.detach()
    if "between_logits" in out:  # not in the paper (model.action_between_frames)
        labels = between_labels(batch["prev_action"], batch["collided"])
        keep = batch["valid"][:, 1:] & (labels >= 0)
        between = out["between_logits"][keep].float()
        b_ce = F.cross_entropy(between, labels[keep]) if between.numel() else between.sum()
        loss = loss + tcfg.between_weight * b_ce
        m["between_ce"] = b_ce.detach()
        m["between_acc"] = (between.argmax(-1) == labels[keep]).float().mean() if between.numel() else between.sum()
    if "depth_log" in out:  # not in the paper (model.depth_head): log depth on the encoder's grid, L1
        pred = out["depth_log"].float()  # (N, h, w), the valid frames in order
        label = F.adaptive_avg_pool2d(batch["depth_log"][valid], pred.shape[-2:])  # (N, h, w)
        d_l1 = (pred - label).abs().mean() if pred.numel() else pred.sum()
        loss = loss + tcfg.depth_weight * d_l1
        m["depth_l1"] = d_l1.detach()
    m["loss"] = loss.detach()
    return loss, {k: float(v) for k, v in m.items()} | {"frames": int(valid.sum())}


def lr_factor(step: int, tcfg) -> float:
    """Linear warmup to 1, then cosine decay to min_lr_ratio at tcfg.steps."""
    if step < tcfg.warmup_steps:
        return (step + 1) / tcfg.warmup_steps
    span = max(1, tcfg.steps - tcfg.warmup_steps)
    progress = min(1.0, (step - tcfg.warmup_steps) / span)
    return tcfg.min_lr_ratio + (1 - tcfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


def make_optimizer(model, tcfg):
    import torch

    params = [p for p in model.parameters() if p.requires_grad]
    decay = [p for p in params if p.dim() >= 2]
    no_decay = [p for p in params if p.dim() < 2]
    groups = [{"params": decay, "weight_decay": tcfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    opt = torch.optim.AdamW(groups, lr=tcfg.lr, betas=(0.9, 0.95))
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, tcfg))
    return opt, sched


def to_device(batch: dict, device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def resume_config(out_dir: str | Path, **overrides) -> PixnavConfig:
    """The config stored in `out_dir/last.safetensors`, with dotted overrides (e.g. `**{'train.steps': 5000}`)."""
    last = Path(out_dir) / "last.safetensors"
    if not last.is_file():
        raise CheckpointError(f"nothing to resume in {out_dir}: no last.safetensors; drop --resume to start a new run")
    cfg, _ = read_header(last)
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return with_overrides(cfg, **overrides) if overrides else cfg


def save_training_state(stem: Path, model, opt, sched, step: int, best: float, train_metrics: dict) -> None:
    """Everything `--resume` needs, in one file written atomically: the weights too, so the weights and
    the optimizer always come from the same step (last.safetensors, written just before, is for use)."""
    import torch

    state = {
        "model": model.state_dict(),
        "optimizer": opt.state_dict(),
        "scheduler": sched.state_dict(),
        "step": step,
        "best": best,
        "train_metrics": train_metrics,
        "torch_rng": torch.get_rng_state(),
        "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }
    path = stem.with_name(stem.name + ".optim.pt")
    replace_atomically(path, lambda tmp: torch.save(state, tmp), f"the optimizer state {path}")


def forward_batch(model, batch: dict) -> dict:
    """The model's outputs on a collated batch (teacher forcing: the previous actions are the executed ones)."""
    return model(batch["goal_rgb"], batch["goal_pixel"], batch["rgb"], batch["valid"], batch["prev_action"], batch["odometry"],
                 batch.get("t0"), batch.get("depth_m"))


def predict_track(model, item: dict, device):
    """The model's goal-pixel track for one dataset item: (T, 2) numpy in [0, 1], or None without a tracking
    head. Runs in eval mode and restores the model's mode."""
    import torch

    was = model.training
    model.eval()
    with torch.no_grad():
        out = forward_batch(model, to_device(collate_episodes([item]), device))
    model.train(was)
    pred = out.get("track")
    return None if pred is None else pred[0].float().cpu().numpy()


def train_step(model, batch: dict, opt, sched, tcfg, width: int, height: int, autocast=None) -> dict:
    """One optimizer step on a collated batch (already on the model's device) -> float metrics."""
    import contextlib

    import torch

    with (autocast or contextlib.nullcontext)():
        out = forward_batch(model, batch)
    loss, m = policy_loss(out, batch, tcfg, width, height)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if tcfg.grad_clip > 0:
        m["grad_norm"] = float(torch.nn.utils.clip_grad_norm_(model.parameters(), tcfg.grad_clip))
    opt.step()
    sched.step()
    return m


def evaluate(model, loader, tcfg, width: int, height: int, device, autocast) -> dict:
    """Frame-weighted mean of the loss metrics over `loader`, in eval mode."""
    import torch

    was_training = model.training
    model.eval()
    sums: dict[str, float] = {}
    frames = 0
    with torch.no_grad():
        for batch in loader:
            batch = to_device(batch, device)
            with autocast():
                out = forward_batch(model, batch)
            _, m = policy_loss(out, batch, tcfg, width, height)
            n = m.pop("frames")
            frames += n
            for k, v in m.items():
                sums[k] = sums.get(k, 0.0) + v * n
    model.train(was_training)
    return {k: v / max(1, frames) for k, v in sums.items()} | {"frames": frames}


# ----------------------------------------------------------------------------------------------------
# the run


def train_policy(
    cfg: PixnavConfig,
    data: str | Path | list,
    out_dir: str | Path,
    val: str | Path | None = None,
    resume: bool = False,
    on_step: Callable[[int, int, dict | None], None] | None = None,
    force: bool = False,
    warn: Callable[[str], None] | None = None,
) -> TrainSummary:
    """Train (or, with resume=True, continue) a policy; writes checkpoints and metrics.jsonl to out_dir.
    force=True starts over in an out_dir that holds a run (its run files are deleted first).

    `on_step(step, total, metrics_or_None)` is called after every optimizer step (metrics on log steps).
    An interruption or a full disk says how to go on from the last checkpoint.
    """
    with keeping(lambda: _resume_note(Path(out_dir))):
        return _train(cfg, data, out_dir, val, resume, on_step, force, warn)


def _resume_note(out_dir: Path) -> str:
    last = out_dir / "last.safetensors"
    if last.exists():
        return f"rerun the same command with --resume to continue from {last}"
    return f"no checkpoint was written in {out_dir} yet: rerun the command (with --force to start over there)"


def _train(cfg: PixnavConfig, data, out_dir, val, resume: bool, on_step, force: bool, warn) -> TrainSummary:
    import torch

    tcfg, out_dir = cfg.train, Path(out_dir)
    datas = [store_name(p) for p in (data if isinstance(data, list | tuple) else [data])]  # directories or s3:// URLs
    for path in datas + ([val] if val else []):
        check_store(path, cfg)
    if cfg.model.runner.depth_estimator:  # not in the paper: refused before any store loads
        from pixnav_cli.policy.monodepth import read_estimator

        if not cfg.model.depth_input:
            raise ConfigError("model.runner.depth_estimator fills the depth planes of model.depth_input: set "
                              "model.depth_input=true, or drop the estimator")
        read_estimator(cfg.model.runner.depth_estimator)
    logger_names = resolve_logger(tcfg.logger)  # a missing package is refused before any step
    device = pick_device(tcfg.device)
    dist = init_distributed(device)
    dev = torch.device(device, dist.local_rank) if device == "cuda" else torch.device("cpu")
    autocast = autocast_factory(device, tcfg.amp)

    torch.manual_seed(tcfg.seed)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model)).to(dev)
    if device == "cuda" and tcfg.amp:
        model = model.to(memory_format=torch.channels_last)
    opt, sched = make_optimizer(model, tcfg)
    if dist.main:  # best + last weights, the optimizer state (weights and Adam's two moments), and a temporary copy
        check_space(out_dir, 8 * 4 * model.num_params(), f"the run's checkpoints ({model.num_params() / 1e6:.1f}M params)",
                    force or resume, warn)
    start, best, last_metrics = _start_or_resume(model, opt, sched, cfg, out_dir, resume, force, dist)
    train_model = model
    if dist.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        train_model = DistributedDataParallel(model, device_ids=[dist.local_rank] if device == "cuda" else None)
    loader, vds, val_loader = train_and_val_loaders(cfg, datas, val, start, dist, device, out_dir / "depth-labels",
                                                    log=warn)

    if dist.main:
        out_dir.mkdir(parents=True, exist_ok=True)
    log = make_loggers(out_dir, logger_names, cfg.model_dump(mode="json"), start + 1 if resume else None, enabled=dist.main)
    pictures = list(range(min(tcfg.val_pictures, len(vds)))) if val_loader is not None and logger_names else []
    W, H = cfg.camera.width, cfg.camera.height
    meta = {"params": model.num_params(), "model_dims": model.cfg.to_dict()}
    window: list[dict] = []
    t_last, wait = time.perf_counter(), 0.0
    val_metrics: dict = {}
    step = start
    model.train()
    t_wait = time.perf_counter()
    def augmented(b, s):  # not in the paper, each off unless set: positions, shifts, photometric jitter
        b = offset_positions(b, tcfg.seed, s, cfg.model.max_steps) if tcfg.position_offsets else b
        return augment_batch(shift_batch(b, tcfg.seed, s, tcfg.random_shift), tcfg.seed, s, tcfg.augment)

    batches = (augmented(b, s) for s, b in enumerate(loader, start))
    for batch in prefetch(batches) if use_prefetch(tcfg) else batches:
        batch = to_device(batch, dev)
        wait += time.perf_counter() - t_wait
        m = train_step(train_model, batch, opt, sched, tcfg, W, H, autocast)
        step += 1
        m["episodes"] = len(batch["valid"])
        window.append(m)
        logged = None
        if step % tcfg.log_interval == 0 or step == tcfg.steps:
            dt = time.perf_counter() - t_last
            logged = _summarise(window, dt, wait, step, sched.get_last_lr()[0], dist.world)
            log.log(logged)
            last_metrics, window, wait = logged, [], 0.0
        if val_loader is not None and ((tcfg.val_interval and step % tcfg.val_interval == 0) or step == tcfg.steps):
            val_metrics = _validate(model, val_loader, vds, pictures, log, step, cfg, dev, autocast)
            if val_metrics["loss"] < best:
                best = val_metrics["loss"]
                save_checkpoint(out_dir / "best", model, cfg, meta | {"step": step, "val": val_metrics})
        if dist.main and (step % tcfg.checkpoint_interval == 0 or step == tcfg.steps):
            if val_loader is None and last_metrics and last_metrics["loss"] < best:  # no --val: best train window
                best = last_metrics["loss"]
                save_checkpoint(out_dir / "best", model, cfg, meta | {"step": step, "train": last_metrics})
            save_checkpoint(out_dir / "last", model, cfg, meta | {"step": step, "train": last_metrics})
            save_training_state(out_dir / "last", model, opt, sched, step, best, last_metrics)
        if on_step is not None and dist.main:
            on_step(step, tcfg.steps, logged)
        if logged is not None:  # validation and checkpoint time stay out of the throughput numbers
            t_last = time.perf_counter()
        t_wait = time.perf_counter()
    log.close()
    if dist.world > 1:
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()
    best_path = out_dir / "best.safetensors"
    return TrainSummary(step, meta["params"], out_dir / "last.safetensors", best_path if best_path.exists() else None,
                        last_metrics, val_metrics)


def _validate(model, val_loader, vds, pictures: list[int], log, step: int, cfg: PixnavConfig, dev, autocast) -> dict:
    """Validation metrics at `step`, logged with the track pictures of the first val episodes."""
    W, H = cfg.camera.width, cfg.camera.height
    val_metrics = {"step": step, "split": "val"} | evaluate(model, val_loader, cfg.train, W, H, dev, autocast)
    log.log(val_metrics)
    tracks = val_track_pictures(lambda item: predict_track(model, item, dev), vds, pictures, W, H)
    for i, picture in zip(pictures, tracks, strict=True):
        log.image(f"val/track_episode_{i}", step, picture)
    return val_metrics


def _start_or_resume(model, opt, sched, cfg: PixnavConfig, out_dir: Path, resume: bool, force: bool, dist) -> tuple:
    """-> (start step, best loss, last metrics): restored from `last` on resume, else a new run (its init
    weights loaded, an old run in out_dir refused or, with force, deleted)."""
    import torch

    tcfg = cfg.train
    if resume:
        start, best, last_metrics = _restore(out_dir / "last", model, opt, sched, cfg)
        if dist.main:
            _truncate_log(out_dir / "metrics.jsonl", start)
        return start, best, last_metrics
    if tcfg.init_from:
        _load_init(model, tcfg.init_from, cfg)
    torch.manual_seed(tcfg.seed + dist.rank)
    if not force and (out_dir / "metrics.jsonl").exists():  # every rank refuses, so none waits forever
        raise CheckpointError(f"{out_dir} already holds a run: pass --resume to continue it, --force to start over, or another --out")
    if force and dist.main:
        for name in RUN_FILES:
            (out_dir / name).unlink(missing_ok=True)
        for events in out_dir.glob("events.out.tfevents.*"):  # TensorBoard's, from the run started over
            events.unlink()
    return 0, math.inf, {}


def _load_init(model, name_or_path: str, cfg: PixnavConfig) -> None:
    """Copy a checkpoint's weights into `model` (train.init_from); its model config must be this run's, or
    this run's without model.dead_reckoning (whose input layer then starts at zero: the same outputs), without
    model.metric_heads (a new head, trained from its init), without model.depth_input (the depth plane's first-layer
    weights start at zero: the same outputs), or at another input size (model.input_width and
    input_height: the encoders are convolutional with global pooling and spatial-softmax keypoints, so every
    weight fits; the goal heatmap is drawn at the new size). Runner options (model.runner) never matter: no weight
    depends on them."""
    import torch
    from safetensors.torch import load_file

    path = resolve_checkpoint(name_or_path)
    stored, _ = read_header(path)
    new = {"dead_reckoning": cfg.model.dead_reckoning, "metric_heads": cfg.model.metric_heads,
           "action_between_frames": cfg.model.action_between_frames, "depth_head": cfg.model.depth_head,
           "depth_input": cfg.model.depth_input,
           "input_width": cfg.model.input_width, "input_height": cfg.model.input_height, "runner": cfg.model.runner}
    may_miss = set()
    if cfg.model.dead_reckoning and not stored.model.dead_reckoning:
        may_miss |= {"fusion.wodo.weight", "fusion.wodo.bias"}
    if cfg.model.metric_heads and not stored.model.metric_heads:
        may_miss |= {"metric_head.proj.weight", "metric_head.proj.bias"}
    if cfg.model.action_between_frames and not stored.model.action_between_frames:
        may_miss |= {f"between_head.{layer}.{p}" for layer in ("fc", "proj") for p in ("weight", "bias")}
    if cfg.model.depth_head and not stored.model.depth_head:
        may_miss |= {f"depth_head.{layer}.{p}" for layer in ("conv1", "conv2") for p in ("weight", "bias")}
    if stored.model.model_copy(update=new) != cfg.model:
        raise CheckpointError(f"cannot start from {path}: its model config differs from this run's; "
                              "use the same model settings (--config of that run) or drop train.init_from")
    tensors = load_file(str(path), device=str(next(model.parameters()).device))
    if cfg.model.depth_input and not stored.model.depth_input:  # a depth plane more: its first-layer weights start at zero
        for name in ("goal_encoder.conv1.weight", "obs_encoder.conv1.weight"):
            w = tensors[name]
            tensors[name] = torch.cat([w, w.new_zeros(w.shape[0], 1, *w.shape[2:])], dim=1)
    missing, unexpected = model.load_state_dict(tensors, strict=False)
    if unexpected or set(missing) - may_miss:
        raise CheckpointError(f"cannot start from {path}: its weights do not fit this model (missing {missing[:3]}, "
                              f"unexpected {unexpected[:3]}): use the checkpoint's own model settings")


def _restore(stem: Path, model, opt, sched, cfg: PixnavConfig):
    import torch
    from safetensors.torch import load_file

    weights, state_path = stem.with_name("last.safetensors"), stem.with_name("last.optim.pt")
    if not weights.is_file() or not state_path.is_file():
        raise CheckpointError(f"cannot resume: {stem_of(weights)}.safetensors/.optim.pt missing; drop --resume to start anew")
    stored, _ = read_header(weights)
    if stored.model != cfg.model:
        raise CheckpointError(f"cannot resume {weights}: its model config differs from this run's; resume without model flags")
    try:
        model.load_state_dict(load_file(str(weights), device=str(next(model.parameters()).device)))
    except Exception as exc:  # noqa: BLE001 - a header that reads but a body cut short
        raise CheckpointError(f"cannot resume: {weights} is damaged ({exc.__class__.__name__}); start over with --force") from None
    start_over = "restore it from a copy, or start over with --force (or train.init_from=... to keep the weights)"
    try:
        state = torch.load(state_path, map_location="cpu", weights_only=True)  # tensors and numbers only: no code runs
        step, best = int(state["step"]), float(state["best"])
    except Exception as exc:  # noqa: BLE001 - truncated, foreign or garbage files raise many types
        raise CheckpointError(f"cannot resume: {state_path} is damaged or not a pixnav training state "
                              f"({exc.__class__.__name__}); {start_over}") from None
    try:
        if "model" in state:  # the weights of the same step: a kill between the two saves cannot mix steps
            model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
    except (ValueError, KeyError, RuntimeError) as exc:
        raise CheckpointError(f"cannot resume: {state_path} is the training state of another model "
                              f"({str(exc).splitlines()[0][:80]}); {start_over}") from None
    torch.set_rng_state(state["torch_rng"])
    if state["cuda_rng"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda_rng"])
    return step, best, state.get("train_metrics", {})


def _summarise(window: list[dict], dt: float, wait: float, step: int, lr: float, world: int) -> dict:
    frames = sum(m["frames"] for m in window)
    keys = [k for k in window[0] if k not in ("frames", "episodes")]
    avg = {k: sum(m[k] * m["frames"] for m in window) / max(1, frames) for k in keys}
    episodes = sum(m["episodes"] for m in window)
    return {"step": step, "split": "train"} | avg | {
        "lr": lr,
        "samples_per_s": episodes * world / dt,
        "frames_per_s": frames * world / dt,
        "data_wait_frac": wait / dt,
        "time": time.time(),
    }


def _truncate_log(path: Path, step: int) -> None:
    """Drop lines logged after the checkpoint we resume from, so the log reads like one uninterrupted run."""
    if path.exists():
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= step]
        path.write_text("".join(ln + "\n" for ln in lines))

