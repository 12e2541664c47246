#!/usr/bin/env python
"""Issue #29's step-index shortcut check: is a policy's Stop keyed to the step number?

    scripts/stop-steps.py POLICY_REPORT EXPERT_REPORT OUT_STEM

Both reports must score the same episodes (`pixnav eval` with the same split, seed and episodes per level;
checked by house and start geodesic). For every episode the policy ended with its own Stop, it pairs the
step of that Stop with the expert's episode length. With absolute positions and mostly short training
episodes, a model that keys Stop to the step number stops at about the same step whatever the episode asks
for: its Stop steps then barely follow the expert's (a low correlation), and its wrong Stops sit at typical
expert lengths. Writes OUT_STEM.json (the numbers) and OUT_STEM.png (Stop step against the expert's, green
for success, red for a wrong Stop; one panel per level).
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import numpy as np


def load(path: str) -> dict:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return json.load(f)


def pairs(policy: dict, expert: dict) -> dict[str, list[tuple[int, int, bool]]]:
    """level -> [(expert steps, policy Stop step, success)] for the episodes the policy ended with a Stop."""
    key = lambda e: (e["level"], e["index"])  # noqa: E731
    ex = {key(e): e for e in expert["episodes"]}
    out: dict[str, list] = {}
    for e in policy["episodes"]:
        x = ex.get(key(e))
        if x is None or x["house_index"] != e["house_index"] or abs(x["geodesic_m"] - e["geodesic_m"]) > 1e-6:
            sys.exit(f"error: episode {key(e)} differs between the reports: evaluate both with the same split, seed and -n")
        if e["stopped"] and not e.get("forced_stop"):
            out.setdefault(e["level"], []).append((int(x["steps"]), int(e["steps"]), bool(e["success"])))
    return out


def summary(rows: list[tuple[int, int, bool]]) -> dict:
    a = np.array(rows, float)
    ex, st, ok = a[:, 0], a[:, 1], a[:, 2].astype(bool)

    def r(x, y):
        return float(np.corrcoef(x, y)[0, 1]) if len(x) > 2 and x.std() > 0 and y.std() > 0 else None

    return {"stops": len(rows), "correct": int(ok.sum()), "wrong": int((~ok).sum()),
            "corr_all": r(ex, st), "corr_correct": r(ex[ok], st[ok]), "corr_wrong": r(ex[~ok], st[~ok]),
            "median_stop_step_wrong": float(np.median(st[~ok])) if (~ok).any() else None,
            "median_expert_steps_wrong": float(np.median(ex[~ok])) if (~ok).any() else None,
            "median_stop_step_correct": float(np.median(st[ok])) if ok.any() else None,
            "median_expert_steps_correct": float(np.median(ex[ok])) if ok.any() else None,
            "wrong_stop_minus_expert_median": float(np.median(st[~ok] - ex[~ok])) if (~ok).any() else None}


def picture(by_level: dict, path: Path, top: int = 64) -> None:
    import cv2

    S, M = 360, 44
    panels = []
    for level, rows in by_level.items():
        img = np.full((S + 2 * M, S + 2 * M, 3), 255, np.uint8)
        to = lambda v: int(M + v / top * S)  # noqa: E731
        cv2.line(img, (M, M + S), (M + S, M), (200, 200, 200), 1)  # policy Stop step = expert steps
        cv2.rectangle(img, (M, M), (M + S, M + S), (120, 120, 120), 1)
        for v in range(0, top + 1, 16):
            cv2.putText(img, str(v), (to(v) - 8, M + S + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 60, 60), 1)
            cv2.putText(img, str(v), (4, M + S - (to(v) - M) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 60, 60), 1)
        rng = np.random.default_rng(0)
        for ex, st, ok in rows:
            jx, jy = rng.uniform(-0.3, 0.3, 2)
            cv2.circle(img, (to(ex + jx), M + S - (to(st + jy) - M)), 3, (60, 170, 60) if ok else (50, 50, 220), -1)
        cv2.putText(img, f"{level} m: policy Stop step (y) vs expert steps (x)", (M, M - 14), cv2.FONT_HERSHEY_SIMPLEX,
                    0.45, (0, 0, 0), 1)
        panels.append(img)
    cv2.imwrite(str(path), np.hstack(panels))


def main(argv: list[str]) -> None:
    if len(argv) != 3:
        sys.exit(__doc__.split("\n\n")[1])
    policy, expert = load(argv[0]), load(argv[1])
    by_level = pairs(policy, expert)
    out = {"policy": policy["policy"].get("name"), "policy_report": argv[0], "expert_report": argv[1],
           "protocol": policy["protocol"], "levels": {lv: summary(rows) for lv, rows in by_level.items()}}
    stem = Path(argv[2])
    stem.with_suffix(".json").write_text(json.dumps(out, indent=1))
    picture(by_level, stem.with_suffix(".png"))
    print(json.dumps(out["levels"], indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
