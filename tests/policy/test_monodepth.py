"""model.runner.depth_estimator (issue #29's frozen-features lever, not in the paper): a depth estimator trained
on the simulator's depth fills a model.depth_input policy's depth planes from its RGB frames."""

import json

import numpy as np
import pytest
import torch

from pixnav_cli.config import with_overrides
from pixnav_cli.config.policy import RunnerOptions
from pixnav_cli.errors import ConfigError, InputError
from pixnav_cli.policy import monodepth
from pixnav_cli.policy.dataset import EpisodeDataset
from tests.policy.test_depth import _rgbd, sim_store  # noqa: F401 (a fixture)


def _estimator(seed=0):
    torch.manual_seed(seed)
    model = monodepth.DepthEstimator(width=4, input_size=(64, 48))
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():  # non-trivial BatchNorm statistics
        model.train()(torch.randint(0, 255, (4, 48, 64, 3), dtype=torch.uint8, generator=g), torch.tensor([[0.9, 80.0]] * 4))
    return model.eval()


def test_the_estimator_round_trips_and_a_foreign_file_is_refused_with_the_fix(tmp_path):
    from pixnav_cli.segmentation.model import SegNet, save_segmenter

    model = _estimator()
    path = monodepth.save_estimator(tmp_path / "e.safetensors", model, {"step": 3})
    back, meta = monodepth.read_estimator(path)
    rgb, cam = torch.randint(0, 255, (2, 48, 64, 3), dtype=torch.uint8), torch.tensor([[0.5, 70.0], [1.2, 95.0]])
    with torch.no_grad():
        torch.testing.assert_close(back(rgb, cam), model(rgb, cam))
        assert not torch.allclose(model(rgb, cam)[0], model(rgb, cam.flip(0))[0])  # the camera planes matter
    assert meta == {"step": 3}
    save_segmenter(tmp_path / "seg.safetensors", SegNet(width=4), {})
    with pytest.raises(InputError, match="not a pixnav depth estimator.*scripts/depth_estimator.py"):
        monodepth.read_estimator(tmp_path / "seg.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"not weights")
    with pytest.raises(InputError, match="scripts/depth_estimator.py"):
        monodepth.read_estimator(tmp_path / "junk.safetensors")
    with pytest.raises(InputError, match="no depth estimator at"):
        monodepth.read_estimator(tmp_path / "missing.safetensors")


def test_training_fits_the_rendered_depth_resumes_and_refuses_other_settings(sim_store, tmp_path):  # noqa: F811
    frames = monodepth.DepthFrames([sim_store], (48, 64), 64, tmp_path / "cache")
    ds = EpisodeDataset(sim_store, max_steps=64)
    assert frames.rgb.shape == (int(ds.lengths.sum()), 48, 64, 3) and frames.log_depth.shape == (len(frames.rgb), 48, 64)
    np.testing.assert_array_equal(frames.camera[0], ds.camera[0].astype(np.float32))
    torch.manual_seed(0)
    before = monodepth.score(monodepth.DepthEstimator(8, (64, 48)), frames)["abs_log"]
    kw = dict(steps=60, batch=16, width=8, eval_every=30, cache_dir=tmp_path / "cache", log=lambda m: None)
    best = monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "run", **kw)
    rows = [json.loads(r) for r in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [30, 60]
    model, meta = monodepth.read_estimator(best)
    after = monodepth.score(model, frames)["abs_log"]
    assert after < 0.6 * before and meta["val"]["abs_log"] == pytest.approx(after, abs=1e-4)
    again = monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "run", **kw)  # finished: nothing more
    assert again == best and len((tmp_path / "run" / "metrics.jsonl").read_text().splitlines()) == 2
    with pytest.raises(Exception, match="settings"):
        monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "run", **{**kw, "lr": 1e-4})


