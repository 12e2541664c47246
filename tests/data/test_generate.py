"""Generation: store invariants, determinism across workers, resume after a real kill, refusals, replay."""

import os
import subprocess
import sys

import numpy as np
import pytest
import zarr

from pixnav_cli.actions import Action
from pixnav_cli.config import load_config
from pixnav_cli.data.generate import generate
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.store import DATA_FIELDS, META_FIELDS, TrajectoryStore
from pixnav_cli.errors import StoreError
from tests.procs import kill_once_committed

SMALL = [
    "scene.max_rooms=4",
    "gen.episodes_per_house=4",
    "gen.houses=3",
    "gen.max_geodesic_m=3.5",
    "gen.workers=1",
]


def small_cfg(*extra: str):
    return load_config(None, SMALL + list(extra))


def arrays(path):
    root = zarr.open_group(str(path), mode="r")
    return {k: root[k][:] for k in [f"data/{n}" for n in DATA_FIELDS] + [f"meta/{n}" for n in META_FIELDS] + ["meta/episode_ends"]}


def assert_same_store(a, b):
    xa, xb = arrays(a), arrays(b)
    for k in xa:
        np.testing.assert_array_equal(xa[k], xb[k], err_msg=k)


@pytest.fixture(scope="module")
def store6(tmp_path_factory):
    path = tmp_path_factory.mktemp("gen") / "s.zarr"
    stats = generate(small_cfg("gen.episodes=6"), path)
    assert stats.episodes == 6
    return path


def test_store_invariants(store6):
    store = TrajectoryStore.open(store6)
    assert store.num_episodes == 6
    rep = verify_store(store)
    assert rep.ok, rep.violations
    for i in range(store.num_episodes):
        rec = store.read_episode(i)
        assert rec.action[-1] == Action.STOP
        np.testing.assert_array_equal(rec.distance, np.arange(rec.length - 1, -1, -1))
        assert rec.track_visible[0] and np.allclose(rec.track[0], rec.goal_pixel, atol=0.1)
        assert not rec.collided.any()
        assert 0.5 <= rec.geodesic_m <= 3.5
    stats = store.attrs["stats"]
    assert stats["episodes"] == 6 and stats["attempts"] >= 6


def test_verify_catches_a_violation(store6, tmp_path):
    import shutil

    bad = tmp_path / "bad.zarr"
    shutil.copytree(store6, bad)
    root = zarr.open_group(str(bad), mode="r+")
    track = root["data/track"][:]
    track[3] += 7.0
    root["data/track"][:] = track
    rep = verify_store(TrajectoryStore.open(bad))
    assert not rep.ok and any("projection" in v for v in rep.violations)


def test_replaying_actions_reaches_the_goal(store6):
    from pixnav_cli.sim.camera import AgentPose
    from pixnav_cli.sim.house import generate_house
    from pixnav_cli.sim.world import World

    store = TrajectoryStore.open(store6)
    cfg = store.config
    rec = store.read_episode(2)
    house = generate_house(store.split, rec.house_index, cfg.scene)
    with World(house, cfg) as world:
        world.reset(AgentPose(*map(float, rec.pose[0])))
        for k, a in enumerate(rec.action[:-1]):
            np.testing.assert_allclose(
                [world.pose.x, world.pose.y, world.pose.yaw, world.pose.pitch], rec.pose[k], atol=1e-4
            )
            assert not world.step(Action(int(a))).collided
        final = np.array([world.pose.x, world.pose.y])
        assert world.navgrid.geodesic(final, rec.goal_target) <= cfg.gen.success_distance_m


def test_frames_are_those_of_rendering_step_by_step():
    """rollout_expert plans the walk first and renders its poses afterwards: the frames must be the ones
    that rendering after each step gives (the stored float32 poses are too coarse to check this by replay)."""
    from pixnav_cli.data.episodes import derive_seed, rollout_expert, sample_episode
    from pixnav_cli.data.generate import house_index_for_block
    from pixnav_cli.sim.house import generate_house
    from pixnav_cli.sim.world import World

    cfg = small_cfg()
    house = house_index_for_block(cfg, 0)
    with World(generate_house(cfg.scene.split, house, cfg.scene), cfg) as world:
        for index in range(3):
            seed = derive_seed(cfg.gen.seed, index)
            spec, first = sample_episode(world, np.random.default_rng(seed), cfg, (0.5, 3.5), split=cfg.scene.split,
                                         house_index=house, episode_seed=seed)
            rec = rollout_expert(world, spec, cfg, first_obs=first)
            world.reset(spec.start)
            for k, a in enumerate(rec.action):
                np.testing.assert_array_equal(world.render(semantic=False).rgb, rec.rgb[k])
                world.step(Action(int(a)))


