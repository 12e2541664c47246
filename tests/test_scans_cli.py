"""Scanned scenes through the real CLI: gen, data verify, a refused resume, eval (pixel goals and habitat
ObjectNav files), scene --scan / --export, and the config errors, on scans this session writes
(sim/scan/testdata.py: one house per split in HM3D's layout, KTX2 textures where basisu is found)."""

import json
import re

import pytest

from pixnav_cli.config import PixnavConfig
from pixnav_cli.objectnav.testdata import write_testdata
from pixnav_cli.sim.scan.basis import find_basisu
from pixnav_cli.sim.scan.habitat_episodes import read_episodes
from tests.sim.scan.conftest import use_dev_basisu


@pytest.fixture(scope="session")
def scans(tmp_path_factory):
    """write_testdata's folders (one house per split, 4 ObjectNav episodes each), and a private cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("PIXNAV_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    use_dev_basisu(mp)
    try:
        yield write_testdata(PixnavConfig(), tmp_path_factory.mktemp("scans"), {"train": [0], "val": [0], "test": [0]},
                             episodes=4)
    finally:
        mp.undo()


@pytest.fixture
def on_scans(scans):
    """The root flags that read scenes from the HM3D folder."""
    return ["--set", "scene.source=scans", "--set", f"scene.scans={scans.hm3d}"]


def _attrs(store) -> dict:
    from pixnav_cli.data.store import TrajectoryStore

    return TrajectoryStore.open(store).attrs


def _recorded_scans(store) -> list[dict]:
    return _attrs(store)["fingerprint"]["scenes"]["scans"]


def _ok(res):
    assert res.exit_code == 0, res.output
    return res


def test_testdata_is_hm3d_shaped(scans):
    glbs = sorted(p.name for p in scans.hm3d.rglob("*.glb"))
    suffix = ".basis.glb" if scans.ktx2 else ".glb"
    assert scans.ktx2 == (find_basisu() is not None)
    assert [g for g in glbs if not g.endswith(".semantic.glb")] == [f"pixnav-{s}-00000{suffix}" for s in ("test", "train", "val")]
    for split in ("train", "val", "test"):
        episodes = read_episodes(scans.objectnav[split])  # habitat's layout: content/<scene>.json.gz beside it
        assert episodes and all(split in e.scene_id for e in episodes)


def test_gen_on_scans_verifies_and_records_the_scans(runner, cli, on_scans, scans, tmp_path):
    store = tmp_path / "scans.zarr"
    _ok(runner.invoke(cli, [*on_scans, "gen", "--episodes", "6", "--workers", "1", "--out", str(store)]))
    res = _ok(runner.invoke(cli, ["data", "verify", str(store)]))
    assert "6 episodes satisfy every invariant" in res.stdout
    attrs = _attrs(store)
    rec = attrs["fingerprint"]["scenes"]
    assert rec["source"] == "scans" and rec["root"] == str(scans.hm3d)
    assert [s["file"].split("/")[0] for s in rec["scans"]] == ["train"]
    assert all(re.fullmatch(r"[0-9a-f]{64}", s["sha256"]) for s in rec["scans"])
    assert attrs["config"]["scene"]["source"] == "scans"


def test_gen_resume_refuses_a_changed_scan(runner, cli, on_scans, scans, tmp_path):
    from pixnav_cli.sim.scan.scan import ScanFiles, content_hash

    store = tmp_path / "scans.zarr"
    _ok(runner.invoke(cli, [*on_scans, "gen", "--episodes", "2", "--workers", "1", "--out", str(store)]))
    (glb,) = [p for p in (scans.hm3d / "train").rglob("*.glb") if ".semantic." not in p.name]
    original = glb.read_bytes()
    try:
        glb.write_bytes(original + b"\0")
        assert _recorded_scans(store)[0]["sha256"] != content_hash(ScanFiles.beside(glb))  # the store knows the old one
        res = runner.invoke(cli, [*on_scans, "gen", "--episodes", "4", "--workers", "1", "--out", str(store), "--resume"])
        assert res.exit_code == 2, res.output
        assert "scenes.scans" in res.output and "different config" in res.output
    finally:
        glb.write_bytes(original)
    assert "Traceback" not in res.output


def test_eval_on_scans_records_them(runner, cli, on_scans, tmp_path):
    report = tmp_path / "report.json"
    _ok(runner.invoke(cli, [*on_scans, "eval", "--policy", "expert", "--episodes", "2", "--report", str(report)]))
    rep = json.loads(report.read_text())
    scenes = rep["protocol"]["scenes"]
    assert scenes["source"] == "scans" and [s["file"].split("/")[0] for s in scenes["scans"]] == ["val"]
    assert sum(lv["episodes"] for lv in rep["levels"].values()) >= 2


def test_eval_objectnav_runs_a_habitat_episodes_file(runner, cli, on_scans, scans, tmp_path):
    report = tmp_path / "objectnav.json"
    episodes = scans.objectnav["val"]
    _ok(runner.invoke(cli, [*on_scans, "eval", "--task", "objectnav", "--episodes-file", str(episodes), "--policy", "expert",
                            "--planner", "prior", "--perception", "sim", "--episodes", "2", "--report", str(report)]))
    rep = json.loads(report.read_text())
    assert rep["protocol"]["episodes_file"] == str(episodes)
    assert rep["protocol"]["scenes"]["source"] == "scans"
    assert len([e for e in rep["episodes"] if e.get("sampled")]) == 2


def test_scene_scan_writes_scene_json_with_floors(runner, cli, scans, tmp_path):
    out = tmp_path / "two"
    _ok(runner.invoke(cli, ["scene", "--scan", str(scans.two_storey), "--out", str(out), "--views", "1"]))
    gt = json.loads((out / "scene.json").read_text())
    assert [f["height_m"] for f in gt["floors"]] == pytest.approx([0.0, 2.7], abs=0.02)
    assert gt["floor"] == 0 and gt["objects"] and all(r["type"] == "unknown" for r in gt["rooms"])
    assert (out / "topdown.png").is_file()


def test_scene_export_writes_hm3d_files(runner, cli, tmp_path):
    out = tmp_path / "export"
    _ok(runner.invoke(cli, ["scene", "--seed", "0", "--split", "test", "--export", str(out)]))
    files = sorted(p.name for p in out.rglob("*") if p.is_file())
    stems = {re.sub(r"\.(basis\.glb|semantic\.glb|semantic\.txt|glb)$", "", f) for f in files}
    assert len(stems) == 1
    (stem,) = stems
    assert {f"{stem}.semantic.glb", f"{stem}.semantic.txt"} <= set(files)
    assert f"{stem}.glb" in files or f"{stem}.basis.glb" in files
    assert len(files) == 3
    lines = next(out.rglob("*.semantic.txt")).read_text().splitlines()
    assert lines[0] == "HM3D Semantic Annotations" and len(lines) > 10


def test_episodes_file_needs_scans(runner, cli, scans):
    res = runner.invoke(cli, ["eval", "--task", "objectnav", "--episodes-file", str(scans.objectnav["val"]),
                              "--policy", "expert", "--planner", "prior", "--perception", "sim", "--episodes", "1"])
    assert res.exit_code == 2, res.output
    assert "scene.source=scans" in res.output and len(res.output.strip().splitlines()) == 1
    assert "Traceback" not in res.output


def test_scans_source_needs_a_path(runner, cli):
    res = runner.invoke(cli, ["--set", "scene.source=scans", "scene", "--out", "unused", "--views", "0"])
    assert res.exit_code == 2, res.output
    assert "scene.scans" in res.output
