"""Episode groups run in one process (row by row, so progress moves per episode) or in a spawn pool
(`pixnav_cli.workers`: one BLAS thread per worker, an error rather than a hang when a worker dies), or as
Ray tasks on a cluster (`executor.kind: ray`).

Each group is a list of episode keys that share a house (one house build per group); results come back
per group in any order, and callers sort rows by key, so the output does not depend on the worker count.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from pixnav_cli.config.executor import ExecutorConfig
from pixnav_cli.workers import check_executor, open_pool


def run_groups(
    run_group: Callable[[tuple], list[dict]],
    make_task: Callable[[list], tuple],
    groups: Sequence[list],
    workers: int,
    on_rows: Callable[[list[dict]], None],
    executor: ExecutorConfig | None = None,
) -> None:
    """Call `run_group(make_task(group))` for every group; `run_group` must be a module-level function.
    With `executor.kind: ray` the groups run as Ray tasks (`workers` is then the cluster's business)."""
    check_executor(executor or ExecutorConfig())
    if not groups:
        return
    ray = executor is not None and executor.kind == "ray"
    if workers <= 1 and not ray:
        for group in groups:
            for key in group:
                on_rows(run_group(make_task([key])))
        return
    tasks = [make_task(list(g)) for g in groups]
    with open_pool(executor or ExecutorConfig(), min(workers, len(tasks))) as pool:
        for task in tasks:
            pool.submit(run_group, task)
        for rows in pool.completed():
            on_rows(rows)
