"""Rich progress bars shared by long-running commands (chatter goes to stderr)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Column
from rich.text import Text


class DescriptionColumn(ProgressColumn):
    """The task's description on one line, cut short with an ellipsis when the terminal is narrow."""

    def __init__(self) -> None:
        super().__init__(table_column=Column(no_wrap=False, overflow="ellipsis"))  # wrapable: rich narrows it first

    def render(self, task) -> Text:
        return Text(task.description, style="bold", no_wrap=True, overflow="ellipsis")


def bar(console: Console) -> Progress:
    """Description, bar, done/total, the caller's text, elapsed time, ETA. In a narrow terminal only the
    description and the bar give way (rich narrows the wrapable columns first); the numbers keep their digits."""
    whole = Column(no_wrap=True)
    return Progress(
        DescriptionColumn(),
        BarColumn(),
        MofNCompleteColumn(table_column=whole),
        TextColumn("{task.fields[extra]}", table_column=whole),
        TimeElapsedColumn(table_column=whole),
        TextColumn("ETA", table_column=whole),
        TimeRemainingColumn(table_column=whole),
        console=console,
        transient=False,
    )


@contextmanager
def task_bar(console: Console, description: str, total: int) -> Iterator[Callable[..., None]]:
    """One bar; yields `update(completed, extra=None, restart=False)` (extra None keeps the last text;
    restart: `completed` was done before this run, so the ETA's speed starts counting from there)."""
    with bar(console) as progress:
        task = progress.add_task(description, total=total, extra="")
        updated = False

        def update(completed: int, extra: str | None = None, restart: bool = False) -> None:
            nonlocal updated
            updated = True
            fields = {"extra": extra} if extra is not None else {}
            if restart:
                progress.reset(task, completed=completed, **fields)
            else:
                progress.update(task, completed=completed, **fields)

        try:
            yield update
        except BaseException:
            if not updated:  # refused before any work: the error is the one line shown, the bar is taken away
                progress.live.transient = True
            raise


@contextmanager
def gen_progress(console: Console, total: int) -> Iterator:
    """The bar of `pixnav gen`: this run's episodes and frames per second (a resumed store's earlier
    episodes are not counted as this run's speed)."""
    with task_bar(console, "episodes", total) as update:
        first = True

        def on_progress(p) -> None:
            nonlocal first
            if first and p.resumed_episodes:
                update(p.resumed_episodes, restart=True)
            first = False
            if p.episodes == p.resumed_episodes:  # no episode of this run's yet: no speed to show
                update(p.episodes, f"discarded {p.discards}" if p.discards else None)
                return
            rate = (p.episodes - p.resumed_episodes) / max(p.elapsed_s, 1e-9)
            fps = (p.frames - p.resumed_frames) / max(p.elapsed_s, 1e-9)
            update(p.episodes, f"{rate:.1f} ep/s {fps:.0f} frames/s discarded {p.discards}")

        yield on_progress


@contextmanager
def eval_progress(console: Console, description: str, total: int, *, rates: bool = True) -> Iterator:
    """The bar of an evaluation, fed `evaluation.harness.EvalProgress`: episodes per second and the
    success rate so far (`rates=False`: the count alone, for runs without successes)."""
    with task_bar(console, description, total) as update:

        def on_progress(p) -> None:
            rate = p.done / max(p.elapsed_s, 1e-9)
            update(p.done, f"{rate:.2f} ep/s  SR so far {p.successes / max(p.done, 1):.0%}" if rates else None)

        yield on_progress


@contextmanager
def train_progress(console: Console, total: int) -> Iterator:
    """The bar of `pixnav train`, fed train_policy's on_step(step, total, metrics)."""
    with task_bar(console, "train", total) as update:

        def on_step(step: int, total: int, metrics: dict | None) -> None:
            info = None
            if metrics:
                track = f" track {metrics['track_px']:.1f}px" if "track_px" in metrics else ""
                info = f"loss {metrics['loss']:.3f} acc {metrics['action_acc']:.2f}{track} {metrics['samples_per_s']:.1f} ep/s"
            update(step, info)

        yield on_step
