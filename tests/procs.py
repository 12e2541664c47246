"""Helpers for tests that run real processes: a free port, stopping a server, killing a writer mid-run."""

import signal
import socket
import subprocess
import time


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen, grace_s: float = 10.0) -> None:
    """SIGTERM, then SIGKILL after `grace_s`."""
    proc.terminate()
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def kill_once_committed(cmd: list[str], store, at_least: int, env: dict | None = None, timeout_s: float = 180) -> int:
    """Start `cmd` (a `pixnav gen` writing `store`), SIGKILL it once `at_least` episodes are committed, and
    return how many were; the caller asserts it is short of the target (else the run finished first)."""
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.errors import StoreError

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        try:
            if TrajectoryStore.open(store).num_episodes >= at_least:
                break
        except StoreError:
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return TrajectoryStore.open(store).num_episodes
