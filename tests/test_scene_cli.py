import json

import cv2


def test_pixnav_scene_writes_pictures_and_ground_truth(runner, cli, tmp_path):
    out = tmp_path / "house7"
    res = runner.invoke(cli, ["scene", "--seed", "7", "--split", "train", "--out", str(out), "--views", "2"])
    assert res.exit_code == 0, res.output
    for name in ["topdown.png", "house.json"] + [f"view_{k}_{kind}.png" for k in range(2) for kind in ("rgb", "depth", "semantic", "sheet")]:
        assert (out / name).is_file(), name
    top = cv2.imread(str(out / "topdown.png"))
    assert top.shape[0] > 200 and top.shape[1] > 200
    assert cv2.imread(str(out / "view_0_rgb.png")).shape == (120, 160, 3)
    gt = json.loads((out / "house.json").read_text())
    assert gt["split"] == "train" and gt["index"] == 7
    assert 3 <= len(gt["rooms"]) <= 9
    assert all(len(r["polygon"]) == 4 and r["type"] for r in gt["rooms"])
    assert gt["objects"] and all({"category", "room_id", "bbox_min", "bbox_max"} <= set(o) for o in gt["objects"])
    assert len(gt["views"]) == 2
    assert "bedroom" in res.stdout or "living_room" in res.stdout
    assert "objects by category" in res.stdout


def test_pixnav_scene_json_and_bad_split(runner, cli, tmp_path):
    res = runner.invoke(cli, ["scene", "--seed", "1", "--out", str(tmp_path / "h"), "--views", "0", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["files"][0] == "topdown.png" and summary["objects_by_category"]
    res = runner.invoke(cli, ["scene", "--split", "dev", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "unknown --split 'dev': use one of train, val, test" in res.output  # the flag as typed
