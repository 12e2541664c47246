"""Results pinned across restructurings: the same episodes give the same actions, through the command.

The values below were recorded with the code before issue 16's restructuring (commit 705de03): one
policy interface, one episode harness and the split simulator modules had to reproduce them exactly.
A change that means to alter behaviour (a new heuristic, a new house generator, another episode set)
re-pins them on purpose: rerun the command in the test and paste the new strings, saying why in the
commit. Actions are `Action` values, one digit per step (0 Stop, 1 MoveAhead, 2 TurnLeft, 3 TurnRight,
4 LookUp, 5 LookDown).
"""

import hashlib
import json

import pytest
from typer.testing import CliRunner

from pixnav_cli.cli.main import app

#: (policy, episodes, --set of the run): per-episode (level, index, success, actions); the heuristic without
#: its bump-stop rule (walk_bump_stop 0) is the heuristic as pinned at 705de03
PINNED_PIXELNAV = {
    ("heuristic", 3, "model.runner.walk_bump_stop=0"): [
        ("1-3", 0, False, "2111122113331222213333312222213333312222213333312222213333312222"),
        ("1-3", 1, True, "2111111111111110"),
        ("1-3", 2, True, "311111110"),
        ("3-5", 0, True, "111122113311111111221133110"),
        ("3-5", 1, False, "11112211331111110"),
        ("3-5", 2, True, "111111122113311111110"),
    ],
    ("heuristic", 3, None): [  # its default since issue #29: the bump-stop rule (3) ends the first episode's loop
        ("1-3", 0, True, "2111122113331222210"),
        ("1-3", 1, True, "2111111111111110"),
        ("1-3", 2, True, "311111110"),
        ("3-5", 0, True, "111122113311111111221133110"),
        ("3-5", 1, False, "11112211331111110"),
        ("3-5", 2, True, "111111122113311111110"),
    ],
    ("random", 2, None): [
        ("1-3", 0, False, "4430"),
        ("1-3", 1, False, "22533514225220"),
        ("3-5", 0, False, "0"),
        ("3-5", 1, False, "550"),
    ],
    ("expert", 2, None): [
        ("1-3", 0, True, "21112213130"),
        ("1-3", 1, True, "21111111150"),
        ("3-5", 0, True, "11211113111110"),
        ("3-5", 1, True, "21113111111111141140"),
    ],
}

#: the untrained tiny checkpoint of the `tiny_checkpoint` fixture (torch.manual_seed(0))
PINNED_TINY_CHECKPOINT = [
    ("1-3", 0, False, "0"),
    ("1-3", 1, False, "1111111111141111441414144414141414414414141444444141414444414144"),
    ("3-5", 0, False, "11110"),
    ("3-5", 1, False, "11114141410"),
]

#: objectnav, planner prior, low-level heuristic without its bump-stop rule, 2 episodes: (index, target, steps, end, sha256[:16] of the actions)
#: re-pinned for issue #32: a tie between views goes to the one nearest the robot's heading whose floor is
#: open, not to the lowest id (episode 0 now finds its tv monitor in 284 steps; it ran out of steps before)
PINNED_OBJECTNAV = [
    (0, "tv_monitor", 284, "stop", "9dc8d66bc0a880dc"),
    (1, "plant", 500, "step_limit", "36a04ef7c3e0c0d6"),
]


def _eval(tmp_path, *args: str, sets: str | None = None) -> dict:
    out = tmp_path / "report.json"
    res = CliRunner().invoke(app, [*(["--set", sets] if sets else []), "eval", *args, "--workers", "1", "--report", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(out.read_text())


def _rows(report: dict) -> list[tuple]:
    return [(e["level"], e["index"], e["success"], e["actions"]) for e in report["episodes"]]


@pytest.mark.parametrize(("policy", "episodes", "sets"), list(PINNED_PIXELNAV))
def test_a_baseline_acts_as_pinned(tmp_path, policy, episodes, sets):
    report = _eval(tmp_path, "--policy", policy, "--episodes", str(episodes), sets=sets)
    assert _rows(report) == PINNED_PIXELNAV[(policy, episodes, sets)]


def test_a_checkpoint_acts_as_pinned(tmp_path, tiny_checkpoint):
    assert _rows(_eval(tmp_path, "--policy", str(tiny_checkpoint), "--episodes", "2")) == PINNED_TINY_CHECKPOINT


def test_the_objectnav_agent_acts_as_pinned(tmp_path):
    report = _eval(tmp_path, "--task", "objectnav", "--planner", "prior", "--perception", "sim", "--policy", "heuristic",
                   "--episodes", "2", sets="model.runner.walk_bump_stop=0")
    got = []
    for e in report["episodes"]:
        actions = "".join(map(str, e["trace"]["actions"]))
        got.append((e["index"], e["target"], e["steps"], e["end"], hashlib.sha256(actions.encode()).hexdigest()[:16]))
    assert got == PINNED_OBJECTNAV
