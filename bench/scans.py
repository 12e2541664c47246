"""Scans: renderer cost against triangle count, and the export/load round trip of procedural houses.

    .venv/bin/python bench/scans.py render [--frames 200]
    .venv/bin/python bench/scans.py roundtrip [--houses 20] [--split test]

`render` draws one exported house, subdivided to 10k ... 600k triangles, with the Embree ray caster (RGB,
depth and semantics; RGB + depth alone; semantics from a separate semantic mesh on the same surfaces, as
HM3D's, whose labels are moved onto the visual faces once; and from one on other surfaces, which costs a
second ray per pixel) and, as the limit measured in the same run, with pybullet's
TinyRenderer loading the same mesh as one textured OBJ (one core, CPU time, 160x120 unless --set says
otherwise). It also times both renderers on procedural houses as `World` builds them.

`roundtrip` exports houses in HM3D's layout, loads them back as scans and prints, per house and overall:
walkable-cell IoU against NavGrid.build, geodesic error over 100 random pairs, RGB PSNR and semantic
agreement over 10 poses against the procedural (TinyRenderer) render. Numbers are printed, never asserted.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from pixnav_cli.config import load_config, with_overrides  # noqa: E402
from pixnav_cli.sim.camera import AgentPose, projection_matrix, view_matrix  # noqa: E402
from pixnav_cli.sim.house import generate_house  # noqa: E402
from pixnav_cli.sim.roundtrip import compare_house, export_split  # noqa: E402
from pixnav_cli.sim.scan.house_mesh import house_mesh  # noqa: E402
from pixnav_cli.sim.scan.mesh import SceneMesh  # noqa: E402
from pixnav_cli.sim.scan.raycast import MeshRenderer  # noqa: E402
from pixnav_cli.sim.world import World  # noqa: E402


def subdivide(m: SceneMesh) -> SceneMesh:
    """Each triangle into four (edge midpoints; per-face vertices, so uv and colours stay exact)."""
    v = m.positions[m.faces]  # (F, 3, 3)
    uv = m.uv[m.faces] if m.uv is not None else None
    col = m.colors[m.faces] if m.colors is not None else None

    def split(a):
        mid = [(a[:, 0] + a[:, 1]) / 2, (a[:, 1] + a[:, 2]) / 2, (a[:, 2] + a[:, 0]) / 2]
        p0, p1, p2 = a[:, 0], a[:, 1], a[:, 2]
        tris = [(p0, mid[0], mid[2]), (mid[0], p1, mid[1]), (mid[2], mid[1], p2), (mid[0], mid[1], mid[2])]
        return np.concatenate([np.stack(t, 1) for t in tris])  # (4F, 3, k)

    F = m.n_faces
    pos = split(v).reshape(-1, 3)
    faces = np.arange(len(pos), dtype=np.int32).reshape(-1, 3)
    tile = lambda a: np.tile(a, 4) if a is not None else None  # noqa: E731
    return SceneMesh(pos, faces, m.materials, tile(m.face_material),
                     uv=split(uv).reshape(-1, 2) if uv is not None else None,
                     colors=split(col).reshape(-1, 4) if col is not None else None,
                     face_instance=tile(m.face_instance), groups=m.groups,
                     face_group=tile(m.face_group) if m.face_group is not None else None) if F else m


def cpu_fps(fn, poses) -> float:
    fn(poses[0])
    c0 = time.process_time()
    for p in poses:
        fn(p)
    return len(poses) / (time.process_time() - c0)


def tiny_mesh_fps(mesh: SceneMesh, cfg, poses, folder: Path) -> float:
    """TinyRenderer on the mesh as one OBJ with the first material's texture (the limit it runs at)."""
    import cv2
    import pybullet as p

    tex = next(m.texture for m in mesh.materials if m.texture is not None)
    png = folder / "tex.png"
    cv2.imwrite(str(png), tex[:, :, ::-1])
    obj = folder / f"mesh{mesh.n_faces}.obj"
    uv = mesh.uv if mesh.uv is not None else np.zeros((len(mesh.positions), 2))
    with open(obj, "w") as f:
        np.savetxt(f, mesh.positions, fmt="v %.4f %.4f %.4f")
        np.savetxt(f, np.column_stack([uv[:, 0], 1 - uv[:, 1]]), fmt="vt %.4f %.4f")
        i = mesh.faces + 1
        np.savetxt(f, np.column_stack([i[:, 0], i[:, 0], i[:, 1], i[:, 1], i[:, 2], i[:, 2]]), fmt="f %d/%d %d/%d %d/%d")
    c = p.connect(p.DIRECT)
    vs = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), physicsClientId=c)
    body = p.createMultiBody(0, -1, vs, physicsClientId=c)
    p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(str(png), physicsClientId=c), physicsClientId=c)
    proj = projection_matrix(cfg.camera)
    cam = cfg.camera

    def draw(pose):
        p.getCameraImage(cam.width, cam.height, viewMatrix=view_matrix(pose, cam), projectionMatrix=proj,
                         renderer=p.ER_TINY_RENDERER, physicsClientId=c)

    try:
        return cpu_fps(draw, poses)
    finally:
        p.disconnect(c)


