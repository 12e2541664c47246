"""`pixnav eval` end to end on a handful of episodes: the table, the report's schema, videos, checkpoints."""

import json

import pytest

SUMMARY_KEYS = {"level", "episodes", "successes", "sr", "sr_ci95", "spl", "spl_ci95", "dtg_m", "dtg_ci95",
                "mean_steps", "mean_path_m", "mean_collisions", "stop_rate", "unsampled"}
ROW_KEYS = {"level", "index", "sample_attempts", "sampled", "house_index", "geodesic_m", "spec", "success", "spl",
            "dtg_m", "steps", "path_m", "collisions", "stopped", "forced_stop", "final_pose", "actions", "policy_note"}
PROTOCOL_KEYS = {"name", "success_distance_m", "stop_required", "strict_inequality", "max_steps", "forced_stop_step",
                 "forbid_ahead_after_collision", "split", "seed", "episodes_per_level", "levels", "houses", "camera",
                 "actions"}


def test_eval_writes_table_report_and_videos(runner, cli, tmp_path):
    import cv2

    report, videos = tmp_path / "out" / "results.json", tmp_path / "videos"
    result = runner.invoke(cli, ["eval", "--policy", "heuristic", "--episodes", "2", "--level", "1-3", "--level", "3-5",
                                 "--houses", "2", "--max-steps", "10", "--report", str(report), "--videos", str(videos),
                                 "--max-videos", "2"])
    assert result.exit_code == 0, result.output
    assert "1-3 m" in result.stdout and "3-5 m" in result.stdout and "heuristic" in result.stdout
    data = json.loads(report.read_text())
    assert [p.name for p in report.parent.iterdir()] == ["results.json"]  # no temp file left behind
    assert data["format"] == "pixnav-eval" and data["version"] == 1 and data["pixnav_version"]
    assert set(data["levels"]) == {"1-3", "3-5"}
    for s in data["levels"].values():
        assert set(s) == SUMMARY_KEYS and s["episodes"] == 2
        assert 0.0 <= s["sr_ci95"][0] <= s["sr"] <= s["sr_ci95"][1] <= 1.0
    assert PROTOCOL_KEYS <= set(data["protocol"])
    assert data["protocol"]["name"] == "strict" and data["protocol"]["max_steps"] == 10
    assert data["protocol"]["camera"]["hfov_deg"] == 79.0 and data["protocol"]["split"] == "val"
    assert data["policy"]["name"] == "heuristic" and data["config"]["eval"]["houses"] == 2
    rows = data["episodes"]
    assert len(rows) == 4 and all(ROW_KEYS <= set(r) for r in rows)
    assert all(r["steps"] <= 10 and len(r["actions"]) == r["steps"] for r in rows)
    assert set(data["levels"]["1-3"]) and data["levels"]["1-3"]["successes"] == sum(r["success"] for r in rows[:2])
    # one video per level (the first episode of each), with the frames of the episode
    made = sorted(p.name for p in videos.iterdir())
    assert made == ["1-3_0000.webm", "3-5_0000.webm"]
    cap = cv2.VideoCapture(str(videos / made[0]))
    n, ok = 0, True
    while ok:
        ok, frame = cap.read()
        n += ok
    assert n == rows[0]["steps"] + 4  # every step, plus the last frame held for a second at 4 fps
    assert rows[0]["video"].endswith("1-3_0000.webm") and "video" not in rows[1]


def test_official_protocol_from_the_flag(runner, cli, tmp_path):
    report = tmp_path / "r.json"
    result = runner.invoke(cli, ["eval", "--policy", "random", "--episodes", "1", "--level", "1-3", "--houses", "1",
                                 "--protocol", "pixnav-official", "--report", str(report), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["protocol"] == "pixnav-official" and out["levels"]["1-3"]["episodes"] == 1
    proto = json.loads(report.read_text())["protocol"]
    assert proto["forced_stop_step"] == 32 and proto["stop_required"] is False


def test_eval_runs_a_checkpoint_and_records_its_hash(runner, cli, tmp_path, tiny_checkpoint):
    from pixnav_cli.policy.checkpoint import checkpoint_hash

    report = tmp_path / "r.json"
    result = runner.invoke(cli, ["eval", "--policy", str(tiny_checkpoint), "--episodes", "1", "--level", "1-3",
                                 "--houses", "1", "--max-steps", "6", "--report", str(report), "--videos",
                                 str(tmp_path / "v"), "--max-videos", "1"])
    assert result.exit_code == 0, result.output
    data = json.loads(report.read_text())
    pol = data["policy"]
    assert pol["kind"] == "checkpoint" and pol["sha256"] == checkpoint_hash(tiny_checkpoint)
    assert pol["config"]["model"]["preset"] == "tiny"
    assert pol["runner_options"]["forbid_ahead_after_collision"] is True
    assert 1 <= data["episodes"][0]["steps"] <= 6
    assert (tmp_path / "v" / "1-3_0000.webm").stat().st_size > 1000


@pytest.mark.parametrize("args, message", [
    (["--policy", "no/such/ckpt"], "no checkpoint at"),
    (["--policy", "random", "--level", "2-4"], "--level 1-3"),
    (["--policy", "random", "--protocol", "loose"], "unknown --protocol 'loose': use one of strict, pixnav-official"),  # the flag as typed
])
def test_bad_arguments_are_one_red_line(runner, cli, args, message):
    result = runner.invoke(cli, ["eval", *args, "--episodes", "1"])
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output
