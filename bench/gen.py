"""Generation speed against the physical limit (raw rendering), measured on the same houses in one run.

    .venv/bin/python bench/gen.py [--episodes 40] [--rounds 3] [--ray] [--set key=value ...]

Prints: raw render frames/s on the generator's houses, measured right before and right after each
generation run (its limit is the mean of the two); generation frames/s with 1 worker and the
ratio to the raw limit; with 2 workers and the speedup over 1; each also in steady state (between 20 % and
80 % of the episodes: without the start-up and the last block, which a short run pays in full and a long
one once); with 2 workers, the CPU the parent process spends collecting, compressing and writing; bytes per
frame on disk; and the projected wall time of `pixnav gen --episodes 100000` on this
machine (the start-up once, then the steady 2-worker rate). With --ray: generation on a
local Ray cluster of this machine's cores against the local executor with as many workers (the
overhead of the Ray executor; the issue's limit is 10 %), and a check that both stores are identical.
With --rounds N the whole measurement repeats N times and the medians are printed.

    .venv/bin/python bench/gen.py --against REV [--rounds 2] [--episodes 400] [--set key=value ...]

compares the working tree with the code of git revision REV: rounds of the two alternate (REV first), each
in a fresh process measuring its own raw-render limit, and the ratios of every round are printed side by
side with their medians. On this VM the speed of the same code moves by 10 % between minutes, so a change
shows only in alternating runs like these. REV is checked out in a temporary git worktree, removed after.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# --src DIR (used by --against): measure the pixnav_cli under DIR instead of this tree's
_SRC = next((sys.argv[i + 1] for i, a in enumerate(sys.argv[:-1]) if a == "--src"), str(REPO / "src"))
sys.path.insert(0, _SRC)

from pixnav_cli.config import load_config  # noqa: E402
from pixnav_cli.data.generate import generate, house_index_for_block  # noqa: E402
from pixnav_cli.data.store import TrajectoryStore  # noqa: E402
from pixnav_cli.sim.camera import AgentPose  # noqa: E402
from pixnav_cli.sim.house import generate_house  # noqa: E402
from pixnav_cli.sim.world import World  # noqa: E402


def raw_render_fps(cfg, blocks: int, frames: int = 150) -> float:
    """Frames/s of world.render(semantic=False) at random navigable poses in the generator's first houses."""
    total_t, total_n = 0.0, 0
    rng = np.random.default_rng(0)
    for b in range(blocks):
        house = generate_house(cfg.scene.split, house_index_for_block(cfg, b), cfg.scene)
        with World(house, cfg) as world:
            poses = [AgentPose(*world.navgrid.sample(rng), float(rng.uniform(-math.pi, math.pi)), 0.0) for _ in range(frames)]
            world.reset(poses[0])
            world.render(semantic=False)
            t0 = time.perf_counter()
            for p in poses:
                world.reset(p)
                world.render(semantic=False)
            total_t += time.perf_counter() - t0
            total_n += frames
    return total_n / total_t


def _raw_worker(args) -> float:
    cfg_json, blocks = args
    from pixnav_cli.config import PixnavConfig

    return raw_render_fps(PixnavConfig.model_validate_json(cfg_json), blocks)