def render_bench(cfg, frames: int) -> None:
    house = generate_house("test", 3, cfg.scene)
    rng = np.random.default_rng(0)
    with World(house, cfg) as w:
        poses = []
        for _ in range(frames):
            xy = w.navgrid.sample(rng)
            poses.append(AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0))
        tiny_house = cpu_fps(lambda q: w.render(pose=q), poses)
    with World(house, with_overrides(cfg, **{"render.backend": "ray"})) as w:
        ray_house = cpu_fps(lambda q: w.render(pose=q), poses)
    print(f"camera {cfg.camera.width}x{cfg.camera.height}, one core, CPU time; frames/s over {frames} poses\n")
    print(f"procedural house (World, RGB + depth + semantics): TinyRenderer {tiny_house:.0f}, ray caster {ray_house:.0f} "
          f"(ray / tiny = {ray_house / tiny_house:.2f})\n")
    head = (f"{'triangles':>10} {'ray rgbd+sem':>13} {'ray rgbd':>9} {'+sem mesh':>10} {'+sem 2nd cast':>14} "
            f"{'tiny (1 OBJ)':>13} {'ray / tiny':>10}")
    print(head)
    print("-" * len(head))
    mesh = house_mesh(house)
    with tempfile.TemporaryDirectory() as d:
        while mesh.n_faces < 700_000:
            r = MeshRenderer(mesh)
            sem = cpu_fps(lambda q, r=r: r.render(q, cfg.camera, True), poses)
            raw = cpu_fps(lambda q, r=r: r.render(q, cfg.camera, False), poses)
            r2 = MeshRenderer(mesh, semantic_mesh=mesh)  # HM3D: a semantic mesh on the same surfaces (transferred)
            same = cpu_fps(lambda q, r2=r2: r2.render(q, cfg.camera, True), poses)
            r3 = MeshRenderer(mesh, semantic_mesh=mesh, transfer=False)  # one on other surfaces: a second cast
            two = cpu_fps(lambda q, r3=r3: r3.render(q, cfg.camera, True), poses)
            tiny = tiny_mesh_fps(mesh, cfg, poses[: max(20, frames // 4)], Path(d))
            print(f"{mesh.n_faces:>10,} {sem:>13.0f} {raw:>9.0f} {same:>10.0f} {two:>14.0f} {tiny:>13.0f} {sem / tiny:>10.1f}")
            mesh = subdivide(mesh)


def roundtrip_bench(cfg, houses: int, split: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        export_split(cfg, split, range(houses), Path(d))
        print(f"exported {houses} {split} houses in {time.perf_counter() - t0:.1f} s\n")
        head = (f"{'house':>5} {'IoU':>6} {'IoU+dec':>7} {'geo p50':>8} {'geo p90':>8} {'pairs':>5} {'PSNR dB':>8} "
                f"{'depth mm':>8} {'sem agree':>9}")
        print(head)
        print("-" * len(head))
        rows = []
        for i in range(houses):
            r = compare_house(cfg, split, i, Path(d))
            rows.append(r)
            print(f"{i:>5} {r.walkable_iou:>6.3f} {r.walkable_iou_decor:>7.3f} {100 * r.geodesic_median_rel_err:>7.2f}% "
                  f"{100 * r.geodesic_p90_rel_err:>7.2f}% {r.geodesic_pairs:>5} {r.rgb_psnr_db:>8.1f} "
                  f"{1000 * r.depth_median_abs_err_m:>8.3f} {r.semantic_agreement:>9.4f}")
    print("-" * len(head))
    m = lambda k: statistics.mean(getattr(r, k) for r in rows)  # noqa: E731
    lo = lambda k: min(getattr(r, k) for r in rows)  # noqa: E731
    print(f"{'mean':>5} {m('walkable_iou'):>6.3f} {m('walkable_iou_decor'):>7.3f} "
          f"{100 * m('geodesic_median_rel_err'):>7.2f}% {100 * m('geodesic_p90_rel_err'):>7.2f}% {'':>5} "
          f"{m('rgb_psnr_db'):>8.1f} {1000 * m('depth_median_abs_err_m'):>8.3f} {m('semantic_agreement'):>9.4f}")
    print(f"{'min':>5} {lo('walkable_iou'):>6.3f} {lo('walkable_iou_decor'):>7.3f} {'':>8} {'':>8} {'':>5} "
          f"{lo('rgb_psnr_db'):>8.1f} {'':>8} {lo('semantic_agreement'):>9.4f}")
    print("\nIoU: against NavGrid.build as every result so far used it (decoration never blocks); IoU+dec: against "
          "NavGrid.build(decor_step_m=agent.max_step_m), where window sills block as the mesh grid sees them")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["render", "roundtrip"])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--houses", type=int, default=20)
    ap.add_argument("--split", default="test")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="config override key=value")
    args = ap.parse_args()
    cfg = load_config(None, args.sets)
    if args.what == "render":
        render_bench(cfg, args.frames)
    else:
        roundtrip_bench(cfg, args.houses, args.split)


if __name__ == "__main__":
    main()
