#!/usr/bin/env python
"""Build the learned perception (`make perception`): frames from train, val and test houses, then training.

    scripts/perception.py [OUT]          # default perception-out/
Resumable: rerun it and finished stages are skipped, a killed stage goes on where it stopped (frame
shards, training checkpoints). One thread per process. At the end OUT/test-report.json scores
OUT/train/best.safetensors on the test frames (never used to choose anything).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from pixnav_cli.config import load_config  # noqa: E402
from pixnav_cli.segmentation.frames import load_frame_set, render_frame_set  # noqa: E402
from pixnav_cli.segmentation.model import read_segmenter  # noqa: E402
from pixnav_cli.segmentation.train import score, train_segmenter  # noqa: E402

TRAIN_FRAMES = int(os.environ.get("PERCEPTION_TRAIN_FRAMES", 12000))
#: how many train houses the frames come from (empty: gen.houses, 200)
TRAIN_HOUSES = os.environ.get("PERCEPTION_TRAIN_HOUSES", "")
VAL_FRAMES = int(os.environ.get("PERCEPTION_VAL_FRAMES", 800))
TEST_FRAMES = int(os.environ.get("PERCEPTION_TEST_FRAMES", 2000))
STEPS = int(os.environ.get("PERCEPTION_STEPS", 10000))
LR = float(os.environ.get("PERCEPTION_LR", 3e-3))
#: a segmenter to start from (a fine-tune with a new schedule), e.g. the shipped one; empty: from scratch
INIT = os.environ.get("PERCEPTION_INIT", "")
#: the network's input size, WIDTHxHEIGHT (80x60 by default: a quarter of the cost of the camera's 160x120)
SIZE = tuple(int(v) for v in os.environ.get("PERCEPTION_SIZE", "80x60").split("x"))


def main(out: Path) -> None:
    import torch

    torch.set_num_threads(1)
    cfg = load_config()
    for split, frames, houses in (("train", TRAIN_FRAMES, int(TRAIN_HOUSES or cfg.gen.houses)), ("val", VAL_FRAMES, 50), ("test", TEST_FRAMES, 50)):
        print(f"== frames: {split}, {frames} from {houses} houses", flush=True)
        render_frame_set(cfg, out / f"frames-{split}", split, frames, houses,
                         progress=lambda k, n: print(f"  shard {k}/{n}", flush=True))
    print(f"== train: {STEPS} steps", flush=True)
    best = train_segmenter(out / "frames-train", out / "frames-val", out / "train", steps=STEPS, lr=LR,
                            init=INIT or None, input_size=SIZE, log=lambda s: print(s, flush=True))
    model, meta = read_segmenter(best)
    rgb, label, fmeta = load_frame_set(out / "frames-test")
    report = {"segmenter": str(best), "trained": {k: v for k, v in meta.items() if k != "val"}, "best_val": meta["val"],
              "test_frames": len(rgb), "test_split": fmeta["split"], "test": score(model, rgb, label)}
    (out / "test-report.json").write_text(json.dumps(report, indent=1))
    print(json.dumps({"test_miou_objectnav": report["test"]["miou_objectnav"]}), flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "perception-out"))
