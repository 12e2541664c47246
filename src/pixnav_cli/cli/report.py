"""`pixnav report`: evaluation reports as HTML; two reports compared episode by episode."""

from __future__ import annotations

from pathlib import Path

import typer

from pixnav_cli.cli.common import console, out
from pixnav_cli.errors import InputError
from pixnav_cli.paths import make_out_dir

app = typer.Typer()


def _load(path: Path) -> dict:
    from pixnav_cli.evaluation.harness import read_report

    try:
        data = read_report(path)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"cannot read the report {path} ({exc.__class__.__name__}): pass a JSON written by `pixnav eval --report`") from None
    if not isinstance(data, dict) or "episodes" not in data or "protocol" not in data:
        raise InputError(f"{path} is not a pixel-goal evaluation report: pass a JSON written by `pixnav eval --report`")
    return data


@app.command("html")
def html_cmd(
    report: Path = typer.Argument(..., help="A report written by `pixnav eval --report`"),
    html_dir: Path = typer.Option(..., "--html", help="Folder to write index.html into"),
) -> None:
    """Write the HTML page of an existing evaluation report (its videos are copied when the report has them)."""
    from pixnav_cli.evaluation.html import write_html_report

    data = _load(report)
    make_out_dir(html_dir, "--html")
    console.print(f"html: {write_html_report(data, html_dir)}")


@app.command("compare")
def compare_cmd(
    a: Path = typer.Argument(..., help="First report (pixnav eval --report)"),
    b: Path = typer.Argument(..., help="Second report, on the same episodes"),
    html_dir: Path = typer.Option(Path("compare"), "--html", help="Folder to write index.html into"),
) -> None:
    """Paired per-episode outcomes of two evaluations on the same episode set."""
    from pixnav_cli.evaluation.html import compare_reports, write_comparison

    ra, rb = _load(a), _load(b)
    names = (ra.get("policy", {}).get("name", a.stem), rb.get("policy", {}).get("name", b.stem))
    if names[0] == names[1]:
        names = (f"{names[0]} ({a.stem})", f"{names[1]} ({b.stem})")
    comparison = compare_reports(ra, rb, names)  # refuses unpaired reports before --html is created
    page = write_comparison(comparison, make_out_dir(html_dir, "--html"))
    for k, v in comparison.counts.items():
        out.print(f"{k:>40}: {v}")
    console.print(f"html: {page}")
