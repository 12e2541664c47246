import numpy as np
import pytest
import torch

from pixnav_cli import odometry
from pixnav_cli.actions import Action
from pixnav_cli.config import with_overrides
from pixnav_cli.config.policy import RunnerOptions
from pixnav_cli.errors import InputError
from pixnav_cli.policy.checkpoint import save_checkpoint
from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes, previous_actions
from pixnav_cli.policy.runner import PolicyRunner


def make(cfg, seed=0):
    torch.manual_seed(seed)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    # make BatchNorm statistics non-trivial so eval-mode encoders are exercised for real
    with torch.no_grad():
        t = min(4, cfg.model.max_steps)
        odo = torch.zeros(1, t, odometry.FEATURES)
        model.train()(*inputs(t, seed=seed + 1), prev_action=torch.ones(1, t, dtype=torch.long), odometry=odo)
        if model.fusion.wodo is not None:  # it starts at zero: give the odometry features a real effect
            model.fusion.wodo.weight.normal_(0.0, 0.5)
    return model.eval()


def inputs(t, seed=0, h=120, w=160):
    g = torch.Generator().manual_seed(seed)
    rgb = torch.randint(0, 255, (1, t, h, w, 3), dtype=torch.uint8, generator=g)
    return rgb[:, 0], torch.tensor([[37.0, 81.0]]), rgb


@pytest.mark.parametrize(
    "overrides",
    [{}, {"model.use_fusion": False, "model.use_distance": False}, {"model.goal_coords": True},
     {"model.early_fusion": True, "model.keypoints": 8, "model.goal_mask": "gaussian", "model.prev_action": True},
     {"model.prev_action": True, "model.dead_reckoning": True}],
)
def test_cached_steps_equal_the_full_sequence_forward(tiny_cfg, overrides):
    cfg = with_overrides(tiny_cfg, **overrides)
    model = make(cfg)
    goal_rgb, gp, rgb = inputs(64)
    runner = PolicyRunner(model, cfg)
    runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    outs = [runner.step(frame) for frame in rgb[0].numpy()]
    actions = np.array([o.action for o in outs])
    prev = previous_actions(torch.from_numpy(actions)[None])  # what the runner fed itself
    cam, acts = cfg.camera, cfg.actions  # and what the dataset computes for the same actions
    odo = odometry.episode_features(gp[0].numpy(), 160, 120, cam.height_m, cam.hfov_deg, acts.forward_m, acts.turn_deg,
                                    actions, np.zeros(len(actions), bool))
    with torch.no_grad():
        full = model(goal_rgb, gp, rgb, prev_action=prev, odometry=torch.from_numpy(odo)[None])
    probs = torch.softmax(full["action_logits"][0], -1).numpy()
    np.testing.assert_allclose(np.stack([o.probs for o in outs]), probs, atol=1e-5)
    budget_free = [o.action for o in outs[:-1]]  # the last step is the forced Stop of the budget
    assert budget_free == probs[:-1].argmax(-1).tolist()
    track_px = full["track"][0].numpy() * [159, 119]
    np.testing.assert_allclose(np.array([o.track for o in outs]), track_px, atol=1e-3)
    if "distance" in full:
        np.testing.assert_allclose([o.distance for o in outs], full["distance"][0].numpy(), atol=1e-3)
    else:
        assert all(o.distance is None for o in outs)  # no distance head: no value (None, never nan)


def test_masks_collision_and_step_budget(tiny_cfg):
    cfg = with_overrides(tiny_cfg, **{"model.runner.step_budget": 4})
    model = make(cfg)
    goal_rgb, gp, rgb = inputs(6)
    frames = rgb[0].numpy()
    runner = PolicyRunner(model, cfg)
    runner.reset(frames[0], (37.0, 81.0))
    free = runner.step(frames[0])
    mask = np.zeros(6, bool)
    mask[[Action.LOOK_UP, Action.LOOK_DOWN]] = True
    out = runner.step(frames[1], action_mask=mask)
    assert out.action in (Action.LOOK_UP, Action.LOOK_DOWN) and out.probs[mask].sum() == pytest.approx(1.0)
    assert out.probs[~mask].max() == 0
    out = runner.step(frames[2], collided=True)
    assert out.action != Action.MOVE_AHEAD and out.probs[Action.MOVE_AHEAD] == 0
    assert runner.step(frames[3]).action == Action.STOP  # 4th step: the budget forces Stop
    assert free.probs.shape == (6,)
    with pytest.raises(InputError, match="forbids every action"):
        runner.step(frames[4], action_mask=np.zeros(6, bool))


def test_steps_past_max_steps_keep_stopping(tiny_cfg):
    cfg = with_overrides(tiny_cfg, **{"model.max_steps": 3, "model.runner.step_budget": 3})
    model = make(cfg)
    _, _, rgb = inputs(5)
    runner = PolicyRunner(model, cfg)
    runner.reset(rgb[0, 0].numpy(), (10.0, 10.0))
    actions = [runner.step(f).action for f in rgb[0].numpy()]
    assert actions[2:] == [Action.STOP] * 3 and runner.t == 3


