"""Coarse depth as an auxiliary target (issue #29's lever, not in the paper; Mirowski et al., arXiv 1611.03673).

The observation encoder's stride-8 map predicts each frame's log depth on a coarse grid (`DepthHead` in
`policy.model`, `model.depth_head`). Stores hold no depth, and need none: the labels are rendered again at
each stored pose with the episode's own camera (height and FOV from the store's meta), at RENDER_SIZE, and
area-averaged in log space to LABEL_SIZE. The policy's input stays RGB only; depth is a training signal.

Rendering labels for a store takes minutes (one scene build per house, then about 600 frames/s at 32x24 on
one core here), so `depth_labels` keeps them in a cache file keyed by the store's name, episode count and
frame count; a cache that does not match is rendered again, never read.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np

from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.interrupts import write_bytes_atomically
from pixnav_cli.sim.camera import AgentPose

#: (width, height) labels are rendered at: every 4x4 block of a 32x24 render is a 8x6 cell, every 2x2 a 16x12 one
RENDER_SIZE = (32, 24)
#: (height, width) of the stored labels; the loss pools them to the encoder map's size
LABEL_SIZE = (12, 16)
#: depth is clipped to this range (metres) before the log: nearer than the near plane or past the far one is not seen
MIN_M, MAX_M = 0.1, 20.0
FORMAT = "pixnav-depth-labels-1"


def log_depth_grid(depth_m: np.ndarray, size: tuple[int, int] = LABEL_SIZE) -> np.ndarray:
    """(H, W) metric z-depth -> (h, w) float32 mean log-metres over each block (H, W multiples of h, w)."""
    H, W = depth_m.shape
    h, w = size
    logd = np.log(np.clip(depth_m, MIN_M, MAX_M)).astype(np.float32)
    return logd.reshape(h, H // h, w, W // w).mean(axis=(1, 3))


def render_depth_labels(path: str | Path, ends: np.ndarray, pose: np.ndarray, camera: np.ndarray,
                        rows: np.ndarray | None = None, progress=None) -> np.ndarray:
    """(N, *LABEL_SIZE) float16 log-metres for the store rows `rows` (all rows when None): each rendered at its
    stored pose (x, y, yaw, pitch) in its episode's scene (rebuilt from the store's config and house index) with
    its episode's camera (`camera` (E, 2): height in metres, horizontal FOV in degrees). An episode from no known
    scene (house index -1: a robot's store) is refused: there is no geometry to render."""
    from pixnav_cli.errors import InputError
    from pixnav_cli.sim.render_ray import renderer_for
    from pixnav_cli.sim.scenes import load_scene

    store = TrajectoryStore.open(path)
    cfg, houses = store.config, store.meta("house_index")[: len(ends)]
    if np.any(houses < 0):
        raise InputError(f"{path} holds episodes from no known scene (a robot's store): depth labels need simulated "
                         "episodes; train with model.depth_head=false on it, or leave it out of --data")
    rows = np.arange(int(ends[-1]) if len(ends) else 0) if rows is None else np.asarray(rows)
    episode = np.searchsorted(ends, rows, side="right")  # (N,) the episode of each row
    out = np.empty((len(rows), *LABEL_SIZE), np.float16)
    W, H = RENDER_SIZE
    base_cam = cfg.camera.model_copy(update={"width": W, "height": H})
    cfg = cfg.model_copy(update={"camera": base_cam})
    renderer, built = None, None
    order = np.lexsort((rows, houses[episode]))  # one scene build per house
    try:
        for i in order:
            e = int(episode[i])
            h = int(houses[e])
            if h != built:
                if renderer is not None:
                    renderer.close()
                renderer, built, cam = renderer_for(load_scene(cfg, cfg.scene.split, h), cfg), h, None
            want = base_cam.model_copy(update={"height_m": float(camera[e, 0]), "hfov_deg": float(camera[e, 1])})
            if want != cam:
                renderer.set_camera(cfg.model_copy(update={"camera": want}))
                cam = want
            obs = renderer.render(AgentPose(*map(float, pose[rows[i]])), semantic=False)
            out[i] = log_depth_grid(obs.depth)
            if progress is not None:
                progress(1)
    finally:
        if renderer is not None:
            renderer.close()
    return out


def _key(ds) -> str:
    """What the labels of a dataset depend on: its store, how many episodes and frames, the label grid."""
    text = f"{FORMAT} {ds.path} {ds.num_episodes} {int(ds.ends[-1]) if ds.num_episodes else 0} {RENDER_SIZE} {LABEL_SIZE} {ds.max_steps}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def depth_labels(ds, cache_dir: str | Path | None, log=None) -> np.ndarray:
    """(frames of `ds`, *LABEL_SIZE) float16 labels for every frame `ds[i]` returns (each episode's first
    max_steps), in store order; read from `cache_dir` when a matching cache is there, else rendered (and
    written there, atomically)."""
    rows = np.concatenate([np.arange(s, s + n) for s, n in zip(ds.starts, ds.lengths, strict=True)]) if len(ds) else np.zeros(0, np.int64)
    cache = None if cache_dir is None else Path(cache_dir) / f"depth-{Path(str(ds.path)).name}-{_key(ds)}.npy"
    if cache is not None and cache.exists():
        try:
            labels = np.load(cache, allow_pickle=False)
            if labels.shape == (len(rows), *LABEL_SIZE) and labels.dtype == np.float16:
                return labels
        except (OSError, ValueError):
            pass
        if log:
            log(f"{cache} does not match {ds.path}: rendering its depth labels again")
    if log:
        log(f"rendering depth labels for {len(rows):,} frames of {ds.path} (model.depth_head; cached in {cache_dir})")
    labels = render_depth_labels(ds.path, ds.ends, ds.pose, ds.camera, rows)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.save(buf, labels, allow_pickle=False)
        write_bytes_atomically(cache, buf.getvalue())
    return labels