def test_a_discarded_walk_costs_no_renders(monkeypatch):
    """The expert walks on the nav grid alone, so an episode it gives up on is never rendered."""
    from pixnav_cli.data import episodes
    from pixnav_cli.data.expert import ExpertFailure, ShortestPathExpert
    from pixnav_cli.data.generate import run_attempt

    cfg = small_cfg()
    kept = run_attempt(cfg, 0)
    assert kept.record is not None and kept.renders >= kept.record.rgb.shape[0]
    act, calls = ShortestPathExpert.act, []

    def stalls_late(self, pose):
        calls.append(pose)
        if len(calls) == 5:
            raise ExpertFailure("stuck")
        return act(self, pose)

    monkeypatch.setattr(ShortestPathExpert, "act", stalls_late)
    renders = []
    monkeypatch.setattr(episodes, "goal_visibility", lambda *a: renders.append(1) or (np.zeros(2, np.float32), True))
    dropped = run_attempt(cfg, 0)
    assert dropped.record is None and dropped.reason == "stuck"
    assert dropped.renders == kept.renders - kept.record.rgb.shape[0] + 1  # only the start's frame
    assert renders == []


def test_same_dataset_for_any_worker_count(store6, tmp_path):
    generate(small_cfg("gen.episodes=6", "gen.workers=2"), tmp_path / "w2.zarr")
    assert_same_store(store6, tmp_path / "w2.zarr")


def test_the_last_block_is_shared_out(tmp_path, monkeypatch):
    """At the end of a run a block is cut into smaller tasks for the workers; the store stays the same."""
    from pixnav_cli.data import generate as gen_mod

    submitted = []
    real_open = gen_mod.open_pool

    def spying_open(executor, workers):
        pool = real_open(executor, workers)
        submit = pool.submit

        def spy(fn, arg):
            submitted.append(arg[1:3])
            return submit(fn, arg)

        pool.submit = spy
        return pool

    monkeypatch.setattr(gen_mod, "open_pool", spying_open)
    cfg = ["gen.episodes_per_house=10", "gen.episodes=9"]
    generate(small_cfg(*cfg, "gen.workers=2"), tmp_path / "two.zarr")
    assert submitted[:2] == [(0, 5), (5, 9)], submitted  # 9 wanted: 5 attempts, then the 4 still needed, not one task of 10
    generate(small_cfg(*cfg), tmp_path / "one.zarr")
    assert_same_store(tmp_path / "two.zarr", tmp_path / "one.zarr")


