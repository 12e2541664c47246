#!/usr/bin/env python
"""Train a Stop module (issue #29's lever `model.runner.stop_module`, not in the paper; pixnav_cli.policy.stopper).

    scripts/stop_module.py OUT --train STORE [--train STORE ...] --val STORE [--steps 4000]
OUT/best.safetensors is the module (best val balanced accuracy); OUT/metrics.jsonl its curve. Resumable: rerun
the same command and a killed run goes on from OUT/last.pt. One thread (OMP_NUM_THREADS=1 unless set).
Use it: pixnav --set model.runner.stop_module=OUT/best.safetensors eval --policy pretrained
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> int:
    import torch

    from pixnav_cli.errors import PixnavError
    from pixnav_cli.policy.stopper import train_stop_module

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--train", action="append", required=True, help="a trajectory store (pixnav gen); repeat for several")
    ap.add_argument("--val", action="append", required=True, help="a val-split store")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--width", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    try:
        best = train_stop_module(args.train, args.val, args.out, steps=args.steps, batch=args.batch, lr=args.lr,
                                 width=args.width, seed=args.seed, log=lambda m: print(m, flush=True))
    except PixnavError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(best)
    return 0


if __name__ == "__main__":
    sys.exit(main())
