#!/usr/bin/env python
"""What a perfect depth estimator would give the map walk (a diagnostic for issue #29; not in the paper):
`heuristic-map` on the rendered depth reduced to an estimator's size and back, the way the estimator's labels are
made (`policy.depth.small_depth`: log depth, antialiased bilinear), so a frame is as sharp as a flawless estimator
at that size could make it, and no sharper.

    scripts/map-depth-ceiling.py --size 64x48 [--estimated-limits] -- [PIXNAV ARGS ...]
    scripts/map-depth-ceiling.py --size 64x48 --estimated-limits -- --set eval.split=train \\
        eval --seed 11 --policy heuristic-map --episodes 200 --report ceiling-64.json

--estimated-limits maps as for an estimated depth (mapwalk.map_limits) instead of the camera's. It runs one
worker (the change lives in this process). The report's policy block says neither: it is a diagnostic, keep its
reports apart. One torch thread (OMP_NUM_THREADS=1 unless set).
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> int:
    from pixnav_cli.cli.main import main as pixnav
    from pixnav_cli.policy import baselines, mapwalk
    from pixnav_cli.policy.depth import small_depth

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", required=True, help="WxH: the estimator's size, e.g. 64x48 (the policy's input)")
    ap.add_argument("--estimated-limits", action="store_true")
    ap.add_argument("pixnav_args", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size {args.size!r} is not WxH: give it as 64x48")
    measured = baselines.HeuristicDepthPolicy._depth

    def reduced(self, rgb, depth):
        d = measured(self, rgb, depth)
        return small_depth(small_depth(d, (h, w)), d.shape)

    baselines.HeuristicDepthPolicy._depth = reduced
    if args.estimated_limits:
        baselines.HeuristicMapPolicy._map_limits = lambda self: mapwalk.map_limits(estimated=True)
    rest = args.pixnav_args[1:] if args.pixnav_args[:1] == ["--"] else args.pixnav_args
    if {"--workers", "-j"} & set(rest):
        ap.error("leave out --workers: the reduced depth lives in this process, so it runs one worker")
    sys.argv = ["pixnav", "--set", "eval.workers=1", *rest]
    return pixnav()


if __name__ == "__main__":
    sys.exit(main())
