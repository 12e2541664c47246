"""Episode groups run in one process (row by row, so progress moves per episode) or in a spawn pool.

Each group is a list of episode keys that share a house (one house build per group); results come back
per group in any order, and callers sort rows by key, so the output does not depend on the worker count.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence


def worker_init() -> None:
    """One BLAS/OpenMP thread per worker: the workers already fill the cores."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"


def run_groups(
    run_group: Callable[[tuple], list[dict]],
    make_task: Callable[[list], tuple],
    groups: Sequence[list],
    workers: int,
    on_rows: Callable[[list[dict]], None],
) -> None:
    """Call `run_group(make_task(group))` for every group; `run_group` must be a module-level function."""
    if not groups:
        return
    if workers <= 1:
        for group in groups:
            for key in group:
                on_rows(run_group(make_task([key])))
        return
    tasks = [make_task(list(g)) for g in groups]
    with mp.get_context("spawn").Pool(min(workers, len(tasks)), initializer=worker_init) as pool:
        for rows in pool.imap_unordered(run_group, tasks):
            on_rows(rows)
