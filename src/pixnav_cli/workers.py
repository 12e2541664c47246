"""`WorkerPool`: spawn worker processes that cannot hang their parent or outlive it.

`multiprocessing.Pool` waits forever for the result of a worker that died (killed for memory, a crash
in a C extension) and can hang in `terminate()` while workers are still starting. This pool is small
on purpose: a task queue, a result queue, and a parent that checks its workers while it waits.

- A worker that dies while the pool runs raises :class:`WorkerError` in the parent, naming its exit
  code, instead of a hang.
- Closing the pool (normally, on an exception or on Ctrl-C) stops the workers: a polite sentinel
  first, then SIGTERM, then SIGKILL, each with a short wait.
- Each worker watches its parent and exits within a second of the parent's death, even after a
  SIGKILL of the parent, which runs no cleanup (Linux: `PR_SET_PDEATHSIG`; elsewhere a polling thread).

Tasks are `fn(arg)` calls of a module-level `fn`; results come back by task id (`result(i)`) or in
completion order (`completed()`).

`RayPool` has the same four calls and runs the tasks as Ray tasks on a cluster (`executor.kind: ray`);
`open_pool` picks one from the config. Callers keep their results in task order, so a run's output is
the same on either.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Any

from pixnav_cli.errors import InputError, PixnavError


class WorkerError(PixnavError):
    """A worker process died or failed in a way that is not one of our own errors."""


def _watch_parent(parent_pid: int) -> None:
    """Exit this worker as soon as its parent is gone (the parent may have been SIGKILLed)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: the kernel kills us when the parent dies
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)

    def poll() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=poll, name="parent-watch", daemon=True).start()


def _worker_main(tasks, results, parent_pid: int, initializer) -> None:
    _watch_parent(parent_pid)
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):  # Ctrl-C, and a scheduler's stop sent to the whole process group,
        if hasattr(signal, name):  # are the parent's to handle: it commits what is done and stops us (SIGKILL last)
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    os.environ["OMP_NUM_THREADS"] = "1"  # one BLAS/OpenMP thread per worker: the workers fill the cores
    os.environ["MKL_NUM_THREADS"] = "1"
    if initializer is not None:
        initializer()
    while True:
        item = tasks.get()
        if item is None:
            return
        task_id, fn, arg = item
        try:
            results.put((task_id, True, fn(arg)))
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
            try:
                results.put((task_id, False, exc))
            except Exception:  # the exception itself does not pickle
                results.put((task_id, False, WorkerError(f"worker failed: {traceback.format_exc(limit=3)}")))


def describe_exit(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        hint = " (the kernel kills for memory with SIGKILL: try fewer --workers)" if -code == signal.SIGKILL else ""
        return f"killed by {name}{hint}"
    return f"exit code {code}"


#: pipe capacity asked for the result queue (Linux; the default is 64 kB): a result of many megabytes (a
#: block of frames) then crosses in a few reads, not hundreds (measured: the parent's CPU for a 13.8 MB
#: result 47 -> 25 ms). Capped by /proc/sys/fs/pipe-max-size, 1 MB by default.
RESULT_PIPE_BYTES = 1 << 20


def _widen_pipe(q) -> None:
    """Ask for a larger pipe under a multiprocessing queue; keep the default where that is not possible."""
    reader = getattr(q, "_reader", None)
    if sys.platform != "linux" or reader is None:
        return
    try:
        import fcntl

        fcntl.fcntl(reader.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), RESULT_PIPE_BYTES)
    except OSError:  # above the system's limit, or not a pipe: the default size works, only slower
        pass


class WorkerPool:
    """`workers` spawn processes running module-level functions. Use as a context manager."""

    def __init__(self, workers: int, initializer: Callable[[], None] | None = None, poll_s: float = 0.2) -> None:
        ctx = mp.get_context("spawn")
        self._tasks = ctx.Queue()
        self._results = ctx.Queue()
        _widen_pipe(self._results)
        self._poll_s = poll_s
        self._done: dict[int, tuple[bool, Any]] = {}
        self._pending: set[int] = set()
        self._next_id = 0
        self._procs = [
            ctx.Process(target=_worker_main, args=(self._tasks, self._results, os.getpid(), initializer), daemon=True)
            for _ in range(max(1, workers))
        ]
        for p in self._procs:
            p.start()

    @property
    def cpus(self) -> int:
        """Worker processes: how many tasks run at once."""
        return len(self._procs)

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> int:
        task_id = self._next_id
        self._next_id += 1
        self._pending.add(task_id)
        self._tasks.put((task_id, fn, arg))
        return task_id

    def _receive(self) -> None:
        """Wait for one result; raise WorkerError if a worker died meanwhile."""
        while True:
            try:
                task_id, ok, value = self._results.get(timeout=self._poll_s)
            except queue.Empty:
                dead = [p for p in self._procs if p.exitcode is not None]
                if dead:
                    raise WorkerError(f"a worker process died ({describe_exit(dead[0].exitcode)}); "
                                      "rerun the command (add --resume where it has one)") from None
                continue
            self._pending.discard(task_id)
            self._done[task_id] = (ok, value)
            return

    def _unwrap(self, task_id: int) -> Any:
        ok, value = self._done.pop(task_id)
        if not ok:
            raise value
        return value

    def result(self, task_id: int) -> Any:
        """The result of task `task_id` (its exception re-raised here)."""
        while task_id not in self._done:
            self._receive()
        return self._unwrap(task_id)

    def completed(self) -> Iterator[Any]:
        """Results of every submitted task, in completion order."""
        while self._pending or self._done:
            if not self._done:
                self._receive()
            yield self._unwrap(next(iter(self._done)))

    def close(self, grace_s: float = 2.0) -> None:
        """Stop every worker: a sentinel, then SIGTERM, then SIGKILL. Never blocks for long."""
        for _ in self._procs:
            try:
                self._tasks.put_nowait(None)
            except Exception:  # noqa: BLE001 - a broken queue: the signals below still stop them
                break
        if self._pending:  # work is still queued or running: do not wait for it
            grace_s = 0.0
        deadline = time.monotonic() + grace_s
        for p in self._procs:
            p.join(max(0.0, deadline - time.monotonic()))
        for stop in (lambda p: p.terminate(), lambda p: p.kill()):
            alive = [p for p in self._procs if p.is_alive()]
            for p in alive:
                stop(p)
            for p in alive:
                p.join(1.0)
        for q in (self._tasks, self._results):
            q.cancel_join_thread()  # never block interpreter exit on a queue's feeder thread
            q.close()

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


