"""`executor.kind: ray` against a real single-node Ray cluster on 127.0.0.1 (2 CPUs): the same store and
the same reports as the local executor; resume after a killed driver; a killed worker is retried."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from pixnav_cli.config import with_overrides
from pixnav_cli.data.generate import generate
from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.evaluate import evaluate
from pixnav_cli.evaluation.sweep import CameraSetting, sweep_camera
from pixnav_cli.workers import WorkerError, check_executor
from tests.data.test_generate import SMALL, assert_same_store
from tests.data.test_generate import small_cfg as gen_cfg
from tests.evaluation.conftest import small_cfg as eval_cfg
from tests.procs import kill_once_committed


def on_ray(cfg, address):
    return with_overrides(cfg, **{"executor.kind": "ray", "executor.ray_address": address})


@pytest.fixture(scope="module")
def local8(tmp_path_factory):
    path = tmp_path_factory.mktemp("rayref") / "ref.zarr"
    generate(gen_cfg("gen.episodes=8"), path)
    return path


def test_gen_on_ray_makes_the_local_store(ray_cluster, local8, tmp_path):
    stats = generate(on_ray(gen_cfg("gen.episodes=8"), ray_cluster), tmp_path / "ray.zarr")
    assert stats.episodes == 8
    assert_same_store(local8, tmp_path / "ray.zarr")


def _ray_workers_running_a_task() -> list[int]:
    """Pids of Ray worker processes that are running a task (Ray titles them `ray::_ray_call`)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if (d / "cmdline").read_bytes().startswith(b"ray::_ray_call"):
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds Ray's worker processes in /proc")
def test_a_killed_ray_worker_is_retried_and_the_store_is_unchanged(ray_cluster, local8, tmp_path):
    killed: list[int] = []
    stop = threading.Event()

    def kill_one() -> None:
        while not stop.is_set() and not killed:
            pids = _ray_workers_running_a_task()
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.05)

    t = threading.Thread(target=kill_one)
    t.start()
    try:
        generate(on_ray(gen_cfg("gen.episodes=8"), ray_cluster), tmp_path / "retried.zarr")
    finally:
        stop.set()
        t.join()
    assert killed, "no Ray task was seen running: the test did not kill anything"
    assert_same_store(local8, tmp_path / "retried.zarr")


def test_resume_after_killing_the_ray_driver(ray_cluster, local8, tmp_path):
    path = tmp_path / "killed.zarr"
    sets = sum((["--set", s] for s in SMALL), []) + ["--set", "gen.flush_frames=1"]
    cmd = [sys.executable, "-m", "pixnav_cli", *sets, "gen", "--episodes", "8", "--out", str(path),
           "--executor", "ray", "--ray-address", ray_cluster]
    assert kill_once_committed(cmd, path, at_least=2) < 8, "the run finished before it could be killed"
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert_same_store(local8, path)


def test_joining_without_the_clusters_token_is_one_line_naming_the_fix(ray_cluster, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH_TOKEN")}
    env["HOME"] = str(tmp_path)  # no ~/.ray/auth_token either
    cmd = [sys.executable, "-m", "pixnav_cli", *sum((["--set", s] for s in SMALL), []), "gen", "--episodes", "2",
           "--out", str(tmp_path / "never.zarr"), "--executor", "ray", "--ray-address", ray_cluster]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    import ray

    if tuple(int(p) for p in ray.__version__.split(".")[:2]) < (2, 61):
        pytest.skip(f"ray {ray.__version__} has no token authentication")
    assert res.returncode == 2, res.stderr
    assert "ray get-auth-token" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "never.zarr").exists()


def test_eval_and_sweep_on_ray_equal_local(ray_cluster, tiny_checkpoint):
    cfg = eval_cfg(**{"eval.episodes": 2, "eval.max_steps": 8, "eval.houses": 2, "eval.workers": 2})
    for policy in ("heuristic", str(tiny_checkpoint)):
        local, ray = evaluate(cfg, policy), evaluate(on_ray(cfg, ray_cluster), policy)
        assert ray["episodes"] == local["episodes"] and ray["levels"] == local["levels"]
    cams = [CameraSetting(0.88, 79.0, baseline=True), CameraSetting(0.48, 79.0)]
    local, ray = sweep_camera(cfg, "heuristic", cams), sweep_camera(on_ray(cfg, ray_cluster), "heuristic", cams)
    for key in ("levels", "relative_to_baseline", "episodes"):
        assert [c[key] for c in ray["cameras"]] == [c[key] for c in local["cameras"]]


def test_ray_refusals_name_the_fix(monkeypatch, tmp_path):
    import importlib.util

    cfg = on_ray(gen_cfg("gen.episodes=1"), "127.0.0.1:1")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(InputError, match=r"pip install 'pixnav-cli\[ray\]'"):
        check_executor(cfg.executor)
    with pytest.raises(InputError, match="needs Ray"):
        generate(cfg, tmp_path / "never.zarr")
    assert not (tmp_path / "never.zarr").exists()  # refused before anything was written
    monkeypatch.setattr(importlib.util, "find_spec", real)
    pytest.importorskip("ray")
    from pixnav_cli.workers import RayPool

    with pytest.raises(WorkerError, match="cannot join the Ray cluster at 127.0.0.1:1"):
        RayPool("127.0.0.1:1")


def untimed(x):
    """`x` without its wall-clock fields (`wall_s`, `mean_wall_s`), at any depth."""
    if isinstance(x, dict):
        return {k: untimed(v) for k, v in x.items() if "wall" not in k}
    return [untimed(v) for v in x] if isinstance(x, list) else x


def test_eval_objectnav_takes_the_executor_flags(ray_cluster, cli, runner, tmp_path):
    from tests.objectnav.conftest import TINY_SETS

    sets = [a for s in [*TINY_SETS, "objectnav.houses=2"] for a in ("--set", s)]
    args = ["eval", "--task", "objectnav", "--planner", "prior", "--perception", "sim", "--policy", "expert", "-n", "2",
            "--max-steps", "40", "--workers", "2"]
    reports = {}
    for kind in ("local", "ray"):
        reports[kind] = tmp_path / f"{kind}.json"
        extra = ["--executor", "ray", "--ray-address", ray_cluster] if kind == "ray" else []
        res = runner.invoke(cli, [*sets, *args, *extra, "--report", str(reports[kind])])
        assert res.exit_code == 0, res.output
    local, ray = (json.loads(reports[k].read_text()) for k in ("local", "ray"))
    assert (local["run"]["executor"], ray["run"]["executor"]) == ("local", "ray")  # the flag reached the run
    assert untimed(ray["episodes"]) == untimed(local["episodes"]) and untimed(ray["summary"]) == untimed(local["summary"])
    res = runner.invoke(cli, ["eval", "--task", "planner", "--executor", "ray"])
    assert res.exit_code == 2 and "planner task runs in one process" in res.output
    res = runner.invoke(cli, ["eval", "--task", "objectnav", "--policy", "expert", "--level", "1-3"])
    assert res.exit_code == 2 and "has no levels" in res.output
