"""`pixnav data info|verify|show`: look at a trajectory store."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from pixnav_cli.cli.common import console, out

app = typer.Typer(no_args_is_help=True)
STORE_HELP = "Store: a directory or s3://bucket/prefix"


@app.command("info")
def info(store: str = typer.Argument(..., help=STORE_HELP), as_json: bool = typer.Option(False, "--json")) -> None:
    """Counts, length histogram, action distribution and disk size."""
    from pixnav_cli.cli.tables import info_table
    from pixnav_cli.data.inspect import store_info
    from pixnav_cli.data.store import TrajectoryStore

    data = store_info(TrajectoryStore.open(store))
    out.print_json(json.dumps(data)) if as_json else out.print(info_table(data))


@app.command("verify")
def verify(
    store: str = typer.Argument(..., help=STORE_HELP),
    max_episodes: int | None = typer.Option(None, "--max-episodes", help="Check only the first N episodes"),
) -> None:
    """Check every invariant of the store format; exit 1 on a violation."""
    from pixnav_cli.data.inspect import verify_store
    from pixnav_cli.data.store import TrajectoryStore

    rep = verify_store(TrajectoryStore.open(store), max_episodes=max_episodes)
    for v in rep.violations:
        out.print(f"[red]violation:[/] {v}", highlight=False)
    for note in rep.notes:
        console.print(f"note: {note}", highlight=False)
    if not rep.ok:
        console.print(f"[red]{len(rep.violations)} violation(s)[/] in {rep.checked_episodes} episodes checked")
        raise typer.Exit(1)
    out.print(f"[green]ok[/]: {rep.checked_episodes} episodes satisfy every invariant")


@app.command("show")
def show(
    store: str = typer.Argument(..., help=STORE_HELP),
    episode: int = typer.Option(0, "--episode", "-e", help="Episode index"),
    out_path: Path = typer.Option(Path("episode.png"), "--out", "-o", help=".mp4/.avi video or .png/.jpg contact sheet"),
    fps: int = typer.Option(4, "--fps", help="Video frames per second"),
) -> None:
    """Draw an episode: frames with the goal's tracked pixel, plus its top-down path."""
    from pixnav_cli.data.show import render_episode
    from pixnav_cli.data.store import TrajectoryStore

    path = render_episode(TrajectoryStore.open(store), episode, out_path, fps=fps)
    out.print(str(path))
