"""`pixnav report`: evaluation reports as HTML; two reports compared episode by episode."""

from __future__ import annotations

from pathlib import Path

import typer

from pixnav_cli.cli.common import console, out
from pixnav_cli.errors import InputError
from pixnav_cli.paths import make_out_dir

app = typer.Typer()


def _writers() -> dict:
    """Report format -> the function that writes its page (a report with no format is a pixel-goal one)."""
    from pixnav_cli.evaluation import html
    from pixnav_cli.evaluation.evaluate import REPORT_FORMAT
    from pixnav_cli.evaluation.sweep import SWEEP_FORMAT
    from pixnav_cli.objectnav.benchmark import REPORT_FORMAT as OBJECTNAV_FORMAT
    from pixnav_cli.objectnav.planner_eval import REPORT_FORMAT as PLANNER_FORMAT

    return {REPORT_FORMAT: html.write_html_report, None: html.write_html_report, SWEEP_FORMAT: html.write_sweep_html,
            OBJECTNAV_FORMAT: html.write_objectnav_html, PLANNER_FORMAT: html.write_planner_html}


def _load(path: Path) -> dict:
    from pixnav_cli.evaluation.harness import read_report

    try:
        data = read_report(path)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"cannot read the report {path} ({exc.__class__.__name__}): pass a JSON written by `pixnav eval --report`") from None
    if not isinstance(data, dict) or "protocol" not in data or data.get("format") not in _writers() or not (
            {"episodes", "cameras", "panoramas"} & set(data)):
        raise InputError(f"{path} is not an evaluation report: pass a JSON written by `pixnav eval --report`")
    return data


def _agent_name(report: dict, path: Path) -> str:
    """The policy's name; for ObjectNav, planner + perception + policy."""
    if agent := report.get("agent"):
        return f"{agent.get('planner')}+{agent.get('perception')}+{agent.get('policy', {}).get('name')}"
    return report.get("policy", {}).get("name", path.stem)


@app.command("html")
def html_cmd(
    report: Path = typer.Argument(..., help="A report written by `pixnav eval --report`"),
    html_dir: Path = typer.Option(..., "--html", help="Folder to write index.html into"),
) -> None:
    """Write the HTML page of an existing evaluation report: pixel goals, ObjectNav, the planner score or a
    camera sweep (its videos are copied when the report has them)."""
    data = _load(report)
    make_out_dir(html_dir, "--html")
    console.print(f"html: {_writers()[data.get('format')](data, html_dir)}")


@app.command("compare")
def compare_cmd(
    a: Path = typer.Argument(..., help="First report (pixnav eval --report)"),
    b: Path = typer.Argument(..., help="Second report, on the same episodes"),
    html_dir: Path = typer.Option(Path("compare"), "--html", help="Folder to write index.html into"),
) -> None:
    """Paired per-episode outcomes of two evaluations on the same episode set."""
    from pixnav_cli.evaluation.html import compare_reports, write_comparison

    ra, rb = _load(a), _load(b)
    names = (_agent_name(ra, a), _agent_name(rb, b))
    if names[0] == names[1]:
        names = (f"{names[0]} ({a.stem})", f"{names[1]} ({b.stem})")
    comparison = compare_reports(ra, rb, names)  # refuses unpaired reports before --html is created
    page = write_comparison(comparison, make_out_dir(html_dir, "--html"))
    for k, v in comparison.counts.items():
        out.print(f"{k:>40}: {v}")
    out.print(f"{'exact McNemar p (two-sided)':>40}: {comparison.p_value:.3g}")
    console.print(f"html: {page}")
