"""Baselines: the privileged expert solves the episodes, random does not, the heuristic sees only RGB."""

import numpy as np
import pytest

from pixnav_cli import odometry
from pixnav_cli.actions import Action
from pixnav_cli.errors import CheckpointError, InputError
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.evaluation.protocol import EvalProtocol
from pixnav_cli.policy.baselines import HeuristicDepthPolicy, HeuristicPolicy
from pixnav_cli.policy.interface import EpisodeStart
from pixnav_cli.policy.registry import baseline_names, check_policy_name, make_policy
from pixnav_cli.policy.runner import CheckpointPolicy
from tests.evaluation.conftest import small_cfg


@pytest.fixture(scope="module")
def cfg():
    return small_cfg(**{"eval.levels": ["1-3", "3-5"], "eval.episodes": 6})


def test_expert_succeeds_on_nearly_every_episode(cfg):
    report = evaluate(cfg, "expert")
    rows = report["episodes"]
    assert len(rows) == 12
    assert sum(r["success"] for r in rows) >= 10
    assert report["levels"]["1-3"]["sr"] >= 5 / 6
    assert report["policy"]["privileged"] is True
    assert all(r["collisions"] == 0 for r in rows)  # the expert never chooses a blocked move


def test_random_succeeds_on_almost_none(cfg):
    report = evaluate(cfg, "random")
    assert sum(r["success"] for r in report["episodes"]) <= 2
    assert report["levels"]["3-5"]["sr"] <= 1 / 6


def test_heuristic_runs_on_the_same_episodes(cfg):
    report = evaluate(cfg, "heuristic")
    assert len(report["episodes"]) == 12 and report["policy"]["privileged"] is False
    assert {r["level"] for r in report["episodes"]} == {"1-3", "3-5"}


def test_heuristic_turns_toward_the_goal_pixel_and_walks():
    cfg = small_cfg()
    pol = HeuristicPolicy(cfg, EvalProtocol.from_config(cfg))
    frame = np.zeros((cfg.camera.height, cfg.camera.width, 3), np.uint8)
    w, h = cfg.camera.width, cfg.camera.height
    # a floor pixel far to the left: turn left first, then walk
    pol.reset(EpisodeStart(frame, (5.0, h - 20.0), seed=0), None)
    first = pol.act(frame, False).action
    assert first == Action.TURN_LEFT
    # a floor pixel straight ahead near the bottom: under 1 m away on a flat floor
    cam = cfg.camera
    guess, guessed = odometry.goal_guess(((w - 1) / 2, h - 1.0), w, h, cam.height_m, cam.hfov_deg)
    assert guess[1] == pytest.approx(0.0) and 0.5 < guess[0] < 1.5 and not guessed
    # a pixel above the horizon: no ground-plane range, the fixed guess
    guess, guessed = odometry.goal_guess(((w - 1) / 2, 10.0), w, h, cam.height_m, cam.hfov_deg)
    assert np.hypot(*guess) == pytest.approx(3.0) and guessed


