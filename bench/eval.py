"""Evaluation speed per policy, on the same episodes, in one run.

    .venv/bin/python bench/eval.py [--episodes 6] [--presets tiny small paper] [--set key=value ...]

Prints for each policy: episodes/s, policy steps/s and ms per step (episode sampling included), the
speedup baselines get from not rendering frames they never look at (the heuristic run once with and once
without rendering), and the projected wall time of the full protocol (500 episodes per level, 2 levels)
with one worker. Learned policies are untrained checkpoints of each preset: the speed of a step does not
depend on the weights, though the episode lengths do (so compare ms per step, not episodes/s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from pixnav_cli.config import load_config, with_overrides  # noqa: E402
from pixnav_cli.evaluation.evaluate import evaluate  # noqa: E402
from pixnav_cli.policy import baselines  # noqa: E402

FULL_EPISODES = 1000  # 500 per level, 2 levels


def untrained_checkpoint(cfg, preset: str, folder: Path) -> Path:
    import torch

    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    torch.manual_seed(0)
    c = with_overrides(cfg, **{"model.preset": preset})
    return save_checkpoint(folder / preset, PixNavPolicy(PixNavSizes.from_section(c.model)), c, {"step": 0})


def measure(cfg, name: str, label: str | None = None) -> dict:
    t0 = time.perf_counter()
    report = evaluate(cfg, name)
    dt = time.perf_counter() - t0
    rows = [r for r in report["episodes"] if r.get("sampled")]
    steps = sum(r["steps"] for r in rows)
    return {"policy": label or name, "episodes": len(rows), "steps": steps, "s": dt,
            "ep_s": len(rows) / dt, "steps_s": steps / dt, "ms_step": 1000 * dt / max(steps, 1),
            "sr": sum(r["success"] for r in rows) / max(len(rows), 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6, help="episodes per level")
    ap.add_argument("--presets", nargs="*", default=["tiny", "small"], help="model presets to time (paper is slow on a CPU)")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="config override key=value")
    args = ap.parse_args()
    cfg = load_config(sets=[*args.sets, f"eval.episodes={args.episodes}", "eval.workers=1"])
    results = []
    for name in ("expert", "random", "heuristic"):
        results.append(measure(cfg, name))
    baselines.HeuristicPolicy.uses_frames = True  # what every step would cost if baselines rendered
    results.append(measure(cfg, "heuristic", "heuristic (rendering)"))
    baselines.HeuristicPolicy.uses_frames = False
    with tempfile.TemporaryDirectory() as tmp:
        for preset in args.presets:
            results.append(measure(cfg, str(untrained_checkpoint(cfg, preset, Path(tmp))), f"{preset} (untrained)"))
    print(f"{'policy':24} {'episodes':>8} {'steps':>6} {'ep/s':>6} {'steps/s':>8} {'ms/step':>8} {'SR':>5} {'full eval':>10}")
    for r in results:
        full_min = FULL_EPISODES / r["ep_s"] / 60
        print(f"{r['policy']:24} {r['episodes']:8d} {r['steps']:6d} {r['ep_s']:6.2f} {r['steps_s']:8.1f} "
              f"{r['ms_step']:8.1f} {r['sr']:5.2f} {full_min:8.1f} min")
    plain = next(r for r in results if r["policy"] == "heuristic")
    rendered = next(r for r in results if r["policy"] == "heuristic (rendering)")
    print(f"skipping unseen frames: heuristic {rendered['ms_step'] / plain['ms_step']:.1f}x faster per step "
          f"(same actions: SR {plain['sr']:.2f} vs {rendered['sr']:.2f})")


if __name__ == "__main__":
    main()
