"""The Stop module (model.runner.stop_module): labels, balanced batches, its file, training and the runner's veto."""

import json

import numpy as np
import pytest
import torch

from pixnav_cli import weights
from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.policy import RunnerOptions
from pixnav_cli.data.writer import TrajectoryWriter
from pixnav_cli.errors import InputError
from pixnav_cli.policy import stopper
from pixnav_cli.policy.runner import PolicyRunner
from pixnav_cli.policy.stopper import (
    StopFrames,
    StopNet,
    batch_indices,
    label_distances,
    read_stop_module,
    save_stop_module,
    summarise,
    train_stop_module,
)
from tests.policy.synthetic import synthetic_episode
from tests.policy.test_runner import inputs, make


def approach_store(path, episodes: int, seed: int = 0):
    """Synthetic episodes (a square that grows toward the goal) whose poses walk from 2.8 m to 0.4 m of the goal."""
    cfg = PixnavConfig()
    rng = np.random.default_rng(seed)
    with TrajectoryWriter.create(path, cfg, split="train") as w:
        for i in range(episodes):
            rec = synthetic_episode(rng, min_len=6, max_len=10)
            t = len(rec.action)
            rec.pose = np.zeros((t, 4), np.float32)
            rec.pose[:, 0] = np.linspace(0.0, 2.4, t)
            rec.goal_target = np.array([2.8, 0.0], np.float32)
            rec.episode_index = i
            w.append(rec)
    return path


@pytest.fixture(scope="module")
def approach(tmp_path_factory):
    root = tmp_path_factory.mktemp("stop")
    return approach_store(root / "train.zarr", 24, seed=0), approach_store(root / "val.zarr", 8, seed=1)


def test_labels_keep_a_gap_around_the_success_radius():
    got = label_distances(np.array([0.2, 0.85, 0.86, 1.0, 1.14, 1.15, 3.0, 3.01, np.inf]))
    assert got.tolist() == [1, 1, -2, -2, -2, 0, 0, -1, -1]


def test_frames_are_labelled_by_the_geodesic_the_success_test_measures(tmp_path):
    from pixnav_cli.config import load_config
    from pixnav_cli.data.generate import generate
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.sim.scenes import load_scene, scene_navgrid

    cfg = load_config(None, ["scene.max_rooms=4", "gen.episodes_per_house=4", "gen.houses=2", "gen.max_geodesic_m=3.5",
                             "gen.workers=1", "gen.episodes=3"])
    path = generate(cfg, tmp_path / "s.zarr") and tmp_path / "s.zarr"
    store = TrajectoryStore.open(path)
    ends, pose, target = store.episode_ends, store.read("data/pose", slice(0, None)), store.meta("goal_target")
    dist = stopper.frame_geodesics(path, ends, pose, target)
    grid = scene_navgrid(load_scene(cfg, "train", int(store.meta("house_index")[0])), cfg)
    assert np.isclose(dist[0], grid.geodesic(pose[0, :2].astype(float), target[0].astype(float)))
    straight = np.hypot(*(target[np.searchsorted(ends, np.arange(len(pose)), side="right")] - pose[:, :2]).T)
    assert np.all(dist >= straight - 1e-4) and np.all(dist[ends - 1] <= 1.0)  # the expert stops within success


def test_batches_are_balanced_and_a_pure_function_of_seed_and_step(approach):
    frames = StopFrames([approach[0]])
    counts = frames.counts()
    assert counts["frames"] == len(frames.rgb) and counts["stop"] > 0 and counts["hard"] > 0
    assert frames.rgb.shape[1:] == (72, 96, 3) and frames.goal.shape == (24, 72, 96, 3)
    a, b = batch_indices(frames, 3, 7, 32), batch_indices(frames, 3, 7, 32)
    assert np.array_equal(a, b) and not np.array_equal(a, batch_indices(frames, 3, 8, 32))
    assert (frames.label[a] == 1).sum() == 16 and (frames.label[a] != -2).all()


def test_summary_counts_precision_recall_and_hard_negatives():
    p = np.array([0.9, 0.8, 0.2, 0.7, 0.1, 0.6])
    y = np.array([1, 1, 1, 0, 0, -1])
    s = summarise(p, y)
    assert (s["recall"], s["precision"], s["hard_negative_rate"]) == (round(2 / 3, 4), 0.5, 0.5)


def test_file_round_trip_and_refusals(tmp_path):
    torch.manual_seed(0)
    model = StopNet(width=4).eval()
    path = save_stop_module(tmp_path / "stop.safetensors", model, {"step": 3})
    back, meta = read_stop_module(path)
    rgb = torch.randint(0, 255, (2, 72, 96, 3), dtype=torch.uint8)
    args = (rgb, rgb.flip(0), torch.tensor([[10.0, 60.0], [150.0, 100.0]]), (120, 160), torch.zeros(2, 6))
    assert meta == {"step": 3} and torch.allclose(model(*args), back(*args))
    (tmp_path / "junk.safetensors").write_bytes(b"not a file")
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(1)}, str(tmp_path / "other.safetensors"), metadata={"format": "pixnav-segmenter"})
    for bad, words in [("missing.safetensors", "no Stop module"), ("junk.safetensors", "not a readable"),
                       ("other.safetensors", "not a pixnav Stop module")]:
        with pytest.raises(InputError, match=words):
            read_stop_module(tmp_path / bad)