def test_heuristic_depth_places_the_goal_at_its_measured_depth_and_refuses_without_one(cfg):
    w, h, cam = cfg.camera.width, cfg.camera.height, cfg.camera
    depth = np.full((h, w), 2.0, np.float32)
    np.testing.assert_allclose(odometry.goal_from_depth(((w - 1) / 2, 10.0), depth, cam.hfov_deg), [2.0, 0.0])
    x, y = odometry.goal_from_depth((0.0, h - 1.0), depth, cam.hfov_deg)  # the left edge: half the FOV to the left
    assert x == 2.0 and np.degrees(np.arctan2(y, x)) == pytest.approx(cam.hfov_deg / 2, abs=0.5)
    depth[h // 2 - 1:h // 2 + 2, w // 2 - 1:w // 2 + 2] = np.nan
    with pytest.raises(InputError, match="no depth at the goal pixel"):
        odometry.goal_from_depth((w // 2, h // 2), depth, cam.hfov_deg)
    pol = HeuristicDepthPolicy(cfg, EvalProtocol.from_config(cfg))
    frame = np.zeros((h, w, 3), np.uint8)
    with pytest.raises(InputError, match="--policy heuristic"):
        pol.reset(EpisodeStart(frame, (5.0, 10.0), seed=0), None)
    pol.reset(EpisodeStart(frame, ((w - 1) / 2, 10.0), seed=0, first_depth=np.full((h, w), 0.5, np.float32)), None)
    assert pol.act(frame, False, depth=None).action == Action.STOP  # the measured 0.5 m is within arrival: no fixed 3 m guess
    report = evaluate(cfg, "heuristic-depth")  # the episode loop hands it the first frame's rendered depth
    assert len(report["episodes"]) == 12 and report["policy"]["name"] == "heuristic-depth"


@pytest.mark.parametrize("bump_stop", [None, 3])
def test_the_walk_stops_at_a_bump_back_at_the_same_spot_only_with_walk_bump_stop(bump_stop):
    """Bumping again and again into one obstacle far short of the guess: with walk_bump_stop N the walk Stops
    at the bump with N earlier ones within 0.3 m (for a goal on furniture, that obstacle is the goal's)."""
    walker = odometry.GuessWalker(np.array([5.0, 0.0]), False, 0.25, 30.0, bump_stop=bump_stop)
    bumps = 0
    for _ in range(60):
        a = walker.decide()
        if a == Action.STOP:
            break
        collided = a == Action.MOVE_AHEAD and walker.reckoner.xy[0] >= 0.2  # a wall 0.2 m ahead, all across
        bumps += collided
        walker.observe(a, collided)
    if bump_stop is None:
        assert a != Action.STOP and bumps > 4  # it sidesteps, comes back to the wall, and never stops
    else:
        assert a == Action.STOP and bumps == bump_stop + 1
    # bumps at spots farther apart than 0.3 m never count as the same
    walker = odometry.GuessWalker(np.array([5.0, 0.0]), False, 0.25, 30.0, bump_stop=1)
    for _ in range(3):
        walker.observe(Action.MOVE_AHEAD, False)
        walker.observe(Action.MOVE_AHEAD, False)
        walker.observe(Action.MOVE_AHEAD, True)
        assert walker.decide() != Action.STOP
    # the heuristic's default is the rule chosen on train houses (3); 0 turns it off; a model's walk keeps its own
    for value, want in ((2, 2), (None, odometry.HEURISTIC_BUMP_STOP), (0, None)):
        cfg = small_cfg(**{"model.runner.walk_bump_stop": value})
        pol = HeuristicPolicy(cfg, EvalProtocol.from_config(cfg))
        pol.reset(EpisodeStart(np.zeros((cfg.camera.height, cfg.camera.width, 3), np.uint8), (80.0, 100.0), seed=0), None)
        assert pol.walker.bump_stop == want and pol.describe()["walk_bump_stop"] == want


def test_random_is_reproducible_and_registry_lists_baselines():
    cfg = small_cfg()
    assert baseline_names() == ["expert", "heuristic", "heuristic-depth", "heuristic-map", "random"]
    frame = np.zeros((8, 8, 3), np.uint8)
    a, b = make_policy("random", cfg, EvalProtocol.from_config(cfg)), make_policy("random", cfg, EvalProtocol.from_config(cfg))
    a.reset(EpisodeStart(frame, (1.0, 1.0), seed=5), None)
    b.reset(EpisodeStart(frame, (1.0, 1.0), seed=5), None)
    assert [a.act(None, False).action for _ in range(20)] == [b.act(None, False).action for _ in range(20)]


def test_registry_builds_checkpoints_under_the_episode_rules_or_their_own(tiny_checkpoint):
    """Under an evaluation's rules the protocol owns the step limit and the collision rule; on a robot (no
    rules) the checkpoint keeps its own runner options."""
    cfg = small_cfg()
    protocol = EvalProtocol.from_config(cfg)
    evaluated = make_policy(str(tiny_checkpoint), cfg, protocol)
    assert isinstance(evaluated, CheckpointPolicy) and evaluated.uses_frames and not evaluated.privileged
    options = evaluated.runner.options
    assert options.step_budget == evaluated.runner.max_steps
    assert options.forbid_ahead_after_collision == protocol.forbid_ahead_after_collision
    assert evaluated.describe()["runner_options"] == options.model_dump()
    robot = make_policy(str(tiny_checkpoint), cfg)
    assert robot.runner.options == robot.runner.cfg.model.runner
    frame = np.zeros((cfg.camera.height, cfg.camera.width, 3), np.uint8)
    robot.reset(EpisodeStart(frame, (80.0, 100.0), seed=0), None)
    mask = np.array([True, True, True, True, False, False])
    decision = robot.act(frame, False, mask)
    assert mask[decision.action] and decision.note is None
    assert decision.track is not None and decision.distance is not None  # the tiny preset has both heads


def test_unknown_policy_names_fail_naming_the_nearest():
    with pytest.raises(CheckpointError, match="unknown policy 'heuristik': did you mean 'heuristic'"):
        check_policy_name("heuristik")
    with pytest.raises(CheckpointError, match="no checkpoint at"):  # a path is a checkpoint that is not there
        check_policy_name("runs/none/best.safetensors")
    check_policy_name("heuristic")
