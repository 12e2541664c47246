"""WorkerPool: errors come back, a dead worker is an error (not a hang), workers die with their parent."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from pixnav_cli.errors import InputError
from pixnav_cli.workers import WorkerError, WorkerPool


def square(x):
    return x * x


def fail(msg):
    raise InputError(msg)


def die(_):
    os.kill(os.getpid(), signal.SIGKILL)


def test_results_by_id_and_in_completion_order():
    with WorkerPool(2) as pool:
        ids = [pool.submit(square, i) for i in range(6)]
        assert [pool.result(i) for i in reversed(ids)] == [25, 16, 9, 4, 1, 0]
        for i in range(3):
            pool.submit(square, i)
        assert sorted(pool.completed()) == [0, 1, 4]


def test_a_task_error_is_reraised_with_its_type():
    with WorkerPool(1) as pool:
        with pytest.raises(InputError, match="bad pixel"):
            pool.result(pool.submit(fail, "bad pixel"))
        assert pool.result(pool.submit(square, 3)) == 9  # the worker survives its task's error


def test_a_killed_worker_is_an_error_not_a_hang():
    t0 = time.monotonic()
    with WorkerPool(2) as pool:
        with pytest.raises(WorkerError, match="SIGKILL.*fewer --workers"):
            pool.result(pool.submit(die, None))
    assert time.monotonic() - t0 < 30


def test_workers_exit_when_their_parent_is_sigkilled(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(os.path.dirname(__file__))!r})
        from pixnav_cli.workers import WorkerPool
        from test_workers import square
        pool = WorkerPool(2)
        pool.result(pool.submit(square, 2))
        print(" ".join(str(p.pid) for p in pool._procs), flush=True)
        time.sleep(600)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in parent.stdout.readline().split()]
    assert len(pids) == 2
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in alive if _alive(p)]
    assert not alive, f"workers {alive} outlived their SIGKILLed parent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (dead, not yet reaped by init) counts as gone
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


def test_close_stops_workers_busy_on_long_tasks():
    t0 = time.monotonic()
    pool = WorkerPool(2)
    pool.result(pool.submit(square, 1))
    for _ in range(4):
        pool.submit(time.sleep, 60)
    pool.close()
    assert time.monotonic() - t0 < 20
    assert not any(p.is_alive() for p in pool._procs)


@pytest.mark.skipif(sys.platform != "linux", reason="pipe sizes are a Linux setting")
def test_the_result_pipe_is_widened_for_large_results():
    import fcntl

    from pixnav_cli.workers import RESULT_PIPE_BYTES

    limit = int(open("/proc/sys/fs/pipe-max-size").read())
    with WorkerPool(1) as pool:
        size = fcntl.fcntl(pool._results._reader.fileno(), getattr(fcntl, "F_GETPIPE_SZ", 1032))
        assert size >= min(RESULT_PIPE_BYTES, limit)
        big = pool.submit(bytes, 3_000_000)  # a result of several pipe-fulls still arrives whole
        assert pool.result(big) == bytes(3_000_000)