def test_load_from_checkpoint_gives_the_same_outputs(tiny_cfg, tmp_path):
    model = make(tiny_cfg)
    path = save_checkpoint(tmp_path / "last", model, tiny_cfg, {"step": 7})
    goal_rgb, _, rgb = inputs(5)
    a, b = PolicyRunner(model, tiny_cfg), PolicyRunner.load(path)
    assert b.meta["step"] == 7
    for r in (a, b):
        r.reset(goal_rgb[0].numpy(), (100.0, 20.0))
    for frame in rgb[0].numpy():
        oa, ob = a.step(frame), b.step(frame)
        assert oa.action == ob.action and np.allclose(oa.probs, ob.probs) and np.allclose(oa.track, ob.track)


def test_bad_frames_and_step_before_reset(tiny_cfg):
    runner = PolicyRunner(make(tiny_cfg), tiny_cfg)
    with pytest.raises(InputError, match="reset"):
        runner.step(np.zeros((120, 160, 3), np.uint8))
    with pytest.raises(InputError, match="uint8"):
        runner.reset(np.zeros((120, 160, 3), np.float32), (1.0, 1.0))
    runner.reset(np.zeros((120, 160, 3), np.uint8), (1.0, 1.0))
    with pytest.raises(InputError, match="one camera resolution"):
        runner.step(np.zeros((60, 80, 3), np.uint8))


def test_stop_gate_masks_stop_while_the_goal_looks_far(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    goal_rgb, gp, rgb = inputs(4)
    free = PolicyRunner(model, tiny_cfg)
    free.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    first = free.step(rgb[0, 0].numpy())
    assert first.action == Action.STOP
    gated = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_max_distance=first.distance - 1.0))
    gated.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    out = gated.step(rgb[0, 0].numpy())
    assert out.action != Action.STOP and out.probs[Action.STOP] == 0.0


def test_reckoning_gate_masks_stop_until_most_of_the_guessed_range_is_walked(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    frame = np.zeros((120, 160, 3), np.uint8)
    goal = (79.5, 100.0)  # straight ahead, below the horizon: a floor guess of about 2 m
    gated = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_reckoned_fraction=0.5))
    gated.reset(frame, goal)
    range0, _ = gated.reckoner.to_goal()
    out = gated.step(frame)
    assert out.action != Action.STOP and out.probs[Action.STOP] == 0.0
    for _ in range(int(np.ceil(0.5 * range0 / tiny_cfg.actions.forward_m))):  # walk past half of it
        gated.executed(Action.MOVE_AHEAD)
        out = gated.step(frame)
    assert gated.reckoner.to_goal()[0] <= 0.5 * range0 and out.action == Action.STOP
    above = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_reckoned_fraction=0.5))
    above.reset(frame, (79.5, 10.0))  # above the horizon: Stop only after walking 1 m
    assert above.reckoner.guessed and above.step(frame).action != Action.STOP


def test_an_early_stop_hands_the_episode_to_the_goal_guess_walk(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    frame = np.zeros((120, 160, 3), np.uint8)
    goal = (79.5, 100.0)  # straight ahead on the floor, about 2 m
    runner = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_handover_fraction=0.5, stop_ahead_steps=2))
    runner.reset(frame, goal)
    acts = []
    while not acts or acts[-1] != Action.STOP:
        assert len(acts) < 30, acts
        out = runner.step(frame)
        acts.append(out.action)
        runner.executed(acts[-1])
    assert runner.handed_over_at == 1 and "stop_handover_fraction" in runner.events[0]
    assert set(acts[:-1]) == {Action.MOVE_AHEAD} and runner.reckoner.to_goal()[0] <= odometry.ARRIVE_M  # the walk's Stop
    assert out.probs[Action.STOP] > 0.99  # the model's own belief is reported unchanged
    near = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_handover_fraction=1.0, stop_ahead_steps=2))
    near.reset(frame, goal)  # the whole first range counts as near: the model's Stop and its own approach stand
    assert [near.step(frame).action for _ in range(3)] == [Action.MOVE_AHEAD, Action.MOVE_AHEAD, Action.STOP]
    assert near.handed_over_at is None and not near.events
    off = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_ahead_steps=0))
    off.reset(frame, goal)
    assert off.step(frame).action == Action.STOP and off.handed_over_at is None


