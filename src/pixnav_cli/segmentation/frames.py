"""Labelled frames for the segmentation network, rendered from a split's houses with the camera randomised.

A frame set is a folder of shards, `shard-00000.npz` ... each holding `rgb` (N, H, W, 3) uint8 and `label`
(N, H, W) uint8 with the classes of `model.CLASSES`: 0 walls, ceiling and everything else of the
structure, 1-16 the object categories (their semantic ids), 17 the floor (the structure pixels on the floor
plane, `planner.panorama.floor_mask`). `frames.json` records what made it. Shard k is a pure function of
(split, seed, k): a killed run resumes at the first missing shard (each is written atomically) and
produces the same frames as an uninterrupted one; a folder made with other settings is refused.

Camera per frame: height, horizontal FOV and pitch drawn uniformly from `HEIGHT_RANGE_M`, `HFOV_RANGE_DEG`
and `PITCH_RANGE_DEG` (the policy recipe's ranges, and the pitches the agent looks with); pose: a uniform
navigable point and heading. Each shard visits `HOUSES_PER_SHARD` houses of the split.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically

FORMAT = "pixnav-seg-frames"
VERSION = 1
FLOOR_CLASS = 17
SHARD_FRAMES = 200
HOUSES_PER_SHARD = 4
HEIGHT_RANGE_M = (0.4, 1.3)
HFOV_RANGE_DEG = (60.0, 100.0)
PITCH_RANGE_DEG = (-30.0, 15.0)


def label_image(obs, camera, pitch_rad: float) -> np.ndarray:
    """(H, W) uint8 classes of one observation: semantic ids, with the floor as FLOOR_CLASS."""
    from pixnav_cli.sim.floor import floor_mask

    label = obs.semantic.astype(np.uint8).copy()
    label[floor_mask(obs.depth, obs.semantic, camera, pitch_rad)] = FLOOR_CLASS
    return label


def shard_frames(cfg, split: str, houses: int, seed: int, k: int, count: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shard k: `count` frames (default SHARD_FRAMES; rgb, label) from HOUSES_PER_SHARD of the first `houses`
    houses of `split`."""
    count = count or SHARD_FRAMES
    from pixnav_cli.sim.camera import AgentPose
    from pixnav_cli.sim.scenes import load_scene
    from pixnav_cli.sim.world import World

    rng = np.random.default_rng([seed, k, 41])
    rgbs, labels = [], []
    per_house = -(-count // HOUSES_PER_SHARD)
    for _ in range(HOUSES_PER_SHARD):
        index = int(rng.integers(houses))
        with World(load_scene(cfg, split, index), cfg) as world:
            for _ in range(min(per_house, count - len(rgbs))):
                camera = cfg.camera.model_copy(update={"height_m": float(rng.uniform(*HEIGHT_RANGE_M)),
                                                       "hfov_deg": float(rng.uniform(*HFOV_RANGE_DEG))})
                world.set_camera(camera)
                x, y = world.navgrid.sample(rng)
                pitch = math.radians(float(rng.uniform(*PITCH_RANGE_DEG)))
                obs = world.render(semantic=True, pose=AgentPose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)), pitch))
                rgbs.append(obs.rgb)
                labels.append(label_image(obs, camera, pitch))
    return np.stack(rgbs), np.stack(labels)


def settings(cfg, split: str, houses: int, seed: int, shards: int) -> dict:
    return {"format": FORMAT, "version": VERSION, "split": split, "houses": houses, "seed": seed, "shards": shards,
            "shard_frames": SHARD_FRAMES, "size": [cfg.camera.width, cfg.camera.height],
            "scene": cfg.scene.model_dump(mode="json"), "height_range_m": list(HEIGHT_RANGE_M),
            "hfov_range_deg": list(HFOV_RANGE_DEG), "pitch_range_deg": list(PITCH_RANGE_DEG)}


def check_frame_dir(out: Path, want: dict) -> None:
    """Refuse a folder that is not a frame set, or one made with other settings (its shards would mix)."""
    meta = out / "frames.json"
    if not meta.exists():
        if any(out.iterdir()):
            raise InputError(f"{out} is not empty and holds no frames.json: give a new folder for the frames")
        return
    try:
        have = json.loads(meta.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{meta} is damaged ({exc}): delete the folder and render again") from None
    if have.get("format") != FORMAT:
        raise InputError(f"{out} is not a frame set ({meta} says {have.get('format')!r}): give a new folder")
    diff = [k for k in want if k != "shards" and have.get(k) != want[k]]
    if diff:
        raise InputError(f"{out} was rendered with other settings ({', '.join(diff)}): give a new folder, or the same settings")


def render_frame_set(cfg, out: str | Path, split: str, frames: int, houses: int, seed: int = 0, progress=None) -> Path:
    """Render `frames` frames (rounded up to whole shards) from the first `houses` houses of `split` into
    `out`, resuming where a killed run stopped. More frames later extends the set with new shards."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shards = -(-frames // SHARD_FRAMES)
    want = settings(cfg, split, houses, seed, shards)
    check_frame_dir(out, want)
    write_bytes_atomically(out / "frames.json", json.dumps(want, indent=1))
    for k in range(shards):
        path = out / f"shard-{k:05d}.npz"
        if not path.exists():
            rgb, label = shard_frames(cfg, split, houses, seed, k)
            buf = io.BytesIO()
            np.savez_compressed(buf, rgb=rgb, label=label)
            replace_atomically(path, lambda tmp, data=buf.getvalue(): tmp.write_bytes(data), f"frame shard {path}")
        if progress is not None:
            progress(k + 1, shards)
    return out


def load_frame_set(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict]:
    """All frames of a set: (rgb (N, H, W, 3), label (N, H, W), frames.json)."""
    path = Path(path)
    meta_path = path / "frames.json"
    if not meta_path.exists():
        raise InputError(f"{path} is not a frame set (no frames.json): render one with scripts/perception.sh")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != FORMAT:
        raise InputError(f"{path} is not a frame set ({meta.get('format')!r}): render one with scripts/perception.sh")
    rgbs, labels = [], []
    for k in range(meta["shards"]):
        shard = path / f"shard-{k:05d}.npz"
        if not shard.exists():
            raise InputError(f"{path} is incomplete ({shard.name} missing): render again with the same command to finish it")
        try:
            with np.load(shard) as data:
                rgbs.append(data["rgb"])
                labels.append(data["label"])
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"{shard} is damaged ({exc}): delete it and render again to remake it") from None
    return np.concatenate(rgbs), np.concatenate(labels), meta
