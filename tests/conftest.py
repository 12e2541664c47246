"""Shared fixtures."""

import builtins

import pytest
from typer.testing import CliRunner

from tests.procs import free_port, stop


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


@pytest.fixture
def hide_module(monkeypatch):
    """`hide_module("irobot_edu_sdk")`: importing that package (or a submodule) raises ImportError from now
    on in this test, as on a machine without the extra, even when it is installed and already imported."""
    real_import = builtins.__import__

    def hide(prefix: str) -> None:
        def importer(name, *args, **kwargs):
            if name.startswith(prefix):
                raise ImportError(name)
            return real_import(name, *args, **kwargs)

        monkeypatch.setattr(builtins, "__import__", importer)

    return hide


@pytest.fixture
def cli():
    from pixnav_cli.cli.main import app

    return app


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny-preset PixNav checkpoint, weights from torch.manual_seed(0) (enough to exercise the
    runner end to end; tests/evaluation/test_pinned_results.py pins what it does)."""
    import torch

    from pixnav_cli.config import load_config, with_overrides
    from pixnav_cli.policy.checkpoint import save_checkpoint
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    torch.manual_seed(0)
    cfg = with_overrides(load_config(), **{"model.preset": "tiny"})
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny", model, cfg, {"step": 0})


@pytest.fixture(scope="session")
def s3_server():
    """A real S3-compatible server (moto's standalone server) on 127.0.0.1, for the process's lifetime;
    yields its endpoint URL. The test's AWS settings come from `s3_env`."""
    import subprocess
    import sys
    import time
    import urllib.request

    pytest.importorskip("moto.server", reason="needs the dev extras: moto[server]")
    pytest.importorskip("s3fs", reason="needs the s3 extra: s3fs")
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 60
    while True:
        try:
            urllib.request.urlopen(url, timeout=1)
            break
        except OSError:
            if proc.poll() is not None or time.time() > deadline:
                proc.kill()
                raise RuntimeError("moto's S3 server did not start") from None
            time.sleep(0.2)
    try:
        yield url
    finally:
        stop(proc)


@pytest.fixture
def s3_env(s3_server, monkeypatch):
    """AWS settings that point boto, s3fs and child processes at the test server; yields a fresh bucket."""
    import uuid

    import boto3

    env = {"AWS_ENDPOINT_URL": s3_server, "AWS_ACCESS_KEY_ID": "test", "AWS_SECRET_ACCESS_KEY": "test",
           "AWS_DEFAULT_REGION": "us-east-1"}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    monkeypatch.delenv("AWS_PROFILE", raising=False)
    bucket = f"pixnav-{uuid.uuid4().hex[:12]}"
    boto3.client("s3").create_bucket(Bucket=bucket)
    return bucket


@pytest.fixture(scope="session")
def ray_cluster(tmp_path_factory):
    """A real single-node Ray cluster on 127.0.0.1 with 2 CPUs (`ray start --head --block`), stopped at the
    end of the session; yields its address (HOST:PORT)."""
    import os
    import secrets
    import shutil
    import signal
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    pytest.importorskip("ray", reason="needs the ray extra: pip install 'pixnav-cli[ray]'")
    ray_bin = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    port = free_port()
    address = f"127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("ray") / "head.log"
    # Ray >= 2.61 turns token authentication on by default: the head and this process (the driver, and the
    # pixnav processes the tests start) share one throwaway token through the environment, never ~/.ray
    token = secrets.token_hex(32)
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
    os.environ["RAY_AUTH_TOKEN"] = token
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    with open(log, "w") as fh:
        proc = subprocess.Popen([ray_bin, "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
                                 "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats"],
                                stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    deadline = time.time() + 120
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                break
        except OSError:
            if proc.poll() is not None or time.time() > deadline:
                os.killpg(proc.pid, signal.SIGKILL) if proc.poll() is None else None
                raise RuntimeError(f"ray start did not come up: {log.read_text()[-2000:]}") from None
            time.sleep(0.5)
    try:
        yield address
    finally:
        proc.send_signal(signal.SIGTERM)  # `ray start --block` stops the processes it started
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        # ray start records the cluster for later ray.init() calls without an address; it is gone now
        current = Path("/tmp/ray/ray_current_cluster")
        try:
            if current.read_text().strip().endswith(f":{port}"):
                current.unlink()
        except OSError:
            pass