def raw_render_fps_concurrent(cfg, blocks: int, processes: int) -> float:
    """Total raw render frames/s of `processes` renderers running at once (the real multi-core limit:
    on small VMs cores share caches and memory bandwidth, so this is less than processes x one core)."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(processes) as pool:
        return sum(pool.map(_raw_worker, [(cfg.model_dump_json(), blocks)] * processes))


def steady_fps(events: list[tuple[float, int, int]], episodes: int, lo: float = 0.2, hi: float = 0.8) -> float:
    """Frames/s between the progress events at `lo` and `hi` of the episodes: the rate of a long run, without
    the start (spawning workers, filling the pipeline with the first blocks) and the end (the last block of
    one worker while the other has none left), which a short run pays in full and `--episodes 100000` once."""
    def at(frac: float) -> tuple[float, int]:
        return next((t, f) for t, f, e in events if e >= frac * episodes)

    (t_a, f_a), (t_b, f_b) = at(lo), at(hi)
    return (f_b - f_a) / (t_b - t_a) if t_b > t_a else float("nan")


def gen_fps(cfg, workers: int, tmp: Path, executor: str = "local") -> tuple[float, dict, Path]:
    out = tmp / f"w{workers}-{executor}.zarr"
    c = cfg.model_copy(deep=True)
    c.gen.workers = workers
    c.executor.kind = executor
    events: list[tuple[float, int, int]] = []
    t0, cpu0 = time.perf_counter(), time.process_time()
    stats = generate(c, out, force=True, progress=lambda p: events.append((time.perf_counter() - t0, p.frames, p.episodes)))
    dt, parent_cpu = time.perf_counter() - t0, time.process_time() - cpu0
    # results arrive a block at a time: a window of fewer than about 5 blocks measures the bursts, not a rate
    long_enough = stats.episodes >= 8 * cfg.gen.episodes_per_house
    steady = steady_fps(events, stats.episodes) if long_enough else float("nan")
    return stats.frames / dt, stats.to_dict() | {"seconds": dt, "steady_fps": steady, "first_s": events[0][0],
                                                 "parent_cpu_s": parent_cpu}, out


def ray_vs_local(cfg, tmp: Path, cores: int, local_fps: float, local_store: Path) -> None:
    """Generation as Ray tasks on a local cluster with `cores` CPUs, against the local executor."""
    import ray

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.data.test_generate import assert_same_store

    t0 = time.perf_counter()
    ray.init(address="local", num_cpus=cores, include_dashboard=False, log_to_driver=False)  # a new cluster, not RAY_ADDRESS
    start_s = time.perf_counter() - t0
    try:
        fps, stats, out = gen_fps(cfg, 0, tmp, executor="ray")
    finally:
        ray.shutdown()
    assert_same_store(local_store, out)
    print(f"gen on Ray ({cores} CPUs, local cluster): {fps:8.1f} frames/s = {fps / local_fps:.2f} x the local executor "
          f"(overhead {100 * (1 - fps / local_fps):.0f} %; the cluster took {start_s:.1f} s to start, not counted); "
          "the store is identical")


def one_round(cfg, tmp: Path, blocks: int, cores: int) -> dict:
    """One measurement: each generation run between two raw-render runs on the same houses, whose mean is
    its limit (this VM's speed drifts by 20-30 % within minutes; a limit measured once drifts with it)."""
    houses = min(blocks, 3)
    raw_a = raw_render_fps(cfg, houses)
    fps1, s1, out1 = gen_fps(cfg, 1, tmp)
    raw_b = raw_render_fps(cfg, houses)
    r = {"raw": (raw_a + raw_b) / 2, "raw_spread": abs(raw_a - raw_b) / max(raw_a, raw_b), "fps1": fps1, "s1": s1,
         "out1": out1, "st1": s1["steady_fps"], "fps2": float("nan"), "st2": float("nan"), "raw2": float("nan"),
         "s2": {}, "out2": None}
    if cores >= 2:
        raw2_a = raw_render_fps_concurrent(cfg, houses, 2)
        r["fps2"], r["s2"], r["out2"] = gen_fps(cfg, 2, tmp)
        r["st2"] = r["s2"]["steady_fps"]
        raw2_b = raw_render_fps_concurrent(cfg, houses, 2)
        r["raw2"] = (raw2_a + raw2_b) / 2
    return r


RATIOS = {  # what --against compares: name -> (numerator, limit) keys of one_round's result
    "1 worker / raw": ("fps1", "raw"),
    "1 worker steady / raw": ("st1", "raw"),
    "2 workers / 2-process raw": ("fps2", "raw2"),
    "2 workers steady / 2-process raw": ("st2", "raw2"),
}


def round_json(cfg, out: Path) -> None:
    """One round, its numbers written to `out` as JSON (the child side of --against)."""
    import json

    tmp = Path(tempfile.mkdtemp(prefix="pixnav-bench-"))
    try:
        r = one_round(cfg, tmp, max(1, math.ceil(cfg.gen.episodes / cfg.gen.episodes_per_house)), os.cpu_count() or 1)
        keep = {k: float(r[k]) for k in ("raw", "raw2", "fps1", "fps2", "st1", "st2")}
        keep["parent_ms"] = 1e3 * r["s2"]["parent_cpu_s"] / r["s2"]["frames"] if r["s2"] else float("nan")
        import pixnav_cli

        keep["measured"] = str(Path(pixnav_cli.__file__).resolve().parents[1])  # the src the round really imported
        out.write_text(json.dumps(keep))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def against(rev: str, args) -> None:
    """Alternate rounds of git revision `rev` and of the working tree; print both side by side."""
    import json
    import subprocess

    sha = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", rev], capture_output=True, text=True)
    if sha.returncode != 0:
        sys.exit(f"--against {rev}: not a revision of {REPO} ({sha.stderr.strip()})")
    tmp = Path(tempfile.mkdtemp(prefix="pixnav-bench-against-"))
    worktree = tmp / "rev"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(worktree), rev], check=True)
    sides = {f"{rev} ({sha.stdout.strip()})": worktree / "src", "working tree": REPO / "src"}
    results: dict[str, list[dict]] = {name: [] for name in sides}
    try:
        for i in range(args.rounds):
            for name, src in sides.items():
                out = tmp / f"round{i}.json"
                cmd = [sys.executable, __file__, "--src", str(src), "--round-json", str(out), "--episodes", str(args.episodes),
                       *[x for kv in args.set for x in ("--set", kv)]]
                run = subprocess.run(cmd, capture_output=True, text=True)
                if run.returncode != 0:
                    tail = (run.stderr.strip().splitlines() or ["(no output)"])[-1]
                    sys.exit(f"--against: the round of {name} failed: {tail}")
                results[name].append(json.loads(out.read_text()))
                r = results[name][-1]
                if Path(r["measured"]) != src.resolve():
                    sys.exit(f"--against: the round of {name} imported {r['measured']}, not {src}")
                print(f"round {i + 1}, {name}: " + ", ".join(f"{k} {r[a] / r[b]:.2f}" for k, (a, b) in RATIOS.items())
                      + f"; raw {r['raw']:.1f} frames/s", flush=True)
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(worktree)], capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\n{'':34s}" + "".join(f"{name:>28s}" for name in sides))
    for k, (a, b) in RATIOS.items():
        cells = []
        for name in sides:
            vals = [r[a] / r[b] for r in results[name]]
            cells.append(f"{' '.join(f'{v:.2f}' for v in vals)} (med {float(np.median(vals)):.2f})")
        print(f"{k:34s}" + "".join(f"{c:>28s}" for c in cells))
    cells = [f"{float(np.median([r['parent_ms'] for r in results[name]])):.2f}" for name in sides]
    print(f"{'parent CPU-ms / frame (median)':34s}" + "".join(f"{c:>28s}" for c in cells))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=1, help="repeat the measurement; medians are printed last")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--ray", action="store_true", help="also time the Ray executor on a local cluster")
    ap.add_argument("--against", metavar="REV", help="alternate rounds with the code of this git revision")
    ap.add_argument("--src", help=argparse.SUPPRESS)  # read before the imports above
    ap.add_argument("--round-json", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    cfg = load_config(None, [f"gen.episodes={args.episodes}", *args.set])
    if args.round_json:
        return round_json(cfg, args.round_json)
    if args.against:
        return against(args.against, args)
    blocks = max(1, math.ceil(args.episodes / cfg.gen.episodes_per_house))
    tmp = Path(tempfile.mkdtemp(prefix="pixnav-bench-"))
    cores = os.cpu_count() or 1
    try:
        rounds = []
        for i in range(args.rounds):
            r = one_round(cfg, tmp, blocks, cores)
            rounds.append(r)
            print(f"round {i + 1}: raw render {r['raw']:.1f} frames/s (the two runs around gen differ by "
                  f"{100 * r['raw_spread']:.0f} %); gen 1 worker {r['fps1']:.1f} = {r['fps1'] / r['raw']:.2f} x raw "
                  f"(steady {r['st1'] / r['raw']:.2f})"
                  + (f"; 2 workers {r['fps2']:.1f} = {r['fps2'] / r['raw2']:.2f} x the 2-process limit ({r['raw2']:.1f}; "
                     f"steady {r['st2'] / r['raw2']:.2f})" if cores >= 2 else ""))
        med = {k: float(np.median([r[k] for r in rounds])) for k in ("raw", "raw2", "fps1", "fps2", "st1", "st2")}
        ratio1 = float(np.median([r["fps1"] / r["raw"] for r in rounds]))
        ratio2 = float(np.median([r["fps2"] / r["raw2"] for r in rounds]))
        steady1 = float(np.median([r["st1"] / r["raw"] for r in rounds]))
        steady2 = float(np.median([r["st2"] / r["raw2"] for r in rounds]))
        speedup = float(np.median([r["fps2"] / r["fps1"] for r in rounds]))
        r = rounds[-1]
        s1, s2 = r["s1"], r["s2"]
        store = TrajectoryStore.open(r["out1"])
        bpf = store.disk_bytes() / max(store.num_frames, 1)
        mean_len = store.num_frames / max(store.num_episodes, 1)
        useful = s1["frames"] / max(s1["renders"], 1)
        what = f"median of {len(rounds)} rounds" if len(rounds) > 1 else "one round"
        print(f"raw render (same houses, rgb+depth, 160x120): {med['raw']:8.1f} frames/s on one core ({what})")
        if cores >= 2:
            print(f"raw render, 2 processes at once           : {med['raw2']:8.1f} frames/s in total ({med['raw2'] / med['raw']:.2f} x one core)")
        print(f"gen, 1 worker : {med['fps1']:8.1f} frames/s  = {ratio1:.2f} x raw render limit "
              f"({s1['episodes']} episodes, {s1['frames']} frames, {s1['seconds']:.1f} s)")
        short = f"n/a: a run of {8 * cfg.gen.episodes_per_house} episodes or more has one (8 blocks)"
        print("  steady state (20-80 % of the episodes): " + (f"{med['st1']:8.1f} frames/s = {steady1:.2f} x raw render limit"
                                                              if math.isfinite(steady1) else short))
        print(f"  useful share of rendered frames: {useful:.2f} (the rest: start poses whose frame gave no goal, and the start frames of discarded episodes)")
        print(f"  discards: {s1['discards']}")
        if s2:
            print(f"gen, 2 workers: {med['fps2']:8.1f} frames/s  = {speedup:.2f} x speedup over 1 worker "
                  f"= {ratio2:.2f} x the measured 2-process render limit")
            print("  steady state (20-80 % of the episodes): " + (
                f"{med['st2']:8.1f} frames/s = {steady2:.2f} x the 2-process limit (the whole run pays "
                f"{s2['first_s']:.1f} s before its first block is back, and a last block on one worker)"
                if math.isfinite(steady2) else short))
            print(f"  the parent process (collecting, compressing, writing): {1e3 * s2['parent_cpu_s'] / s2['frames']:.2f} "
                  f"CPU-ms per frame, {100 * s2['parent_cpu_s'] / s2['seconds']:.0f} % of one core")
        whole = med["fps2"] if s2 else med["fps1"]
        best, first_s = (med["st2"], s2["first_s"]) if s2 else (med["st1"], s1["first_s"])
        at = "at the steady rate"
        if not math.isfinite(best):  # too short a run for a steady rate
            best, first_s, at = whole, 0.0, "at this short run's rate (start-up and last block included)"
        proj = first_s + 100_000 * mean_len / best
        level = "" if cfg.gen.codec_level is None else f" level {cfg.gen.codec_level}"
        print(f"disk: {bpf / 1e3:.1f} kB per frame ({cfg.gen.codec}{level}, chunks of {cfg.gen.chunk_frames} frames); "
              f"mean episode {mean_len:.1f} steps")
        print(f"projected `pixnav gen --episodes 100000` on this machine ({cores} cores): "
              f"{proj / 3600:.1f} h {at}, {100_000 * mean_len * bpf / 1e9:.1f} GB")
        if args.ray:  # whole runs on both sides
            ray_vs_local(cfg, tmp, cores, whole, r["out2"] if s2 else r["out1"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
