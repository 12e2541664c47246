"""`pixnav eval`: pixel-goal evaluation of a checkpoint or a baseline (SR, SPL, DTG per level); with `--task`,
object navigation or the planner's room scores.

The library is imported in the command bodies: it loads numpy, scipy and the simulator (seconds), which
`pixnav --help` should not pay.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from pixnav_cli.cli.common import EXECUTOR_HELP, RAY_ADDRESS_HELP, console, out, resolve_config
from pixnav_cli.cli.progress import eval_progress
from pixnav_cli.cli.tables import objectnav_table, planner_table, results_table
from pixnav_cli.errors import ConfigError, unknown_name
from pixnav_cli.paths import check_out_file, make_out_dir

if TYPE_CHECKING:
    from pixnav_cli.evaluation.harness import EpisodeTask

app = typer.Typer()

POLICY_HELP = "pretrained (the shipped skill), expert, random, heuristic, heuristic-depth, heuristic-map, or a checkpoint (.safetensors or run dir)"
TASKS = ("pixelnav", "objectnav", "planner")

# the flags `pixnav eval` and `pixnav sweep-camera` share
Split = Annotated[str | None, typer.Option("--split", help="House split: val or test (eval.split)")]
Levels = Annotated[list[str], typer.Option("--level", help="Goal-distance level 1-3 or 3-5, repeatable (eval.levels)")]
Seed = Annotated[int | None, typer.Option("--seed", help="Episode-set seed (eval.seed)")]
Houses = Annotated[int | None, typer.Option("--houses", help="Distinct houses to draw from (eval.houses)")]
ProtocolName = Annotated[str | None, typer.Option("--protocol", help="strict or pixnav-official (eval.protocol)")]
MaxSteps = Annotated[int | None, typer.Option("--max-steps", help="Most actions per episode (eval.max_steps)")]
Workers = Annotated[int | None, typer.Option("--workers", "-j", help="Worker processes, 0 = all cores (eval.workers)")]
Executor = Annotated[str | None, typer.Option("--executor", help=EXECUTOR_HELP)]
RayAddress = Annotated[str | None, typer.Option("--ray-address", help=RAY_ADDRESS_HELP)]

#: the shared flags after --episodes, in help order: parameter -> (annotation, default)
EPISODE_FLAGS: dict[str, tuple[Any, Any]] = {
    "level": (Levels, []), "seed": (Seed, None), "houses": (Houses, None), "protocol": (ProtocolName, None),
    "max_steps": (MaxSteps, None), "workers": (Workers, None), "executor": (Executor, None),
    "ray_address": (RayAddress, None),
}


def episode_flags(command: Callable) -> Callable:
    """Give `command` the shared episode-set flags (EPISODE_FLAGS) right after its `episodes` parameter;
    it receives them in its `**flags`. typer reads the signature, so each flag is written once for both
    `eval` and `sweep-camera`, and their --help lists it in the same place."""
    sig = inspect.signature(command, eval_str=True)
    own = [p.replace(kind=p.KEYWORD_ONLY) for p in sig.parameters.values() if p.kind is not p.VAR_KEYWORD]
    at = [p.name for p in own].index("episodes") + 1
    shared = [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=d, annotation=a) for n, (a, d) in EPISODE_FLAGS.items()]
    command.__signature__ = sig.replace(parameters=[*own[:at], *shared, *own[at:]])
    command.__annotations__ = {**command.__annotations__, **{n: a for n, (a, _) in EPISODE_FLAGS.items()}}
    return command


def eval_overrides(split: str | None, episodes: int | None, flags: dict[str, Any]) -> dict[str, Any]:
    """`resolve_config` keywords ('__' for '.') of the pixel-goal episode set, from the shared flags."""
    return dict(eval__split=split, eval__episodes=episodes, eval__levels=flags["level"] or None, eval__seed=flags["seed"],
                eval__houses=flags["houses"], eval__protocol=flags["protocol"], eval__max_steps=flags["max_steps"],
                eval__workers=flags["workers"], executor__kind=flags["executor"], executor__ray_address=flags["ray_address"])


@app.callback(invoke_without_command=True)
@episode_flags
def eval_cmd(
    ctx: typer.Context,
    policy: str = typer.Option("pretrained", "--policy", "-p", help=POLICY_HELP + " (--task objectnav: the low-level policy)"),
    task: str = typer.Option("pixelnav", "--task", help="pixelnav (pixel goals), objectnav (the hierarchical agent) or planner (room localization/clustering)"),
    planner: list[str] = typer.Option([], "--planner", help="objectnav: llm, prior, random or frontier (objectnav.planner); planner: geometric and/or llm, repeatable"),
    perception: str | None = typer.Option(None, "--perception", help="objectnav/planner: vlm, sim or learned (planner.perception)"),
    split: Split = None,
    episodes: int | None = typer.Option(None, "--episodes", "-n", help="Episodes per level (eval.episodes)"),
    report: Path | None = typer.Option(None, "--report", "-o", help="Write the results JSON here"),
    videos: Path | None = typer.Option(None, "--videos", help="Write episode videos (VP9 WebM) into this folder"),
    html_dir: Path | None = typer.Option(None, "--html", help="Write a self-contained HTML report (index.html, videos, contact sheets) into this folder"),
    max_videos: int | None = typer.Option(None, "--max-videos", help="How many episode videos (eval.max_videos)"),
    as_json: bool = typer.Option(False, "--json", help="Print the level summaries as JSON"),
    episodes_file: Path | None = typer.Option(None, "--episodes-file", help="objectnav: run the episodes of a habitat "
                                              "ObjectNav dataset ({split}.json.gz) in scans (objectnav.episodes_file)"),
    export_episodes: Path | None = typer.Option(None, "--export-episodes", help="Write the episode set as a habitat "
                                                "dataset ({split}.json.gz; ObjectNav, or PointNav-shaped with the "
                                                "pixel in info) and run nothing"),
    **flags: Any,
) -> None:
    """Evaluate a policy on pixel-goal episodes in unseen houses; the protocol is written into the report."""
    if report is not None:  # checked before any episode runs
        check_out_file(report, "--report")
    if html_dir is not None:
        make_out_dir(html_dir, "--html")
        videos = videos or html_dir / "videos"  # the page shows the videos
    if videos is not None:
        make_out_dir(videos, "--videos")
    if episodes_file and task != "objectnav":
        raise ConfigError("--episodes-file runs habitat ObjectNav datasets: add --task objectnav, or drop it")
    if task == "pixelnav":
        from pixnav_cli.policy.registry import check_policy_name

        check_policy_name(policy)
        cfg = resolve_config(ctx, **eval_overrides(split, episodes, flags), eval__max_videos=max_videos)
        if export_episodes is not None:
            run_export_episodes(cfg, export_episodes, "pixelnav")
            return
        run_pixelnav(cfg, policy, report, videos, html_dir, as_json)
        return
    cfg = resolve_config(ctx, **task_flags(task, planner=planner, perception=perception, split=split, episodes=episodes,
                                           seed=flags["seed"], houses=flags["houses"], protocol=flags["protocol"],
                                           max_steps=flags["max_steps"], workers=flags["workers"], max_videos=max_videos,
                                           level=flags["level"], executor=flags["executor"], ray_address=flags["ray_address"]),
                         objectnav__episodes_file=str(episodes_file) if episodes_file else None)
    if export_episodes is not None and task == "objectnav":
        run_export_episodes(cfg, export_episodes, task)
    elif export_episodes is not None:
        raise ConfigError("--export-episodes writes pixel-goal or ObjectNav episodes, not --task planner: drop it")
    elif task == "objectnav":  # docs/objectnav.md
        run_objectnav(cfg, policy, report, videos, html_dir, as_json)
    else:
        run_planner(cfg, report, html_dir, as_json)


def task_flags(task: str, *, planner: list[str], perception: str | None, split: str | None, episodes: int | None,
               seed: int | None, houses: int | None, protocol: str | None, max_steps: int | None,
               workers: int | None, max_videos: int | None, level: list[str] | None = None, executor: str | None = None,
               ray_address: str | None = None) -> dict[str, Any]:
    """`resolve_config` keyword flags ('__' for '.') of the objectnav and planner tasks."""
    if task not in TASKS[1:]:
        raise ConfigError(unknown_name("--task", task, TASKS))
    if level:
        raise ConfigError(f"--level picks pixel-goal distances (--task pixelnav); --task {task} has no levels: drop it")
    flags: dict[str, Any] = {"objectnav__split": split, "objectnav__seed": seed, "objectnav__houses": houses,
                             "planner__perception": perception}
    if task == "objectnav":
        if len(planner) > 1:
            raise ConfigError("--task objectnav takes one --planner: llm, prior, random or frontier")
        flags.update(objectnav__planner=planner[0] if planner else None, objectnav__episodes=episodes,
                     objectnav__protocol=protocol, objectnav__max_steps=max_steps, objectnav__workers=workers,
                     objectnav__max_videos=max_videos, executor__kind=executor, executor__ray_address=ray_address)
    else:
        if protocol is not None or max_steps is not None:
            raise ConfigError("--protocol and --max-steps apply to --task pixelnav and objectnav, not planner")
        if executor is not None or ray_address is not None:
            raise ConfigError("--executor and --ray-address apply to --task pixelnav and objectnav; the planner task "
                              "runs in one process (one LLM session): drop them")
        flags.update(objectnav__planner_panoramas=episodes, objectnav__planner_baselines=planner or None)
    return flags


def save_outputs(result: dict, report: Path | None, videos: Path | None, html_dir: Path | None,
                 write_html: Callable[[dict, Path], Path]) -> None:
    """Write the report and the HTML page where asked, and say where they (and the videos) are."""
    from pixnav_cli.evaluation.harness import write_report

    if report is not None:
        console.print(f"report: {write_report(result, report)}")
    if videos is not None:
        console.print(f"videos: {videos}")
    if html_dir is not None:
        console.print(f"html: {write_html(result, html_dir)}")


def note_videos(task: EpisodeTask, cfg, videos: Path | None, html_dir: Path | None, setting: str) -> None:
    """One line before a run that writes videos: how many episodes get one, and what they cost."""
    n = len(task.video_slots(cfg, None)) if videos is not None else 0
    if n:
        flag = "--html" if html_dir is not None else "--videos"
        console.print(f"note: {flag} records videos of {n} of {len(task.slots(cfg))} episodes only (--max-videos, "
                      f"{setting}), and drawing and VP9-encoding each takes several times as long as its episode")


def run_pixelnav(cfg, policy: str, report: Path | None, videos: Path | None, html_dir: Path | None, as_json: bool) -> dict:
    from pixnav_cli.evaluation.evaluate import PixelGoalTask, evaluate
    from pixnav_cli.evaluation.html import write_html_report

    if cfg.eval.split == "train":
        console.print("[yellow]warning:[/] evaluating in training houses (--split train): use val or test for held-out numbers")
    note_videos(PixelGoalTask(cfg.model_dump_json(), policy), cfg, videos, html_dir, "eval.max_videos")
    with eval_progress(console, f"eval {policy}", cfg.eval.episodes * len(cfg.eval.levels)) as update:
        result = evaluate(cfg, policy, video_dir=videos, progress=update)
    missing = sum(s["unsampled"] for s in result["levels"].values())
    if missing:
        console.print(f"[yellow]warning:[/] {missing} episode slots found no goal in range and are left out of the metrics")
    save_outputs(result, report, videos, html_dir, write_html_report)
    if as_json:
        out.print_json(json.dumps({"policy": result["policy"]["name"], "protocol": result["protocol"]["name"],
                                   "levels": result["levels"]}))
    else:
        out.print(results_table(result))
    return result


def run_objectnav(cfg, policy: str | None, report: Path | None, videos: Path | None, html_dir: Path | None,
                  as_json: bool) -> dict:
    from pixnav_cli.evaluation.harness import finite_json
    from pixnav_cli.evaluation.html import write_objectnav_html
    from pixnav_cli.objectnav.benchmark import ObjectNavTask, evaluate_objectnav

    if not policy:
        raise ConfigError("--task objectnav needs the low-level --policy: pretrained, expert, heuristic or a checkpoint")
    note_untyped_rooms(cfg, cfg.objectnav.split)
    note_videos(ObjectNavTask(cfg.model_dump_json(), policy), cfg, videos, html_dir, "objectnav.max_videos")
    with eval_progress(console, f"objectnav {cfg.objectnav.planner}+{policy}", cfg.objectnav.episodes) as update:
        result = evaluate_objectnav(cfg, policy, video_dir=videos, progress=update)
    save_outputs(result, report, videos, html_dir, write_objectnav_html)
    if as_json:
        out.print_json(json.dumps(finite_json({"agent": {k: result["agent"][k] for k in ("planner", "perception")},
                                               "policy": result["agent"]["policy"]["name"], "protocol": result["protocol"]["name"],
                                               "summary": result["summary"], "per_category": result["per_category"],
                                               "protocols": {p: b["overall"] for p, b in result["protocols"].items()}})))
    else:
        out.print(objectnav_table(result))
    return result


def note_untyped_rooms(cfg, split: str) -> None:
    """One line when the scans' rooms have no types (the room prior cannot use them)."""
    from pixnav_cli.sim.scenes import untyped_scans

    untyped, n = untyped_scans(cfg, split)
    if untyped:
        console.print(f"note: {untyped} of {n} scans of split '{split}' have no room types (only an MP3D .house "
                      "gives them): the room prior takes their rooms as 'unknown', the mean over room types")


