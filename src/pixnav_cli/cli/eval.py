"""`pixnav eval`: pixel-goal evaluation of a checkpoint or a baseline (SR, SPL, DTG per level)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer

from pixnav_cli.cli.common import EXECUTOR_HELP, RAY_ADDRESS_HELP, console, out, resolve_config

app = typer.Typer()

POLICY_HELP = "pretrained (the shipped skill), expert, random, heuristic, or a checkpoint (.safetensors or run dir)"


@app.callback(invoke_without_command=True)
def eval_cmd(
    ctx: typer.Context,
    policy: str = typer.Option("pretrained", "--policy", "-p", help=POLICY_HELP + " (--task objectnav: the low-level policy)"),
    task: str = typer.Option("pixelnav", "--task", help="pixelnav (pixel goals), objectnav (the hierarchical agent) or planner (room localization/clustering)"),
    planner: list[str] = typer.Option([], "--planner", help="objectnav: llm, prior or random (objectnav.planner); planner: geometric and/or llm, repeatable"),
    perception: str | None = typer.Option(None, "--perception", help="objectnav/planner: vlm or sim (planner.perception)"),
    split: str | None = typer.Option(None, "--split", help="House split: val or test (eval.split)"),
    episodes: int | None = typer.Option(None, "--episodes", "-n", help="Episodes per level (eval.episodes)"),
    level: list[str] = typer.Option([], "--level", help="Goal-distance level 1-3 or 3-5, repeatable (eval.levels)"),
    seed: int | None = typer.Option(None, "--seed", help="Episode-set seed (eval.seed)"),
    houses: int | None = typer.Option(None, "--houses", help="Distinct houses to draw from (eval.houses)"),
    protocol: str | None = typer.Option(None, "--protocol", help="strict or pixnav-official (eval.protocol)"),
    max_steps: int | None = typer.Option(None, "--max-steps", help="Most actions per episode (eval.max_steps)"),
    workers: int | None = typer.Option(None, "--workers", "-j", help="Worker processes, 0 = all cores (eval.workers)"),
    executor: str | None = typer.Option(None, "--executor", help=EXECUTOR_HELP),
    ray_address: str | None = typer.Option(None, "--ray-address", help=RAY_ADDRESS_HELP),
    report: Path | None = typer.Option(None, "--report", "-o", help="Write the results JSON here"),
    videos: Path | None = typer.Option(None, "--videos", help="Write episode videos (VP9 WebM) into this folder"),
    html_dir: Path | None = typer.Option(None, "--html", help="Write a self-contained HTML report (index.html, videos, contact sheets) into this folder"),
    max_videos: int | None = typer.Option(None, "--max-videos", help="How many episode videos (eval.max_videos)"),
    as_json: bool = typer.Option(False, "--json", help="Print the level summaries as JSON"),
) -> None:
    """Evaluate a policy on pixel-goal episodes in unseen houses; the protocol is written into the report."""
    from pixnav_cli.paths import check_out_file, make_out_dir

    if report is not None:  # checked before any episode runs
        check_out_file(report, "--report")
    if html_dir is not None:
        make_out_dir(html_dir, "--html")
        videos = videos or html_dir / "videos"  # the page shows the videos
    if videos is not None:
        make_out_dir(videos, "--videos")
    if task != "pixelnav":  # docs/objectnav.md
        from pixnav_cli.objectnav import cli_support as on

        cfg = resolve_config(ctx, **on.task_flags(task, planner=planner, perception=perception, split=split, episodes=episodes,
                                                  seed=seed, houses=houses, protocol=protocol, max_steps=max_steps,
                                                  workers=workers, max_videos=max_videos))
        if task == "objectnav":
            on.run_objectnav(cfg, policy, report, videos, as_json, console, out, html_dir=html_dir)
        else:
            on.run_planner(cfg, report, as_json, console, out, html_dir=html_dir)
        return
    from pixnav_cli.evaluation.evaluate import evaluate, write_report
    from pixnav_cli.policy.registry import check_policy_name

    check_policy_name(policy)

    cfg = resolve_config(ctx, eval__split=split, eval__episodes=episodes, eval__levels=level or None, eval__seed=seed,
                         eval__houses=houses, eval__protocol=protocol, eval__max_steps=max_steps, eval__workers=workers, executor__kind=executor, executor__ray_address=ray_address,
                         eval__max_videos=max_videos)
    if cfg.eval.split == "train":
        console.print("[yellow]warning:[/] evaluating in training houses (--split train): use val or test for held-out numbers")
    total = cfg.eval.episodes * len(cfg.eval.levels)
    with eval_progress(f"eval {policy}", total) as update:
        result = evaluate(cfg, policy, video_dir=videos, progress=update)
    missing = sum(s["unsampled"] for s in result["levels"].values())
    if missing:
        console.print(f"[yellow]warning:[/] {missing} episode slots found no goal in range and are left out of the metrics")
    if report is not None:
        console.print(f"report: {write_report(result, report)}")
    if videos is not None:
        console.print(f"videos: {videos}")
    if html_dir is not None:
        from pixnav_cli.evaluation.html import write_html_report

        console.print(f"html: {write_html_report(result, html_dir)}")
    if as_json:
        import json

        out.print_json(json.dumps({"policy": result["policy"]["name"], "protocol": result["protocol"]["name"],
                                   "levels": result["levels"]}))
    else:
        out.print(results_table(result))


@contextmanager
def eval_progress(description: str, total: int):
    from pixnav_cli.cli.progress import bar

    with bar(console) as progress:
        task = progress.add_task(description, total=total, extra="")

        def update(p) -> None:
            rate = p.done / max(p.elapsed_s, 1e-9)
            progress.update(task, completed=p.done, extra=f"{rate:.2f} ep/s  SR so far {p.successes / max(p.done, 1):.0%}")

        yield update


def results_table(result: dict):
    from rich.table import Table

    proto = result["protocol"]
    t = Table(title=f"{result['policy']['name']}: {proto['name']} protocol, {proto['split']} split, seed {proto['seed']}",
              title_justify="left")
    for col in ("level", "n", "SR %\n95% CI", "SPL %\n95% CI", "DTG m\n95% CI", "steps", "bumps", "stop %"):
        t.add_column(col, justify="right")
    for name, s in result["levels"].items():
        t.add_row(
            f"{name} m",
            str(s["episodes"]),
            _pct(s["sr"], s["sr_ci95"]),
            _pct(s["spl"], s["spl_ci95"]),
            _num(s["dtg_m"], s["dtg_ci95"]),
            _num(s["mean_steps"], digits=1),
            _num(s["mean_collisions"], digits=1),
            _pct(s["stop_rate"]),
        )
    return t


def _ok(x) -> bool:
    return x is not None and x == x


def _pct(x, ci=None) -> str:
    if not _ok(x):
        return "-"
    text = f"{100 * x:.1f}"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        text += f"\n{100 * ci[0]:.1f}-{100 * ci[1]:.1f}"
    return text


def _num(x, ci=None, digits: int = 2) -> str:
    if not _ok(x):
        return "-"
    text = f"{x:.{digits}f}"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        text += f"\n{ci[0]:.2f}-{ci[1]:.2f}"
    return text
