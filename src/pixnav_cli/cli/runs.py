"""`pixnav runs show`: training runs as a summary table and a PNG of their curves (from metrics.jsonl)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from pixnav_cli.cli.common import console, out
from pixnav_cli.cli.tables import runs_table
from pixnav_cli.paths import check_out_file

app = typer.Typer()


@app.command("show")
def show(
    runs: list[Path] = typer.Argument(..., help="Run directories written by `pixnav train --out DIR` (or their metrics.jsonl)"),
    plot: Path = typer.Option(Path("curves.png"), "--plot", "-o", help="Write the curves (PNG) here"),
    as_json: bool = typer.Option(False, "--json", help="Print the summaries as JSON"),
) -> None:
    """Summarise training runs and draw their curves: loss, accuracy, track error, learning rate, speed."""
    from pixnav_cli.policy.curves import load_run, plot_runs

    check_out_file(plot, "--plot")
    loaded = [load_run(r) for r in runs]
    summaries = [r.summary() for r in loaded]
    path = plot_runs(loaded, plot)
    if as_json:
        out.print_json(json.dumps({"runs": summaries, "plot": str(path)}))
        return
    out.print(runs_table(summaries))
    console.print(f"curves: {path}")
