#!/usr/bin/env python
"""Issue #30's check of `pixnav plan IMAGE --target bed` with no model server, on rendered test-house views.

    scripts/plan_check.py FRAMES [--with 10] [--without 3] [--target bed] [--out plan-check.json] [--segmenter F]
FRAMES is a test frame set written by `make perception` (perception-out/frames-test). The first views in
which the target covers at least 400 pixels are saved as PNGs and planned on, as a user would: the pixel
must lie on the target's true mask. Views without the target must exit 0 with an exploration pixel.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")


def plan(image: Path, target: str, segmenter: str = "") -> tuple[int, dict]:
    from typer.testing import CliRunner

    from pixnav_cli.cli.main import app

    sets = ["--set", f"planner.segmenter={segmenter}"] if segmenter else []
    res = CliRunner().invoke(app, [*sets, "plan", str(image), "--target", target, "--json"])
    return res.exit_code, (json.loads(res.stdout[res.stdout.index("{"):]) if res.exit_code == 0 else {})


def main() -> None:
    import cv2
    import numpy as np

    from pixnav_cli.segmentation.frames import load_frame_set
    from pixnav_cli.segmentation.metrics import DETECT_PIXELS
    from pixnav_cli.sim.semantics import category_id

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames", type=Path)
    ap.add_argument("--with", dest="n_with", type=int, default=10)
    ap.add_argument("--without", type=int, default=3)
    ap.add_argument("--target", default="bed")
    ap.add_argument("--out", type=Path, default=Path("plan-check.json"))
    ap.add_argument("--segmenter", default="", help="another segmenter than the shipped one (planner.segmenter)")
    args = ap.parse_args()
    rgb, label, meta = load_frame_set(args.frames)
    cid = category_id(args.target)
    area = (label == cid).reshape(len(label), -1).sum(1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for want, indices in (("with", np.flatnonzero(area >= DETECT_PIXELS)[: args.n_with]),
                              ("without", np.flatnonzero(area == 0)[: args.without])):
            for i in indices:
                image = Path(tmp) / f"view-{i}.png"
                cv2.imwrite(str(image), rgb[i][:, :, ::-1])
                code, result = plan(image, args.target, args.segmenter)
                goal, decision = result.get("goal") or {}, result.get("decision") or {}
                x, y = goal.get("pixel") or (-1, -1)
                on_target = bool(0 <= y < label.shape[1] and 0 <= x < label.shape[2] and label[i, y, x] == cid)
                rows.append({"frame": int(i), "target_pixels": int(area[i]), "case": want, "exit": code,
                             "in_sight": decision.get("target_in_sight"), "pixel": [x, y], "on_target_mask": on_target,
                             "query": goal.get("query")})
    with_rows = [r for r in rows if r["case"] == "with"]
    without_rows = [r for r in rows if r["case"] == "without"]
    summary = {"frames": str(args.frames), "split": meta["split"], "target": args.target, "segmenter": args.segmenter or "shipped",
               "with_target": {"views": len(with_rows), "exit_0": sum(r["exit"] == 0 for r in with_rows),
                               "in_sight": sum(bool(r["in_sight"]) for r in with_rows),
                               "pixel_on_target_mask": sum(r["on_target_mask"] for r in with_rows)},
               "without_target": {"views": len(without_rows), "exit_0": sum(r["exit"] == 0 for r in without_rows),
                                  "said_not_in_sight": sum(r["in_sight"] is False for r in without_rows),
                                  "floor_pixel": sum(r["query"] == "floor" for r in without_rows)},
               "views": rows}
    args.out.write_text(json.dumps(summary, indent=1))
    print(json.dumps({k: v for k, v in summary.items() if k != "views"}))


if __name__ == "__main__":
    main()
