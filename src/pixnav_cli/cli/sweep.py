"""`pixnav sweep-camera`: zero-shot robustness to the camera's height and field of view (paper Table 2).

The library is imported in the command body (as in `cli.eval`: it loads numpy, scipy and the simulator)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from pixnav_cli.cli.common import console, out, resolve_config
from pixnav_cli.cli.eval import POLICY_HELP, Split, episode_flags, eval_overrides
from pixnav_cli.cli.progress import eval_progress
from pixnav_cli.cli.tables import sweep_table
from pixnav_cli.errors import InputError
from pixnav_cli.paths import check_out_file, make_out_dir

app = typer.Typer()


@app.callback(invoke_without_command=True)
@episode_flags
def sweep_cmd(
    ctx: typer.Context,
    policy: str = typer.Option("pretrained", "--policy", "-p", help=POLICY_HELP),
    height: list[float] = typer.Option([], "--height", help="Camera height to try, metres, repeatable (default grid: 0.48 1.28)"),
    hfov: list[float] = typer.Option([], "--hfov", help="Horizontal FOV to try, degrees, repeatable (default grid: 60 100)"),
    split: Split = None,
    episodes: int | None = typer.Option(None, "--episodes", "-n", help="Episodes per level and camera (eval.episodes)"),
    report: Path = typer.Option(Path("sweep.json"), "--report", "-o", help="Write the sweep JSON here"),
    plot: Path = typer.Option(Path("sweep.png"), "--plot", help="Write the sweep plot (PNG) here"),
    html_dir: Path | None = typer.Option(None, "--html", help="Write a self-contained HTML report (plot, tables, every episode) into this folder"),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON"),
    **flags: Any,
) -> None:
    """Evaluate one policy under the baseline camera and each height/FOV variation; the model is not retrained."""
    from pixnav_cli.evaluation.html import write_sweep_html
    from pixnav_cli.evaluation.sweep import camera_grid, run_sweep, sweep_plan
    from pixnav_cli.policy.registry import check_policy_name

    cfg = resolve_config(ctx, **eval_overrides(split, episodes, flags))
    check_policy_name(policy)
    cameras = camera_grid(cfg, height, hfov)
    check_out_file(report, "--report")  # checked before the first camera is evaluated
    check_out_file(plot, "--plot")
    if plot.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"--plot {plot}: the plot is an image, end its name in .png")
    if html_dir is not None:
        make_out_dir(html_dir, "--html")
    console.print("cameras: " + ", ".join(c.label + (" (baseline)" if c.baseline else "") for c in cameras))
    console.print(f"plan: {sweep_plan(cfg, cameras)}")
    with eval_progress(console, "sweep", len(cameras) * cfg.eval.episodes * len(cfg.eval.levels)) as update:
        result = run_sweep(cfg, policy, cameras, report, plot, progress=update)  # both rewritten after each camera
    console.print(f"report: {report}")
    console.print(f"plot: {plot}")
    if html_dir is not None:
        console.print(f"html: {write_sweep_html(result, html_dir, plot)}")
    if as_json:
        table = [{k: c[k] for k in ("height_m", "hfov_deg", "baseline", "levels", "relative_to_baseline")} for c in result["cameras"]]
        out.print_json(json.dumps(table))
    else:
        out.print(sweep_table(result))
