"""Depth for training from stores that hold none (issue #29's levers, not in the paper): each stored pose is
rendered again, with its episode's own camera (height and FOV from the store's meta), in its scene.

- `depth_labels`, coarse depth as an auxiliary target (Mirowski et al., arXiv 1611.03673): the observation
  encoder's stride-8 map predicts each frame's log depth (`DepthHead`, `model.depth_head`). Rendered at
  RENDER_SIZE and area-averaged in log space to LABEL_SIZE; the policy's input stays RGB.
- `depth_frames`, depth as an input (`model.depth_input`, the `pretrained-rgbd` lever): each frame's depth
  at the camera's resolution, reduced to the model's input size exactly as the model reduces a full frame
  (`PixNavPolicy.depth_plane`), kept as float16 metres.

Rendering a store takes minutes (one scene build per house; 400 frames/s at 32x24 on one core here with the
builds), so each result is kept in a cache file keyed by the store's name, episode count, frame count and
what was rendered; a cache that does not match is rendered again, never read.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np

from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.interrupts import write_bytes_atomically
from pixnav_cli.policy.model import DEPTH_MAX_M, DEPTH_MIN_M, resize_planes
from pixnav_cli.sim.camera import AgentPose

#: (width, height) labels are rendered at: every 4x4 block of a 32x24 render is a 8x6 cell, every 2x2 a 16x12 one
RENDER_SIZE = (32, 24)
#: (height, width) of the stored labels; the loss pools them to the encoder map's size
LABEL_SIZE = (12, 16)
FORMAT = "pixnav-depth-1"


def log_depth_grid(depth_m: np.ndarray, size: tuple[int, int] = LABEL_SIZE) -> np.ndarray:
    """(H, W) metric z-depth -> (h, w) float32 mean log-metres over each block (H, W multiples of h, w)."""
    H, W = depth_m.shape
    h, w = size
    logd = np.log(np.clip(depth_m, DEPTH_MIN_M, DEPTH_MAX_M)).astype(np.float32)
    return logd.reshape(h, H // h, w, W // w).mean(axis=(1, 3))


def render_depth(path: str | Path, ends: np.ndarray, pose: np.ndarray, camera: np.ndarray, rows: np.ndarray,
                 size: tuple[int, int], reduce, out_shape: tuple[int, ...]) -> np.ndarray:
    """(N, *out_shape) float16: for each store row of `rows`, `reduce` of the z-depth (metres) rendered at `size`
    (width, height) at its stored pose (x, y, yaw, pitch) in its episode's scene (rebuilt from the store's config
    and house index) with its episode's camera (`camera` (E, 2): height in metres, horizontal FOV in degrees). An
    episode from no known scene (house index -1: a robot's store) is refused: there is no geometry to render."""
    from pixnav_cli.errors import InputError
    from pixnav_cli.sim.render_ray import renderer_for
    from pixnav_cli.sim.scenes import load_scene

    store = TrajectoryStore.open(path)
    cfg, houses = store.config, store.meta("house_index")[: len(ends)]
    if np.any(houses < 0):
        raise InputError(f"{path} holds episodes from no known scene (a robot's store): depth labels need simulated "
                         "episodes; train with model.depth_head=false on it, or leave it out of --data")
    rows = np.asarray(rows)
    episode = np.searchsorted(ends, rows, side="right")  # (N,) the episode of each row
    out = np.empty((len(rows), *out_shape), np.float16)
    W, H = size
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
            out[i] = reduce(obs.depth)
    finally:
        if renderer is not None:
            renderer.close()
    return out


def _cached(ds, cache_dir: str | Path | None, kind: str, shape: tuple[int, ...], render, log) -> np.ndarray:
    """(frames of `ds`, *shape) float16 from `cache_dir` when a cache of this `kind` matches, else `render(rows)`
    (written there, atomically)."""
    rows = ds.first_step_rows()
    text = f"{FORMAT} {kind} {shape} {ds.path} {ds.num_episodes} {int(ds.ends[-1]) if ds.num_episodes else 0} {ds.max_steps}"
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    cache = None if cache_dir is None else Path(cache_dir) / f"depth-{kind}-{Path(str(ds.path)).name}-{key}.npy"
    if cache is not None and cache.exists():
        try:
            got = np.load(cache, allow_pickle=False)
            if got.shape == (len(rows), *shape) and got.dtype == np.float16:
                return got
        except (OSError, ValueError):
            pass
        if log:
            log(f"{cache} does not match {ds.path}: rendering its depth again")
    if log:
        doing = "estimating" if kind.startswith("estimated") else "rendering"  # policy.monodepth's planes are computed
        log(f"{doing} depth ({kind}) for {len(rows):,} frames of {ds.path} (cached in {cache_dir})")
    got = render(rows)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.save(buf, got, allow_pickle=False)
        write_bytes_atomically(cache, buf.getvalue())
    return got


def render_depth_labels(path, ends, pose, camera, rows) -> np.ndarray:
    """(N, *LABEL_SIZE) float16 log-metres of the store rows `rows` (`render_depth`)."""
    return render_depth(path, ends, pose, camera, rows, RENDER_SIZE, log_depth_grid, LABEL_SIZE)


def depth_labels(ds, cache_dir: str | Path | None, log=None) -> np.ndarray:
    """(frames of `ds`, *LABEL_SIZE) float16 log-metres, model.depth_head's labels, for every frame `ds[i]`
    returns, in store order (cached in `cache_dir`)."""
    return _cached(ds, cache_dir, "labels", LABEL_SIZE, lambda rows: render_depth_labels(ds.path, ds.ends, ds.pose, ds.camera, rows), log)


def small_depth(depth_m: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) metres -> (h, w) metres: the model's own reduction of a depth frame (log, resize), back in metres, so
    the model given it at its input size sees what it sees given the full frame."""
    import torch

    x = torch.log(torch.from_numpy(np.ascontiguousarray(depth_m, np.float32)).clamp(DEPTH_MIN_M, DEPTH_MAX_M))[None, None]
    return torch.exp(resize_planes(x, size))[0, 0].numpy()


def depth_frames(ds, size: tuple[int, int], cache_dir: str | Path | None, log=None) -> np.ndarray:
    """(frames of `ds`, *size) float16 metres, model.depth_input's planes at the model's input size (h, w), for
    every frame `ds[i]` returns, in store order: rendered at the store camera's resolution, then `small_depth`."""
    def render(rows):
        return render_depth(ds.path, ds.ends, ds.pose, ds.camera, rows, (ds.width, ds.height),
                            lambda d: small_depth(d, size), tuple(size))

    return _cached(ds, cache_dir, "input", tuple(size), render, log)
