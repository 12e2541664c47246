"""`pixnav eval --task objectnav|planner` end to end on tiny inputs, offline and against a loopback LLM."""

import json

import numpy as np

from pixnav_cli.objectnav.agent import ObjectNavAgent
from tests.fakes.llm_server import FakeLLMServer, Reply
from tests.objectnav.conftest import TINY_SETS, living_room_episode, tiny_cfg

SETS = [arg for s in TINY_SETS + ["objectnav.houses=2"] for arg in ("--set", s)]


def test_objectnav_command_writes_report_and_video(cli, runner, tmp_path):
    report, videos = tmp_path / "on.json", tmp_path / "videos"
    res = runner.invoke(cli, SETS + ["eval", "--task", "objectnav", "--planner", "prior", "--policy", "expert", "-n", "2",
                                     "--max-steps", "60", "--report", str(report), "--videos", str(videos),
                                     "--max-videos", "1", "--json"])
    assert res.exit_code == 0, res.output
    printed = json.loads(res.stdout)
    r = json.loads(report.read_text())
    assert r["format"] == "pixnav-objectnav-eval" and r["protocol"]["name"] == "habitat"
    assert r["protocol"]["max_steps"] == 60 and r["protocol"]["success_distance_m"] == 0.1
    assert len(r["episodes"]) == 2 and r["summary"]["episodes"] == 2
    assert set(r["protocols"]) == {"habitat", "pixnav-official"}
    assert printed["summary"]["sr"] == r["summary"]["sr"] and printed["policy"] == "expert"
    for row in r["episodes"]:
        assert row["steps"] <= 60 and len(row["trace"]["actions"]) == row["steps"]
        assert row["target"] in r["per_category"]
    assert r["config"]["objectnav"]["planner"] == "prior"
    import cv2

    mp4s = sorted(videos.glob("*.webm"))
    assert len(mp4s) == 1 and mp4s[0].name.startswith("objectnav_0000_")
    cap = cv2.VideoCapture(str(mp4s[0]))
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = cap.read()
    cap.release()
    assert ok and frames >= r["episodes"][0]["steps"] and frame.shape[1] > frame.shape[0]  # first-person | map
    res = runner.invoke(cli, ["report", "html", str(report), "--html", str(tmp_path / "page")])  # the ObjectNav page
    assert res.exit_code == 0, res.output
    assert "pixnav objectnav: prior" in (tmp_path / "page" / "index.html").read_text()