def test_the_runner_fills_the_depth_planes_from_the_rgb_frames(tiny_cfg, tmp_path):
    from pixnav_cli import odometry
    from pixnav_cli.policy.runner import PolicyRunner

    cfg, model, rgb, _ = _rgbd(tiny_cfg)
    est = _estimator()
    path = monodepth.save_estimator(tmp_path / "e.safetensors", est, {})
    runner = PolicyRunner(model, cfg, options=RunnerOptions(depth_estimator=str(path), walk_from_depth=True))
    assert not runner.uses_depth  # RGB in, so evaluation and robots give it no depth
    runner.reset(rgb[0, 0].numpy(), (37.0, 81.0))
    probs = np.stack([runner.step(f).probs for f in rgb[0].numpy()])
    cam = torch.tensor([[cfg.camera.height_m, cfg.camera.hfov_deg]] * rgb.shape[1])
    with torch.no_grad():
        planes = torch.exp(est(est.small(rgb[0]), cam))  # (T, 48, 64) metres at the model's input size
        full = model(rgb[:, 0], torch.tensor([[37.0, 81.0]]), rgb, depth_m=planes[None])
    np.testing.assert_allclose(probs, torch.softmax(full["action_logits"][0], -1).numpy(), atol=1e-5)
    measured = monodepth.EstimatedDepth(path).full(rgb[0, :1], (cfg.camera.height_m, cfg.camera.hfov_deg))
    assert measured.shape == (120, 160)
    np.testing.assert_allclose(runner.walker.reckoner.goal, odometry.goal_from_depth((37.0, 81.0), measured, cfg.camera.hfov_deg))


def test_an_estimator_is_refused_for_an_rgb_model_and_a_missing_file_before_any_episode(tiny_cfg, tmp_path):
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.runner import PolicyRunner

    path = monodepth.save_estimator(tmp_path / "e.safetensors", _estimator(), {})
    rgb_model = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model)).eval()
    with pytest.raises(ConfigError, match="needs a checkpoint with model.depth_input"):
        PolicyRunner(rgb_model, tiny_cfg, options=RunnerOptions(depth_estimator=str(path))).check_options()
    cfg, model, _, _ = _rgbd(tiny_cfg)
    with pytest.raises(InputError, match="no depth estimator at"):
        PolicyRunner(model, cfg, options=RunnerOptions(depth_estimator=str(tmp_path / "nope"))).check_options()


def test_a_policy_trains_on_the_estimators_planes_cached_by_its_hash(sim_store, tiny_cfg, tmp_path):  # noqa: F811
    from pixnav_cli.policy.train import train_policy

    path = monodepth.save_estimator(tmp_path / "e.safetensors", _estimator(), {})
    cfg = with_overrides(tiny_cfg, **{"model.runner.depth_estimator": str(path), "train.steps": 2,
                                      "model.input_width": 64, "model.input_height": 48})
    with pytest.raises(ConfigError, match="model.depth_input=true"):
        train_policy(cfg, sim_store, tmp_path / "run")
    cfg = with_overrides(cfg, **{"model.depth_input": True})
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    plain = with_overrides(cfg, **{"model.runner.depth_estimator": None})  # an RGB-D checkpoint trained on rendered depth
    init = save_checkpoint(tmp_path / "rgbd", PixNavPolicy(PixNavSizes.from_section(plain.model)), plain)
    train_policy(with_overrides(cfg, **{"train.init_from": str(init)}), sim_store, tmp_path / "run")
    caches = list((tmp_path / "run" / "depth-labels").glob("depth-estimated-*.npy"))
    assert len(caches) == 1 and monodepth.file_hash(path)[:16] in caches[0].name
    ds = EpisodeDataset(sim_store, max_steps=64)
    rgb = torch.from_numpy(monodepth._frames(ds, (48, 64)))
    with torch.no_grad():
        want = torch.exp(_estimator()(rgb, torch.from_numpy(monodepth._cameras(ds)))).numpy()
    np.testing.assert_allclose(np.load(caches[0]).astype(np.float32), want, rtol=2e-3)
    with pytest.raises(InputError, match="works at 64x48.*--size"):
        monodepth.estimated_depth_frames(ds, path, (72, 96), tmp_path / "other")


