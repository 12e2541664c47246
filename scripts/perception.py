#!/usr/bin/env python
"""Build the learned perception (`make perception`): labelled frames from train, val and test houses, then the
training stages of the shipped segmenter, each starting from the one before it.

    scripts/perception.py [OUT]          # default perception-out/; OUT/best.safetensors is the result
Resumable: rerun it and finished stages are skipped, a killed stage goes on where it stopped (frame shards,
training checkpoints). The big frame set renders in a second process while the first stages train on one
thread; the last stage, alone on the machine, trains on two. At the end OUT/test-report.json scores the result on the test frames (never used to
choose anything). PERCEPTION_SCALE=0.001 runs the same recipe at a thousandth of its size (a smoke test).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from pixnav_cli.config import load_config  # noqa: E402
from pixnav_cli.segmentation.frames import load_frame_set, render_frame_set  # noqa: E402
from pixnav_cli.segmentation.model import read_segmenter  # noqa: E402
from pixnav_cli.segmentation.train import score, train_segmenter  # noqa: E402

SCALE = float(os.environ.get("PERCEPTION_SCALE", 1))

#: frame sets: folder -> (split, frames, houses); frames are rounded up to whole shards of 200
FRAMES = {
    "frames-train": ("train", 12000, 200),
    "frames-train-big": ("train", 60000, 2000),  # ten times the houses: the first stages' test gap was houses
    "frames-val": ("val", 800, 50),
    "frames-test": ("test", 2000, 50),
}

#: the stages: (name, frame set, steps, peak lr, input size, torch threads); each stage after the first fine-tunes
#: the one before. The first two train on one core while the big frame set renders on the other; the last has
#: both (a 160x120 step of batch 16 takes 0.51 s on one core of this machine, 0.27 s on two).
STAGES = (
    ("base", "frames-train", 10000, 3e-3, (80, 60), 1),
    ("tune", "frames-train", 8000, 1.5e-3, (80, 60), 1),
    ("full", "frames-train-big", 12000, 1.5e-3, (160, 120), 2),
)


def render(out: Path, name: str) -> Path:
    import torch

    torch.set_num_threads(1)
    split, frames, houses = FRAMES[name]
    print(f"== frames: {name}, {frames} {split} frames from {houses} houses", flush=True)
    return render_frame_set(load_config(), out / name, split, max(1, round(frames * SCALE)), houses,
                            progress=lambda k, n: print(f"  {name} shard {k}/{n}", flush=True))


def main(out: Path) -> None:
    import torch

    torch.set_num_threads(1)
    t0 = time.time()
    for name in ("frames-val", "frames-test", "frames-train"):
        render(out, name)
    with ProcessPoolExecutor(1) as pool:
        big = pool.submit(render, out, "frames-train-big")  # the other core, while the first stages train
        init = None
        for stage, frames, steps, lr, size, threads in STAGES:
            if frames == "frames-train-big":
                big.result()
            torch.set_num_threads(threads)
            print(f"== stage {stage}: {steps} steps at {size[0]}x{size[1]} on {frames}, {threads} thread(s)", flush=True)
            steps = max(1, round(steps * SCALE))
            init = train_segmenter(out / frames, out / "frames-val", out / stage, steps=steps, lr=lr, init=init,
                                   input_size=size, eval_every=min(500, steps), log=lambda s: print(s, flush=True))
    shutil.copyfile(init, out / "best.safetensors")
    model, meta = read_segmenter(init)
    rgb, label, fmeta = load_frame_set(out / "frames-test")
    report = {"segmenter": str(init), "stages": [s[0] for s in STAGES], "trained": {k: v for k, v in meta.items() if k != "val"},
              "best_val": meta["val"], "test_frames": len(rgb), "test_split": fmeta["split"], "test": score(model, rgb, label),
              "wall_s_this_run": round(time.time() - t0, 1)}
    (out / "test-report.json").write_text(json.dumps(report, indent=1))
    print(json.dumps({"test_miou_objectnav": report["test"]["miou_objectnav"]}), flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "perception-out"))
