"""Simulator speed: the physical limit of data generation.

    .venv/bin/python bench/render.py [--houses 6] [--frames 150] [--set key=value ...]

For houses of every size it prints: house generation, nav-grid and pybullet build times; raw render
frames/s at the configured resolution (default 160x120) with and without the segmentation buffer, for
an expert-like walk (turns and steps, so the visible rooms change the way they do in real episodes);
and the cost of one geodesic distance field (16-connected Dijkstra, the one NavGrid uses, against
8-connected Dijkstra and scikit-fmm's fast marching where it is installed). Times are process CPU time
(this machine is shared; wall time is printed beside it). Numbers are printed, never asserted.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from pixnav_cli.actions import Action  # noqa: E402
from pixnav_cli.config import load_config, with_overrides  # noqa: E402
from pixnav_cli.sim.camera import AgentPose  # noqa: E402
from pixnav_cli.sim.house import generate_house  # noqa: E402
from pixnav_cli.sim.navgrid import NavGrid  # noqa: E402
from pixnav_cli.sim.portals import visible_rooms  # noqa: E402
from pixnav_cli.sim.world import World  # noqa: E402


class Clock:
    def __enter__(self):
        self.c0, self.w0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.cpu = time.process_time() - self.c0
        self.wall = time.perf_counter() - self.w0


def walk_poses(world: World, n: int, rng: np.random.Generator) -> list[AgentPose]:
    """An expert-like random walk: mostly MoveAhead, turns when blocked or at random, a few looks."""
    xy = world.navgrid.sample(rng)
    world.reset(AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0))
    poses = []
    for _ in range(n):
        poses.append(world.pose)
        r = rng.random()
        a = Action.MOVE_AHEAD if r < 0.6 else Action.TURN_LEFT if r < 0.78 else Action.TURN_RIGHT if r < 0.96 else Action.LOOK_DOWN
        if world.step(a).collided:
            world.step(Action.TURN_LEFT if rng.random() < 0.5 else Action.TURN_RIGHT)
    return poses


def fps(world: World, poses, semantic: bool) -> tuple[float, float]:
    with Clock() as c:
        for p in poses:
            world.render(pose=p, semantic=semantic)
    return len(poses) / c.cpu, len(poses) / c.wall


def field_times(grid: NavGrid, rng, reps: int = 5) -> dict[str, float]:
    out = {}
    goals = [grid.sample(rng) for _ in range(reps)]
    grid._fields.clear()
    grid._build_graph()
    with Clock() as c:
        for g in goals:
            grid._fields.clear()
            grid.distance_field(g)
    out["dijkstra16_ms"] = 1000 * c.cpu / reps
    from scipy.sparse.csgraph import dijkstra

    import pixnav_cli.sim.navgrid as ng

    moves = ng._MOVES
    try:
        ng._MOVES = moves[:4]
        g8 = NavGrid(grid.free, grid.origin, grid.cell_m, grid.radius_m)
        g8._build_graph()
        with Clock() as c:
            for g in goals:
                dijkstra(g8._graph, directed=False, indices=g8._index[tuple(g8.to_cell(g))])
        out["dijkstra8_ms"] = 1000 * c.cpu / reps
    finally:
        ng._MOVES = moves
    try:
        import skfmm

        with Clock() as c:
            for g in goals:
                phi = np.ones(grid.free.shape)
                i, j = grid.to_cell(g)
                phi[i, j] = -1
                skfmm.distance(np.ma.MaskedArray(phi, ~grid.free), dx=grid.cell_m)
        out["skfmm_ms"] = 1000 * c.cpu / reps
    except ImportError:
        pass
    return out


def reference_fps(n: int = 300) -> dict[str, float]:
    """Frames/s of two reference scenes (empty; one 6 m x 6 m floor box) right now, so that the
    house numbers can be compared across machines and loads (measured on a quiet 2-core VM: ~3,600 and ~1,140;
    docs/simulator.md, "Renderer cost model")."""
    import pybullet as p

    out = {}
    for name, half in (("empty", None), ("floor 6x6 m", 3.0)):
        c = p.connect(p.DIRECT)
        if half:
            vs = p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, 0.05], rgbaColor=[0.5, 0.5, 0.5, 1], physicsClientId=c)
            p.createMultiBody(0, -1, vs, basePosition=[0, 0, -0.05], physicsClientId=c)
        vm = p.computeViewMatrix([0, 0, 1.0], [3, 0, 0.8], [0, 0, 1])
        pm = p.computeProjectionMatrixFOV(60, 4 / 3, 0.05, 20)
        with Clock() as ck:
            for _ in range(n):
                p.getCameraImage(160, 120, vm, pm, renderer=p.ER_TINY_RENDERER, physicsClientId=c)
        p.disconnect(c)
        out[name] = n / ck.cpu
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=6, help="houses per size class")
    ap.add_argument("--frames", type=int, default=150, help="frames rendered per house and mode")
    ap.add_argument("--split", default="train")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="config override key=value")
    args = ap.parse_args()
    cfg = load_config(None, args.sets)
    classes = {"small (3-4 rooms)": (3, 4), "medium (5-6 rooms)": (5, 6), "large (7-9 rooms)": (7, 9)}
    print(f"camera {cfg.camera.width}x{cfg.camera.height}, renderer {cfg.render.backend}, "
          f"portal culling {cfg.render.portal_culling}, times are CPU time (wall in brackets)\n")
    header = f"{'houses':<20} {'rooms':>5} {'objs':>5} {'gen ms':>7} {'grid ms':>7} {'build ms':>9} " \
             f"{'fps rgbd+seg':>13} {'fps rgbd':>9} {'vis rooms':>9} {'field ms':>9}"
    print(header)
    print("-" * len(header))
    all_fps = []
    fields = []
    for name, (lo, hi) in classes.items():
        c2 = with_overrides(cfg, **{"scene.min_rooms": lo, "scene.max_rooms": hi})
        rows = []
        for i in range(args.houses):
            rng = np.random.default_rng(i)
            with Clock() as cg:
                house = generate_house(args.split, i, c2.scene)
            with Clock() as cn:
                grid = NavGrid.build(house, c2.agent.radius_m, c2.scene.grid_cell_m)
            with World(house, c2, navgrid=grid) as world:
                poses = walk_poses(world, args.frames, rng)
                world.render(pose=poses[0])  # warm up
                seg = fps(world, poses, True)
                raw = fps(world, poses, False)
                vis = statistics.mean(len(visible_rooms(house, p, c2.camera)) for p in poses)
                build = world.build_time_s
            ft = field_times(grid, rng)
            fields.append(ft)
            rows.append((len(house.rooms), len(house.objects), cg.cpu * 1e3, cn.cpu * 1e3, build * 1e3, seg, raw, vis, ft["dijkstra16_ms"]))
        for r in rows:
            all_fps.append(r[6][0])
        m = [statistics.mean(col) if not isinstance(col[0], tuple) else (statistics.mean(c[0] for c in col), statistics.mean(c[1] for c in col))
             for col in zip(*rows, strict=True)]
        print(f"{name:<20} {m[0]:>5.1f} {m[1]:>5.1f} {m[2]:>7.0f} {m[3]:>7.0f} {m[4]:>9.0f} "
              f"{m[5][0]:>6.0f} [{m[5][1]:>4.0f}] {m[6][0]:>4.0f} [{m[6][1]:>3.0f}] {m[7]:>9.1f} {m[8]:>9.1f}")
    print()
    print(f"raw render (no segmentation), all houses: mean {statistics.mean(all_fps):.0f} frames/s, "
          f"min {min(all_fps):.0f}, max {max(all_fps):.0f} (one core)")
    ref = reference_fps()
    scale = 1140.0 / ref["floor 6x6 m"]
    print("reference scenes now: " + ", ".join(f"{k} {v:.0f} frames/s" for k, v in ref.items())
          + f" (reference VM: empty ~3600, floor 6x6 m ~1140): this machine runs at 1/{scale:.2f} of that speed, "
          f"so the houses would render at roughly ~{statistics.mean(all_fps) * scale:.0f} frames/s there "
          "(rough: the reference camera for those scenes is not recorded)")
    keys = sorted({k for f in fields for k in f})
    print("distance field per goal, mean over houses: " + ", ".join(f"{k[:-3]} {statistics.mean(f[k] for f in fields if k in f):.1f} ms" for k in keys))


if __name__ == "__main__":
    main()