def test_two_objectnav_reports_are_compared_episode_by_episode(cli, runner, tmp_path):
    for planner in ("prior", "random"):
        res = runner.invoke(cli, SETS + ["eval", "--task", "objectnav", "--planner", planner, "--policy", "expert", "-n",
                                         "2", "--max-steps", "40", "--report", str(tmp_path / f"{planner}.json")])
        assert res.exit_code == 0, res.output
    rows = {p: [e["success"] for e in json.loads((tmp_path / f"{p}.json").read_text())["episodes"]] for p in ("prior", "random")}
    res = runner.invoke(cli, ["report", "compare", str(tmp_path / "prior.json"), str(tmp_path / "random.json"),
                              "--html", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    counts = dict(line.strip().split(": ") for line in res.stdout.splitlines() if ": " in line and "html" not in line)
    only_prior = sum(a and not b for a, b in zip(rows["prior"], rows["random"], strict=True))
    assert counts["only prior+sim+expert"] == str(only_prior) and "exact McNemar p (two-sided)" in counts
    pixel = tmp_path / "pixel.json"  # a pixel-goal report cannot be paired with an ObjectNav one
    pixel.write_text(json.dumps({"format": "pixnav-eval", "protocol": {}, "episodes": []}))
    res = runner.invoke(cli, ["report", "compare", str(tmp_path / "prior.json"), str(pixel), "--html", str(tmp_path / "x")])
    assert res.exit_code == 2 and "cannot be paired with a pixnav-eval report" in res.output
    assert not (tmp_path / "x").exists()


def test_planner_command_prints_the_table(cli, runner, tmp_path):
    report = tmp_path / "planner.json"
    res = runner.invoke(cli, SETS + ["eval", "--task", "planner", "-n", "2", "--report", str(report)])
    assert res.exit_code == 0, res.output
    assert "geometric" in res.stdout and "room localization %" in res.stdout
    r = json.loads(report.read_text())
    assert r["format"] == "pixnav-planner-eval" and r["summary"]["geometric"]["localization"]["n"] == 2
    res = runner.invoke(cli, ["report", "html", str(report), "--html", str(tmp_path / "page")])
    assert res.exit_code == 0 and "pixnav eval --task planner" in (tmp_path / "page" / "index.html").read_text()


def test_task_errors_are_one_line_with_the_fix(cli, runner):
    res = runner.invoke(cli, ["eval", "--task", "objnav", "--policy", "expert"])
    assert res.exit_code == 2 and "unknown --task 'objnav'" in res.output
    res = runner.invoke(cli, ["eval", "--task", "objectnav", "--policy", ""])
    assert res.exit_code == 2 and "needs the low-level --policy" in res.output
    res = runner.invoke(cli, ["eval", "--policy", "no-such-weights"])
    assert res.exit_code == 2 and "unknown policy 'no-such-weights'" in res.output
    res = runner.invoke(cli, ["eval", "--task", "objectnav", "--planner", "llm", "--policy", "expert", "-n", "1"])
    assert res.exit_code == 2 and "no LLM endpoint configured" in res.output


def fake_planner_llm(target: str):
    """An LLM stand-in for the cluster and plan prompts: one room; the target's view if a record lists it,
    else the first view's floor."""

    def reply(body: dict) -> Reply:
        stage = body["response_format"]["json_schema"]["name"]
        text = body["messages"][-1]["content"]
        records = [json.loads(line) for line in text.splitlines() if line.startswith('{"id"')]
        ids = [r["id"] for r in records]
        if stage == "cluster":
            return Reply(json.dumps({"views": [{"view_id": i, "room": "r0"} for i in ids], "current_room": "r0", "edges": []}))
        seen = [r["id"] for r in records if target in r["objects"]]
        if seen:
            return Reply(json.dumps({"view_id": seen[0], "goal": target, "target_in_sight": True, "reason": "in sight"}))
        return Reply(json.dumps({"view_id": ids[0], "goal": "floor", "target_in_sight": False, "reason": "explore"}))

    return reply


def test_llm_planner_agent_against_a_loopback_server(tiny_world, tmp_path):
    episode, vp = living_room_episode(tiny_world)
    with FakeLLMServer(models=["test-model"], responder=fake_planner_llm("toilet")) as srv:
        cfg = tiny_cfg("objectnav.planner=llm", "objectnav.max_steps=120", f"planner.llm.base_url={srv.url}",
                       "planner.llm.model=test-model", f"planner.cache_dir={tmp_path / 'cache'}")
        row, trace = ObjectNavAgent(cfg, "expert").run(tiny_world, episode, vp)
        stages = [r.body["response_format"]["json_schema"]["name"] for r in srv.chat_requests]
    plans = [e for e in trace.events if e["kind"] == "plan"]
    assert plans and all(e["planner"] == "llm" and e["usage"]["calls"] == 2 for e in plans)
    assert stages == ["cluster", "plan"] * len(plans)
    assert row["model_calls"] == len(stages) and row["plans"] <= row["planner_calls"] == len(plans)
    assert row["prompt_tokens"] == 11 * len(stages) and row["completion_tokens"] == 7 * len(stages)
    if row["success"]:
        assert plans[-1]["decision"]["target_in_sight"] and trace.phases[-1] == "S"
    assert np.isfinite(row["dtg_m"])
