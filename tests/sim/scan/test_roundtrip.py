"""Houses exported in HM3D's layout and loaded back as scans match the houses they came from: grids,
geodesics, images, semantics, objects and rooms (sim/roundtrip.py; bench/scans.py runs it on many)."""

import re

import numpy as np
import pytest

from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.roundtrip import compare_house, scans_config
from pixnav_cli.sim.scan.export import hm3d_name
from pixnav_cli.sim.scan.scan import Scan, ScanFiles, content_hash
from pixnav_cli.sim.scenes import load_scene, scene_record
from tests.sim.scan.conftest import ROUNDTRIP_HOUSES


@pytest.fixture(scope="module")
def scans(cfg, exported):
    folder, split, indices = exported
    scfg = scans_config(cfg, folder)
    out = {}
    for i in indices:
        scan = load_scene(scfg, split, i)
        # load_scene hands back one cached Scan object: keep what the test needs
        out[i] = (scan, [(o.id, o.category, o.room_id, o.bbox_min.copy(), o.bbox_max.copy()) for o in scan.objects],
                  list(scan.rooms))
    return out


@pytest.mark.parametrize("index", ROUNDTRIP_HOUSES[1])
def test_export_and_load_back_matches_the_house(cfg, exported, index):
    folder, split, _ = exported
    r = compare_house(cfg, split, index, folder)  # 10 poses, 100 pairs: what the thresholds were measured on
    assert r.rgb_psnr_db >= 35.0, r
    assert r.semantic_agreement >= 0.99, r
    assert r.depth_median_abs_err_m < 1e-3, r
    assert r.geodesic_pairs >= 20 and r.geodesic_median_rel_err < 0.05, r
    assert r.walkable_iou >= 0.93, r  # NavGrid.build ignores window sills, the mesh grid sees them


@pytest.mark.parametrize("index", ROUNDTRIP_HOUSES[1])
def test_objects_are_the_houses(cfg, scans, index):
    house = generate_house(ROUNDTRIP_HOUSES[0], index, cfg.scene)
    scan, objects, _ = scans[index]
    assert isinstance(scan, Scan) and scan.source == "hm3d" and scan.floor_z_m == pytest.approx(0.0, abs=1e-3)
    assert [o[0] for o in objects] == [o.id for o in house.objects]
    assert [o[1] for o in objects] == [o.category for o in house.objects]
    assert [o[2] for o in objects] == [o.room_id for o in house.objects]
    for (_, _, _, lo, hi), o in zip(objects, house.objects, strict=True):
        np.testing.assert_allclose(lo, o.bbox_min, atol=0.01)
        np.testing.assert_allclose(hi, o.bbox_max, atol=0.01)


@pytest.mark.parametrize("index", ROUNDTRIP_HOUSES[1])
def test_rooms_are_the_houses_rectangles_untyped(cfg, scans, index):
    house = generate_house(ROUNDTRIP_HOUSES[0], index, cfg.scene)
    scan, _, rooms = scans[index]
    assert not scan.room_types_known
    assert len(rooms) == len(house.rooms)
    for got, want in zip(rooms, house.rooms, strict=True):
        assert got.id == want.id and got.type == "unknown"
        np.testing.assert_allclose([got.x0, got.y0, got.x1, got.y1], [want.x0, want.y0, want.x1, want.y1], atol=0.01)


def test_scene_record_lists_the_scans_with_sha256(cfg, exported):
    folder, split, indices = exported
    rec = scene_record(scans_config(cfg, folder), split)
    assert rec["source"] == "scans" and rec["root"] == str(folder) and rec["floor"] == 0
    names = [hm3d_name(split, i) for i in indices]
    assert [s["file"] for s in rec["scans"]] == [f"{split}/{i:05d}-{n}/{n}.glb" for i, n in zip(indices, names, strict=True)]
    for s in rec["scans"]:
        assert re.fullmatch(r"[0-9a-f]{64}", s["sha256"])
        assert s["sha256"] == content_hash(ScanFiles.beside(folder / s["file"]))
    assert len({s["sha256"] for s in rec["scans"]}) == len(indices)
    assert scene_record(cfg, split) == {"source": "procedural"}