def test_resume_after_a_real_kill(store6, tmp_path):
    path = tmp_path / "killed.zarr"
    sets = sum((["--set", s] for s in SMALL), [])
    sets += ["--set", "gen.flush_frames=1"]  # commit every episode, so a kill lands between commits
    cmd = [sys.executable, "-m", "pixnav_cli", *sets, "gen", "--episodes", "6", "--out", str(path)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    done = kill_once_committed(cmd, path, at_least=1, env=env)  # at least one episode committed, not all
    assert done < 6, "the run finished before it could be killed; the test needs a bigger run"
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert_same_store(store6, path)


def test_resume_refuses_a_different_config(store6, tmp_path):
    import shutil

    copy = tmp_path / "c.zarr"
    shutil.copytree(store6, copy)
    with pytest.raises(StoreError, match="different config"):
        generate(small_cfg("gen.episodes=8", "camera.hfov_deg=90"), copy, resume=True)
    with pytest.raises(StoreError, match="--resume"):
        generate(small_cfg("gen.episodes=8"), copy)


def test_resume_extends_to_more_episodes(store6, tmp_path):
    import shutil

    copy = tmp_path / "more.zarr"
    shutil.copytree(store6, copy)
    generate(small_cfg("gen.episodes=7"), copy, resume=True)
    store = TrajectoryStore.open(copy)
    assert store.num_episodes == 7
    np.testing.assert_array_equal(store.meta("episode_seed")[:6], TrajectoryStore.open(store6).meta("episode_seed"))


def test_gen_refuses_foreign_store(tmp_path):
    g = zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w")
    g.attrs["format"] = "not-ours"
    with pytest.raises(StoreError, match="not a pixnav trajectory store"):
        generate(small_cfg("gen.episodes=2"), tmp_path / "foreign.zarr", resume=True)


def interrupt_creation(monkeypatch, cfg, out) -> None:
    """Stop `generate(cfg, out)` as a kill would, between its arrays and their attributes (after 5 arrays)."""
    import zarr.core.group as zgroup

    made = []
    real = zgroup.Group.create_array

    def create_array(self, *a, **k):
        if len(made) == 5:
            raise KeyboardInterrupt
        made.append(a)
        return real(self, *a, **k)

    with monkeypatch.context() as m:  # undoes this patch only, not the caller's (an S3 test's environment)
        m.setattr(zgroup.Group, "create_array", create_array)
        with pytest.raises(KeyboardInterrupt):
            generate(cfg, out)


def test_resume_restarts_a_store_whose_creation_was_interrupted(store6, tmp_path, monkeypatch):
    """Killed while it made its arrays, before their attributes: no episodes, so --resume starts it again
    (it was refused as foreign, and a rerun recipe stopped there)."""
    path = tmp_path / "s.zarr"
    interrupt_creation(monkeypatch, small_cfg("gen.episodes=6"), path)
    with pytest.raises(StoreError, match="holds no episodes yet.*interrupted.*--resume"):
        TrajectoryStore.open(path)
    with pytest.raises(StoreError, match="already exists"):  # without --resume, nothing is deleted
        generate(small_cfg("gen.episodes=6"), path)
    generate(small_cfg("gen.episodes=6"), path, resume=True)
    assert_same_store(path, store6)


def test_resume_never_restarts_a_store_that_holds_rows(store6, tmp_path):
    import json
    import shutil

    copy = tmp_path / "copy.zarr"
    shutil.copytree(store6, copy)
    meta = json.loads((copy / "zarr.json").read_text())
    meta["attributes"] = {}  # its attributes lost, its arrays full
    (copy / "zarr.json").write_text(json.dumps(meta))
    with pytest.raises(StoreError, match="not a pixnav trajectory store"):
        generate(small_cfg("gen.episodes=6"), copy, resume=True)
    assert zarr.open_group(str(copy), mode="r")["data/rgb"].shape[0] > 0  # the frames are still there
    chunks = sorted(p.relative_to(copy) for p in (copy / "data" / "rgb").rglob("*") if p.is_file())
    for lost in ("data/zarr.json", "zarr.json"):  # metadata lost over real chunks: still no restart
        (copy / lost).unlink()
        with pytest.raises(StoreError):
            generate(small_cfg("gen.episodes=6"), copy, resume=True)
        assert sorted(p.relative_to(copy) for p in (copy / "data" / "rgb").rglob("*") if p.is_file()) == chunks


def test_resume_never_restarts_an_empty_array_with_chunk_files(tmp_path, monkeypatch):
    path = tmp_path / "s.zarr"
    interrupt_creation(monkeypatch, small_cfg("gen.episodes=6"), path)
    stray = path / "data" / "rgb" / "c" / "0"
    stray.parent.mkdir(parents=True)
    stray.write_bytes(b"someone's bytes")
    with pytest.raises(StoreError):
        generate(small_cfg("gen.episodes=6"), path, resume=True)
    assert stray.read_bytes() == b"someone's bytes"


def test_cli_gen_info_verify_show(runner, cli, tmp_path):
    sets = sum((["--set", s] for s in SMALL), [])
    path = tmp_path / "cli.zarr"
    res = runner.invoke(cli, [*sets, "gen", "--episodes", "2", "--out", str(path), "--json"])
    assert res.exit_code == 0, res.output
    assert '"episodes": 2' in res.stdout
    res = runner.invoke(cli, ["data", "info", str(path)])
    assert res.exit_code == 0 and "episodes" in res.stdout
    res = runner.invoke(cli, ["data", "verify", str(path)])
    assert res.exit_code == 0 and "ok" in res.stdout
    res = runner.invoke(cli, ["data", "show", str(path), "--episode", "1", "--out", str(tmp_path / "ep.png")])
    assert res.exit_code == 0, res.output
    import cv2

    img = cv2.imread(str(tmp_path / "ep.png"))
    assert img is not None and img.shape[0] > 120 and img.std() > 5
    res = runner.invoke(cli, ["data", "show", str(path), "--episode", "9"])
    assert res.exit_code == 2 and "out of range" in res.output


def test_the_gen_bar_shows_this_runs_speed_after_a_resume():
    import io

    from rich.console import Console

    from pixnav_cli.cli.progress import gen_progress
    from pixnav_cli.data.generate import GenProgress

    out = io.StringIO()
    with gen_progress(Console(file=out, width=200, force_terminal=False), 1000) as on_progress:
        on_progress(GenProgress(557, 1000, 6783, 4, 0.1, resumed_episodes=556, resumed_frames=6771))
        on_progress(GenProgress(636, 1000, 7771, 4, 10.0, resumed_episodes=556, resumed_frames=6771))
    assert "8.0 ep/s 100 frames/s" in out.getvalue()  # 80 episodes, 1,000 frames in 10 s; not 636 / 10 s


def test_a_resumed_run_reports_the_stored_episodes_before_its_first_new_one(store6, tmp_path):
    import shutil

    copy = tmp_path / "copy.zarr"
    shutil.copytree(store6, copy)
    seen = []
    generate(small_cfg("gen.episodes=6"), copy, resume=True, progress=seen.append)  # already complete
    assert [(p.episodes, p.resumed_episodes, p.elapsed_s) for p in seen] == [(6, 6, 0.0)]
    seen.clear()
    generate(small_cfg("gen.episodes=7"), copy, resume=True, progress=seen.append)
    assert (seen[0].episodes, seen[0].resumed_episodes) == (6, 6) and seen[-1].episodes == 7