RAY_INSTALL_HINT = "--executor ray needs Ray: pip install 'pixnav-cli[ray]'"


def _ray_call(fn: Callable[[Any], Any], arg: Any) -> Any:
    """The Ray task: one `fn(arg)` (Ray gives a task with num_cpus=1 one OpenMP thread)."""
    return fn(arg)


class RayPool:
    """Tasks as Ray tasks: joins the cluster at `address` (see `executor.ray_address`), or starts a local
    one, which `close` stops again. A task whose worker or node dies is rerun up to `max_retries` times;
    after that, or when the driver loses the cluster, the caller gets a WorkerError naming the fix."""

    def __init__(self, address: str | None = None, cpus_per_task: float = 1.0, max_retries: int = 3) -> None:
        try:
            import ray
        except ImportError:
            raise InputError(RAY_INSTALL_HINT) from None
        import logging

        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            _check_reachable(address)  # ray.init retries an unreachable address for minutes
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                         configure_logging=True)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                where = address or "a local cluster"
                if "token" in str(exc).lower():  # Ray >= 2.61 clusters require a token by default
                    raise WorkerError(f"the Ray cluster at {where} needs its authentication token: run `ray get-auth-token` "
                                      "on its head node and put the token in ~/.ray/auth_token here (or set RAY_AUTH_TOKEN)") from None
                raise WorkerError(f"cannot join the Ray cluster at {where} ({str(exc).splitlines()[0][:120]}): start one "
                                  "with `ray start --head`, or check --ray-address") from None
        self._task = ray.remote(num_cpus=cpus_per_task, max_retries=max_retries, retry_exceptions=False)(_ray_call)
        self._refs: dict[int, Any] = {}
        self._next_id = 0

    @property
    def cpus(self) -> int:
        """CPUs of the cluster (what `workers: 0` means on Ray)."""
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> int:
        task_id = self._next_id
        self._next_id += 1
        self._refs[task_id] = self._task.remote(fn, arg)
        return task_id

    def _get(self, ref) -> Any:
        ray = self._ray
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # the task raised: re-raise its own exception here
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            raise cause from None
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError, ray.exceptions.ObjectLostError,
                ray.exceptions.RaySystemError) as exc:
            raise WorkerError(f"a Ray task failed after its retries ({type(exc).__name__}); rerun the command "
                              "(add --resume where it has one)") from None

    def result(self, task_id: int) -> Any:
        return self._get(self._refs.pop(task_id))

    def completed(self) -> Iterator[Any]:
        ids = {ref: i for i, ref in self._refs.items()}
        while ids:
            done, _ = self._ray.wait(list(ids), num_returns=1)
            i = ids.pop(done[0])
            self._refs.pop(i, None)
            yield self._get(done[0])

    def close(self) -> None:
        for ref in self._refs.values():
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - already finished, or the cluster is gone
                pass
        self._refs.clear()
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_reachable(address: str | None, timeout_s: float = 5.0) -> None:
    """For a HOST:PORT or ray://HOST:PORT address: refuse at once when nothing listens there."""
    import socket

    if not address or address == "auto":
        return
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"--ray-address {address}: give auto, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise WorkerError(f"cannot join the Ray cluster at {address} ({exc.strerror or type(exc).__name__}): start one "
                          "with `ray start --head`, or check --ray-address") from None


def check_executor(executor) -> None:
    """Refuse, before any work, an executor whose package is missing."""
    import importlib.util

    if executor.kind == "ray" and importlib.util.find_spec("ray") is None:
        raise InputError(RAY_INSTALL_HINT)


def open_pool(executor, workers: int) -> WorkerPool | RayPool:
    """The pool `executor` (an `ExecutorConfig`) asks for, with `workers` local processes (ignored by Ray,
    whose cluster sets the parallelism)."""
    if executor.kind == "ray":
        return RayPool(executor.ray_address, executor.ray_cpus_per_task, executor.ray_max_retries)
    return WorkerPool(workers)