def test_a_goal_within_walk_within_m_is_walked_to_by_the_goal_guess_walk_from_the_start(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that only ever turns
        model.action_head.bias[Action.TURN_LEFT] = 50.0
    frame = np.zeros((120, 160, 3), np.uint8)
    near = PolicyRunner(model, tiny_cfg, options=RunnerOptions(walk_within_m=2.5))
    near.reset(frame, (79.5, 100.0))  # straight ahead on the floor, about 2 m
    assert near.handed_over_at == 1 and "walk_within_m" in near.events[0]
    acts = []
    while not acts or acts[-1] != Action.STOP:
        assert len(acts) < 30, acts
        acts.append(near.step(frame).action)
        near.executed(acts[-1])
    assert set(acts[:-1]) == {Action.MOVE_AHEAD} and near.reckoner.to_goal()[0] <= odometry.ARRIVE_M
    for goal in ((79.5, 100.0), (79.5, 10.0)):  # beyond the range; above the horizon (a fixed guess, never within)
        far = PolicyRunner(model, tiny_cfg, options=RunnerOptions(walk_within_m=1.0 if goal[1] == 100.0 else 50.0))
        far.reset(frame, goal)
        assert far.handed_over_at is None and far.step(frame).action == Action.TURN_LEFT


def test_stop_ahead_walks_the_given_steps_then_stops_and_a_bump_ends_it_early(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    goal_rgb, gp, rgb = inputs(6)
    runner = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_ahead_steps=2))
    runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    outs = [runner.step(rgb[0, i].numpy()) for i in range(3)]
    assert [o.action for o in outs] == [Action.MOVE_AHEAD, Action.MOVE_AHEAD, Action.STOP]
    assert all(o.probs[Action.STOP] > 0.99 for o in outs)  # the model's own belief is reported unchanged
    runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    first = runner.step(rgb[0, 0].numpy())
    bumped = runner.step(rgb[0, 1].numpy(), collided=True)  # MoveAhead is masked after a bump: Stop now
    assert (first.action, bumped.action) == (Action.MOVE_AHEAD, Action.STOP)
    off = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_ahead_steps=0))
    off.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    assert off.step(rgb[0, 0].numpy()).action == Action.STOP




def test_handover_walks_by_the_goal_guess_once_the_model_moved_nowhere_for_the_given_actions(tiny_cfg):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that dithers on the spot: it has lost the goal
        model.action_head.bias[Action.TURN_LEFT] = 50.0
    frame = np.zeros((120, 160, 3), np.uint8)
    goal = (79.5, 100.0)  # straight ahead on the floor, about 2 m
    runner = PolicyRunner(model, tiny_cfg, options=RunnerOptions(handover_after=3))
    runner.reset(frame, goal)
    acts = []
    while not acts or acts[-1] != Action.STOP:
        assert len(acts) < 30, acts
        acts.append(runner.step(frame).action)
        runner.executed(acts[-1])
    assert acts[:3] == [Action.TURN_LEFT] * 3 and runner.handed_over_at == 4  # three actions of its own
    # then the heuristic's walk: back toward the guess (90 deg right of it now), ahead, Stop within 0.6 m
    assert acts[3:6] == [Action.TURN_RIGHT] * 3 and set(acts[6:-1]) == {Action.MOVE_AHEAD}
    assert runner.reckoner.to_goal()[0] <= 0.6
    assert runner.step(frame).probs[Action.TURN_LEFT] > 0.99  # the model's own belief is reported unchanged
    with torch.no_grad():  # a model that walks freely is never handed over
        model.action_head.bias[Action.TURN_LEFT] = 0.0
        model.action_head.bias[Action.MOVE_AHEAD] = 50.0
    runner.reset(frame, goal)
    assert all(runner.step(frame).action == Action.MOVE_AHEAD for _ in range(6)) and runner.handed_over_at is None
    runner.reset(frame, goal)  # ... but one that keeps bumping is, and the walk sidesteps
    acts = [runner.step(frame, collided=i > 0).action for i in range(4)]
    assert runner.handed_over_at is not None and acts[3] in (Action.TURN_LEFT, Action.TURN_RIGHT)
    off = PolicyRunner(model, tiny_cfg)
    off.reset(frame, goal)
    for i in range(8):
        off.step(frame, collided=i > 0)
    assert off.handed_over_at is None
    bumpy = PolicyRunner(model, tiny_cfg, options=RunnerOptions(handover_after=3, walk_bump_stop=2))
    bumpy.reset(frame, goal)
    assert bumpy.walker.bump_stop == 2 and runner.walker.bump_stop is None  # the walk's option, off unless set


def test_metric_gate_masks_stop_while_the_metric_head_puts_the_goal_far(tiny_cfg):
    cfg = with_overrides(tiny_cfg, **{"model.metric_heads": True})
    model = make(cfg)
    with torch.no_grad():  # a model that always wants to Stop and always puts the goal 2 m away
        model.action_head.bias[Action.STOP] = 50.0
        model.metric_head.proj.weight.zero_()
        model.metric_head.proj.bias.copy_(torch.tensor([2.0 / model.metric_head.RANGE_SCALE_M, 0.0, 1.0]))
    goal_rgb, gp, rgb = inputs(4)
    for reach, stops in ((3.0, True), (1.0, False)):
        runner = PolicyRunner(model, cfg, options=RunnerOptions(stop_max_range_m=reach))
        runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
        assert (runner.step(rgb[0, 0].numpy()).action == Action.STOP) is stops