def test_heuristic_depth_with_an_estimator_walks_to_the_estimated_goal_from_rgb_alone(tiny_cfg, tmp_path):
    from pixnav_cli import odometry
    from pixnav_cli.policy.baselines import HeuristicDepthPolicy
    from pixnav_cli.policy.interface import EpisodeStart, uses_depth

    path = monodepth.save_estimator(tmp_path / "e.safetensors", _estimator(), {})
    cfg = with_overrides(tiny_cfg, **{"model.runner.depth_estimator": str(path)})
    pol = HeuristicDepthPolicy(cfg)
    assert not uses_depth(pol) and uses_depth(HeuristicDepthPolicy(tiny_cfg))
    assert pol.describe()["depth_estimator_sha256"] == monodepth.file_hash(path)
    rgb = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    pol.reset(EpisodeStart(first_rgb=rgb, goal_pixel=(80.0, 90.0), seed=0), None)
    est = monodepth.EstimatedDepth(path).full(torch.from_numpy(rgb)[None], (cfg.camera.height_m, cfg.camera.hfov_deg))
    np.testing.assert_allclose(pol.walker.reckoner.goal, odometry.goal_from_depth((80.0, 90.0), est, cfg.camera.hfov_deg))
    with pytest.raises(InputError, match="no depth estimator at"):
        HeuristicDepthPolicy(with_overrides(tiny_cfg, **{"model.runner.depth_estimator": str(tmp_path / "nope")}))


def test_heuristic_map_with_an_estimator_maps_each_rgb_frame_and_needs_no_depth(tiny_cfg, tmp_path):
    from pixnav_cli.actions import Action
    from pixnav_cli.policy.baselines import HeuristicMapPolicy
    from pixnav_cli.policy.interface import EpisodeStart, uses_depth

    path = monodepth.save_estimator(tmp_path / "e.safetensors", _estimator(), {})
    pol = HeuristicMapPolicy(with_overrides(tiny_cfg, **{"model.runner.depth_estimator": str(path)}))
    assert not uses_depth(pol) and pol.uses_frames
    from pixnav_cli.policy import mapwalk

    assert pol.describe()["map_range_m"] == mapwalk.ESTIMATED_RANGE_M  # an estimated depth maps nearer only
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    pol.reset(EpisodeStart(first_rgb=rgb, goal_pixel=(80.0, 90.0), seed=0), None)  # no first_depth
    assert pol.walker.max_range_m == mapwalk.ESTIMATED_RANGE_M
    assert pol.walker.obstacle_min_m == mapwalk.ESTIMATED_OBSTACLE_MIN_M
    seen = pol.walker.map.grid.copy()
    assert seen.any()  # the estimated depth of the first frame is in the map
    pol.act(rgb, False)
    pol.walker.reckoner.integrate(Action.TURN_LEFT, False)  # a new pose: the next frame lands elsewhere
    pol.act(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), False)
    assert (pol.walker.map.grid != seen).any()


def test_a_killed_estimator_run_resumes_to_the_uninterrupted_weights(sim_store, tmp_path, monkeypatch):  # noqa: F811
    from pixnav_cli import weights

    kw = dict(steps=20, batch=8, width=4, eval_every=10, cache_dir=tmp_path / "cache", log=lambda m: None)
    monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "whole", **kw)
    real = weights.replace_atomically

    def killing_replace(path, write, what=None):  # die right after the first checkpoint is in place
        out = real(path, write, what)
        if str(path).endswith("last.pt"):
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(weights, "replace_atomically", killing_replace)
    with pytest.raises(KeyboardInterrupt):
        monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "killed", **kw)
    monkeypatch.setattr(weights, "replace_atomically", real)
    monodepth.train_depth_estimator([sim_store], [sim_store], tmp_path / "killed", **kw)
    last = [torch.load(tmp_path / d / "last.pt", weights_only=False) for d in ("whole", "killed")]
    assert last[0]["step"] == last[1]["step"] == 20
    assert all(torch.equal(x, y) for x, y in zip(last[0]["model"].values(), last[1]["model"].values(), strict=True))
    assert [json.loads(r)["step"] for r in (tmp_path / "killed" / "metrics.jsonl").read_text().splitlines()] == [10, 20]
