"""The scan path checked against the procedural one: export houses in HM3D's layout, load them back as
scans, and compare grids, geodesics, images and semantics with the houses they came from.

``bench/scans.py`` runs it over many houses; ``tests/sim/scan/test_roundtrip.py`` on two.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.config import with_overrides
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.scan.export import export_hm3d, hm3d_name
from pixnav_cli.sim.scenes import load_scene, scene_navgrid
from pixnav_cli.sim.world import World


def export_split(cfg, split: str, indices, folder: Path) -> list[Path]:
    """Houses `indices` of `split` as ``folder/<split>/<index>-<name>/<name>.glb`` (HM3D's folder layout)."""
    paths = []
    for i in indices:
        name = hm3d_name(split, i)
        out = export_hm3d(generate_house(split, i, cfg.scene), Path(folder) / split / f"{int(i):05d}-{name}", name)
        paths.append(out.glb)
    return paths


def scans_config(cfg, folder: Path):
    """`cfg` reading scenes from the scans under `folder`."""
    return with_overrides(cfg, **{"scene.source": "scans", "scene.scans": str(folder)})


@dataclass
class RoundTrip:
    index: int
    walkable_iou: float
    walkable_iou_decor: float  # against NavGrid.build with decoration blocking (window sills)
    geodesic_median_rel_err: float
    geodesic_p90_rel_err: float
    geodesic_pairs: int
    rgb_psnr_db: float  # mean over poses of the per-image PSNR
    depth_median_abs_err_m: float
    semantic_agreement: float  # fraction of pixels with the same category id

    def to_dict(self) -> dict:
        return asdict(self)


def walkable_iou(ref: NavGrid, other: NavGrid) -> float:
    """IoU of the navigable cells, compared at `ref`'s cell centres."""
    pts = ref.to_world(np.argwhere(np.ones(ref.free.shape, bool)))
    a, b = ref.free.ravel(), other.is_navigable(pts)
    return float((a & b).sum() / max(1, (a | b).sum()))


def geodesic_errors(ref: NavGrid, other: NavGrid, rng: np.random.Generator, pairs: int) -> np.ndarray:
    """Relative geodesic errors |d_other - d_ref| / d_ref over `pairs` random pairs reachable in both."""
    errs: list[float] = []
    for _ in range(pairs * 20):
        if len(errs) >= pairs:
            break
        a, b = ref.sample(rng), ref.sample(rng)
        if not (other.is_navigable(a) and other.is_navigable(b)):
            continue
        d0 = ref.geodesic(a, b)
        if not (math.isfinite(d0) and d0 > 0.5):
            continue
        d1 = other.geodesic(a, b)
        errs.append(abs(d1 - d0) / d0 if math.isfinite(d1) else 1.0)
    return np.array(errs)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * math.log10(255.0**2 / mse)


def compare_house(cfg, split: str, index: int, folder: Path, poses: int = 10, pairs: int = 100,
                  seed: int = 0) -> RoundTrip:
    """House `index` of `split` against its export under `folder` (written by :func:`export_split`)."""
    house = generate_house(split, index, cfg.scene)
    scan = load_scene(scans_config(cfg, folder), split, index)
    ref = scene_navgrid(house, cfg)
    rng = np.random.default_rng([seed, index])
    errs = geodesic_errors(ref, scan.navgrid, rng, pairs)
    ps, dz, agree = [], [], []
    with World(house, cfg, navgrid=ref) as wh, World(scan, scans_config(cfg, folder)) as ws:
        for _ in range(poses):
            xy = ref.sample(rng)
            pose = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0)
            oh, os_ = wh.render(pose=pose), ws.render(pose=pose)
            ps.append(psnr(oh.rgb, os_.rgb))
            dz.append(float(np.median(np.abs(oh.depth - os_.depth))))
            agree.append(float((oh.semantic == os_.semantic).mean()))
    decor = NavGrid.build(house, cfg.agent.radius_m, cfg.scene.grid_cell_m, cfg.agent.height_m, cfg.agent.max_step_m)
    q = (lambda p: float(np.percentile(errs, p))) if len(errs) else (lambda p: float("nan"))
    return RoundTrip(index, walkable_iou(ref, scan.navgrid), walkable_iou(decor, scan.navgrid), q(50), q(90),
                     len(errs), float(np.mean(ps)), float(np.median(dz)), float(np.mean(agree)))
