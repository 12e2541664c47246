#!/usr/bin/env python
"""Train a depth estimator (issue #29's frozen-features lever `model.runner.depth_estimator`, not in the paper;
pixnav_cli.policy.monodepth) on the rendered depth of some stores.

    scripts/depth_estimator.py OUT --train STORE [--train STORE ...] --val STORE [--steps 6000]
OUT/best.safetensors is the estimator (lowest val |log error|); OUT/metrics.jsonl its curve; the stores' rendered
depth is cached in --depth-cache (default OUT/depth-labels; a training run's depth-labels folder works too).
Resumable: rerun the same command and a killed run goes on from OUT/last.pt. One thread (OMP_NUM_THREADS=1 unless set).
Use it with a model.depth_input checkpoint: pixnav --set model.runner.depth_estimator=OUT/best.safetensors eval --policy RUN
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> int:
    import torch

    from pixnav_cli.errors import PixnavError
    from pixnav_cli.policy.monodepth import train_depth_estimator

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--train", action="append", required=True, help="a trajectory store (pixnav gen); repeat for several")
    ap.add_argument("--val", action="append", required=True, help="a val-split store")
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--width", type=int, default=16)
    ap.add_argument("--size", type=int, nargs=2, default=(64, 48), metavar=("W", "H"),
                    help="the policy's input size (model.input_width, input_height)")
    ap.add_argument("--depth-cache", default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    try:
        best = train_depth_estimator(args.train, args.val, args.out, steps=args.steps, batch=args.batch, lr=args.lr,
                                     width=args.width, size=(args.size[1], args.size[0]), seed=args.seed,
                                     cache_dir=args.depth_cache, log=lambda m: print(m, flush=True))
    except PixnavError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(best)
    return 0


if __name__ == "__main__":
    sys.exit(main())