def test_training_learns_and_refuses_a_folder_of_other_settings(approach, tmp_path):
    train, val = approach
    best = train_stop_module([train], [val], tmp_path / "run", steps=60, batch=16, width=4, eval_every=30, log=lambda m: None)
    rows = [json.loads(r) for r in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [30, 60] and max(r["val_balanced_accuracy"] for r in rows) > 0.6
    _, meta = read_stop_module(best)
    assert meta["train_counts"]["stop"] > 0 and meta["val"]["balanced_accuracy"] == max(r["val_balanced_accuracy"] for r in rows)
    with pytest.raises(InputError, match="other settings"):
        train_stop_module([train], [val], tmp_path / "run", steps=90, batch=16, width=4, eval_every=30, log=lambda m: None)


def test_resume_from_a_checkpoint_gives_the_uninterrupted_weights(approach, tmp_path, monkeypatch):
    train, val = approach
    kw = dict(steps=40, batch=16, width=4, eval_every=20, log=lambda m: None)
    train_stop_module([train], [val], tmp_path / "whole", **kw)
    saves = []
    real = weights.replace_atomically  # the training loops' checkpoint (weights.record_eval)

    def killing_replace(path, write, what=None):  # die right after the first checkpoint is in place
        out = real(path, write, what)
        saves.append(path)
        if str(path).endswith("last.pt"):
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(weights, "replace_atomically", killing_replace)
    with pytest.raises(KeyboardInterrupt):
        train_stop_module([train], [val], tmp_path / "killed", **kw)
    monkeypatch.setattr(weights, "replace_atomically", real)
    with open(tmp_path / "killed" / "metrics.jsonl", "a") as f:  # a row logged after the checkpoint is logged again
        f.write(json.dumps({"step": 30}) + "\n")
    train_stop_module([train], [val], tmp_path / "killed", **kw)
    last = [torch.load(tmp_path / d / "last.pt", weights_only=False) for d in ("whole", "killed")]
    assert last[0]["step"] == last[1]["step"] == 40
    assert all(torch.equal(x, y) for x, y in zip(last[0]["model"].values(), last[1]["model"].values(), strict=True))
    steps = [json.loads(r)["step"] for r in (tmp_path / "killed" / "metrics.jsonl").read_text().splitlines()]
    assert steps == [20, 40]


class _Judge:
    """A Stop module that says what it is told (the runner's side of the veto is what is tested here)."""

    def __init__(self, p):
        self.p, self.asked = p, 0

    def reset(self, first_rgb, goal_pixel):
        pass

    def p_arrived(self, rgb, odo):
        self.asked += 1
        return self.p


@pytest.mark.parametrize("p, vetoed", [(0.1, True), (0.9, False)])
def test_runner_masks_the_models_stop_while_the_module_says_not_there(tiny_cfg, monkeypatch, p, vetoed):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    goal_rgb, gp, rgb = inputs(3)
    judge = _Judge(p)
    monkeypatch.setattr(PolicyRunner, "_judge", lambda self: judge)
    runner = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_module="given"))
    runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    out = runner.step(rgb[0, 0].numpy())
    assert (out.action != Action.STOP) == vetoed and judge.asked == 1
    assert runner.events == [f"Stop {'vetoed' if vetoed else 'kept'} by the Stop module at step 1 (p = {p:.2f})"]
    only_stop = np.zeros(6, bool)
    only_stop[Action.STOP] = True  # when Stop is all the mask allows, the module is not asked
    assert runner.step(rgb[0, 1].numpy(), action_mask=only_stop).action == Action.STOP and judge.asked == 1


def test_runner_loads_a_real_module_file_once(tiny_cfg, tmp_path):
    path = save_stop_module(tmp_path / "stop.safetensors", StopNet(width=4).eval(), {})
    model = make(tiny_cfg)
    goal_rgb, gp, rgb = inputs(2)
    runners = [PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_module=str(path))) for _ in range(2)]
    for r in runners:
        r.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
        r.step(rgb[0, 0].numpy())
    assert runners[0].judge is runners[1].judge and 0.0 <= runners[0].judge.p_arrived(rgb[0, 1].numpy(), np.zeros(6)) <= 1.0
    bad = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_module=str(tmp_path / "none.safetensors")))
    with pytest.raises(InputError, match="scripts/stop_module.py"):
        bad.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    assert stopper.INPUT_SIZE == runners[0].judge.model.input_size


def test_with_an_approach_the_module_judges_where_the_stop_would_happen(tiny_cfg, monkeypatch):
    model = make(tiny_cfg)
    with torch.no_grad():  # a model that always wants to Stop
        model.action_head.bias[Action.STOP] = 50.0
    goal_rgb, gp, rgb = inputs(5)
    judge = _Judge(0.1)
    monkeypatch.setattr(PolicyRunner, "_judge", lambda self: judge)
    runner = PolicyRunner(model, tiny_cfg, options=RunnerOptions(stop_module="given", stop_ahead_steps=2))
    runner.reset(goal_rgb[0].numpy(), tuple(gp[0].tolist()))
    acts = [runner.step(rgb[0, i].numpy()).action for i in range(4)]
    # two steps of approach (not asked), the Stop at its end vetoed, then a new approach begins
    assert acts[:2] == [Action.MOVE_AHEAD, Action.MOVE_AHEAD] and acts[2] != Action.STOP and judge.asked == 1
    assert acts[3] == Action.MOVE_AHEAD
    judge.p = 0.9
    assert [runner.step(rgb[0, 4].numpy()).action for _ in range(2)] == [Action.MOVE_AHEAD, Action.STOP]