def run_export_episodes(cfg, path: Path, task: str) -> None:
    """The episode set as a habitat dataset (ObjectNav, or PointNav-shaped pixel goals), no rollouts."""
    from pixnav_cli.evaluation.episode_set import export_pixelnav_episodes
    from pixnav_cli.evaluation.harness import WorldCache
    from pixnav_cli.objectnav.episodes_file import export_objectnav_episodes
    from pixnav_cli.objectnav.goals import HouseCache

    check_out_file(path, "--export-episodes")
    if not path.name.endswith(".json.gz"):
        raise ConfigError(f"--export-episodes {path}: habitat datasets are '{{split}}.json.gz' files: name it so")
    worlds = HouseCache(cfg) if task == "objectnav" else WorldCache(cfg)
    try:
        write = export_objectnav_episodes if task == "objectnav" else export_pixelnav_episodes
        n = write(cfg, path, worlds)
    finally:
        worlds.close()
    what = "ObjectNav" if task == "objectnav" else "pixel-goal (habitat PointNav layout, pixel in info)"
    split = cfg.objectnav.split if task == "objectnav" else cfg.eval.split
    out.print(f"{n} {what} episodes ({split}) -> {path} and {path.parent / 'content'}/ (docs/scans.md)")


def run_planner(cfg, report: Path | None, html_dir: Path | None, as_json: bool) -> dict:
    from pixnav_cli.evaluation.harness import finite_json
    from pixnav_cli.evaluation.html import write_planner_html
    from pixnav_cli.objectnav.planner_eval import evaluate_planner

    note_untyped_rooms(cfg, cfg.objectnav.split)
    description = "planner " + ",".join(cfg.objectnav.planner_baselines)
    with eval_progress(console, description, cfg.objectnav.planner_panoramas, rates=False) as update:
        result = evaluate_planner(cfg, progress=update)
    save_outputs(result, report, None, html_dir, write_planner_html)
    if as_json:
        out.print_json(json.dumps(finite_json({"protocol": result["protocol"], "view_type_accuracy": result["view_type_accuracy"],
                                               "summary": result["summary"]})))
    else:
        out.print(planner_table(result))
    return result
