"""`pixnav sweep-camera`: zero-shot robustness to the camera's height and field of view (paper Table 2)."""

from __future__ import annotations

from pathlib import Path

import typer

from pixnav_cli.cli.common import EXECUTOR_HELP, RAY_ADDRESS_HELP, console, out, resolve_config
from pixnav_cli.cli.eval import POLICY_HELP, eval_progress

app = typer.Typer()


@app.callback(invoke_without_command=True)
def sweep_cmd(
    ctx: typer.Context,
    policy: str = typer.Option("pretrained", "--policy", "-p", help=POLICY_HELP),
    height: list[float] = typer.Option([], "--height", help="Camera height to try, metres, repeatable (default grid: 0.48 1.28)"),
    hfov: list[float] = typer.Option([], "--hfov", help="Horizontal FOV to try, degrees, repeatable (default grid: 60 100)"),
    split: str | None = typer.Option(None, "--split", help="House split: val or test (eval.split)"),
    episodes: int | None = typer.Option(None, "--episodes", "-n", help="Episodes per level and camera (eval.episodes)"),
    level: list[str] = typer.Option([], "--level", help="Goal-distance level 1-3 or 3-5, repeatable (eval.levels)"),
    seed: int | None = typer.Option(None, "--seed", help="Episode-set seed (eval.seed)"),
    houses: int | None = typer.Option(None, "--houses", help="Distinct houses to draw from (eval.houses)"),
    protocol: str | None = typer.Option(None, "--protocol", help="strict or pixnav-official (eval.protocol)"),
    max_steps: int | None = typer.Option(None, "--max-steps", help="Most actions per episode (eval.max_steps)"),
    workers: int | None = typer.Option(None, "--workers", "-j", help="Worker processes, 0 = all cores (eval.workers)"),
    executor: str | None = typer.Option(None, "--executor", help=EXECUTOR_HELP),
    ray_address: str | None = typer.Option(None, "--ray-address", help=RAY_ADDRESS_HELP),
    report: Path = typer.Option(Path("sweep.json"), "--report", "-o", help="Write the sweep JSON here"),
    plot: Path = typer.Option(Path("sweep.png"), "--plot", help="Write the sweep plot (PNG) here"),
    html_dir: Path | None = typer.Option(None, "--html", help="Write a self-contained HTML report (plot, tables, every episode) into this folder"),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON"),
) -> None:
    """Evaluate one policy under the baseline camera and each height/FOV variation; the model is not retrained."""
    from pixnav_cli.evaluation.evaluate import write_report
    from pixnav_cli.evaluation.plot import plot_sweep
    from pixnav_cli.evaluation.sweep import camera_grid, sweep_camera
    from pixnav_cli.paths import check_out_file, make_out_dir
    from pixnav_cli.policy.registry import check_policy_name

    cfg = resolve_config(ctx, eval__split=split, eval__episodes=episodes, eval__levels=level or None, eval__seed=seed,
                         eval__houses=houses, eval__protocol=protocol, eval__max_steps=max_steps, eval__workers=workers, executor__kind=executor, executor__ray_address=ray_address)
    check_policy_name(policy)
    cameras = camera_grid(cfg, height, hfov)
    check_out_file(report, "--report")  # checked before the first camera is evaluated
    check_out_file(plot, "--plot")
    if html_dir is not None:
        make_out_dir(html_dir, "--html")
    console.print("cameras: " + ", ".join(c.label + (" (baseline)" if c.baseline else "") for c in cameras))
    with eval_progress(f"sweep {policy}", len(cameras) * cfg.eval.episodes * len(cfg.eval.levels)) as update:
        result = sweep_camera(cfg, policy, cameras, progress=update)
    console.print(f"report: {write_report(result, report)}")
    console.print(f"plot: {plot_sweep(result, plot)}")
    if html_dir is not None:
        from pixnav_cli.evaluation.html import write_sweep_html

        console.print(f"html: {write_sweep_html(result, html_dir, plot)}")
    if as_json:
        import json

        table = [{k: c[k] for k in ("height_m", "hfov_deg", "baseline", "levels", "relative_to_baseline")} for c in result["cameras"]]
        out.print_json(json.dumps(table))
    else:
        out.print(sweep_table(result))


def sweep_table(result: dict):
    """The paper's Table 2 layout: one row per camera, SR/SPL/DTG per level, change vs the baseline."""
    from rich.table import Table

    proto = result["protocol"]
    levels = list(result["cameras"][0]["levels"])
    t = Table(title=f"camera sweep: {result['policy']['name']} ({proto['name']} protocol, {proto['split']} split, "
              f"{proto['episodes_per_level']} episodes per level)", title_justify="left")
    t.add_column("height\nm", justify="right")
    t.add_column("HFOV\ndeg", justify="right")
    for lv in levels:
        for m in ("SR %", "SPL %", "DTG m"):
            t.add_column(f"{lv} m\n{m}", justify="right")
    for cam in result["cameras"]:
        cells = [f"{cam['height_m']:.2f}", f"{cam['hfov_deg']:g}"]
        for lv in levels:
            s, rel = cam["levels"][lv], cam["relative_to_baseline"][lv]
            for key, scale in (("sr", 100), ("spl", 100), ("dtg_m", 1)):
                v = s[key]
                text = "-" if v is None or v != v else (f"{scale * v:.1f}" if scale == 100 else f"{v:.2f}")
                if not cam["baseline"] and rel[key] is not None:
                    text += f"\n{100 * rel[key]:+.0f}%"
                cells.append(text)
        t.add_row(*cells, style="bold" if cam["baseline"] else None)
    return t
