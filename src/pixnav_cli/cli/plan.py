"""`pixnav plan`: images (or a simulated panorama) and a target -> a pixel goal, stage by stage."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from typer.core import TyperGroup

from pixnav_cli.cli.common import console, out, parse_numbers, resolve_config
from pixnav_cli.errors import InputError, PixnavError


class PlanGroup(TyperGroup):
    """`pixnav plan` without --target (and without --replay) is refused while its flags are parsed, so a
    parse-only check (tests/test_docs_commands.py) sees it as it sees a missing required option."""

    def parse_args(self, ctx, args: list[str]) -> list[str]:
        rest = super().parse_args(ctx, args)
        if not ctx.resilient_parsing and not ctx.params.get("target") and ctx.params.get("replay") is None:
            raise InputError("missing option --target: name the object to find, e.g. pixnav plan view.png --target bed")
        return rest


# a group (so `pixnav plan IMAGE --target bed` works with a callback) must allow options after arguments
app = typer.Typer(cls=PlanGroup, context_settings={"allow_interspersed_args": True})


def stage_panel(stage: str, value) -> None:
    """One rich panel per stage on stderr."""
    from rich.markup import escape
    from rich.panel import Panel
    from rich.table import Table

    if stage == "perceive":
        body = Table.grid(padding=(0, 1))
        for c in value:
            body.add_row(f"[bold]{c.view_id}[/] {c.angle_deg:g}°", f"[cyan]{escape(c.room)}[/]\n{escape(c.objects)}")
    elif stage == "summarize":
        body = Table("id", "angle", "room_type", "objects", box=None)
        for v in value.views:
            body.add_row(str(v.id), f"{v.angle_deg:g}", escape(v.room_type), escape(", ".join(v.objects)))
    elif stage == "cluster":
        body = Table("room", "type", "views", box=None)
        for r in value.rooms:
            here = " (robot here)" if r.id == value.current_room else ""
            body.add_row(escape(r.id) + here, escape(r.room_type), ", ".join(map(str, r.view_ids)))
        if value.edges:
            body.add_row("edges", escape(" ".join(f"{a}-{b}" for a, b in value.edges)), "")
    elif stage == "plan":
        sight = "[green]in sight[/]" if value.target_in_sight else "[yellow]not in sight[/]"
        body = f"view [bold]{value.view_id}[/], go to [bold]{escape(value.goal)}[/], target {sight}\n{escape(value.reason)}"
    else:
        body = f"view {value.view_id} ({value.angle_deg:g}°): pixel [bold]{value.pixel}[/] from {value.source} of '{value.query}' ({value.backend})"
    titles = {"perceive": "1 perceive (captions)", "summarize": "2 summarize (records)", "cluster": "3 cluster (room graph)",
              "plan": "4 plan (decision)", "ground": "5 ground (pixel goal)"}
    console.print(Panel(body, title=titles.get(stage, stage), title_align="left"))


def usage_table(rows: list[dict]) -> None:
    """Token and latency accounting per stage, on stderr."""
    if not rows:
        console.print("model calls: none (offline)")
        return
    from rich.table import Table

    table = Table("stage", "model", "calls", "cached", "prompt tok", "completion tok", "latency s", title="model usage")
    for r in rows:
        table.add_row(r["stage"], r["model"], str(r["calls"]), str(r["cached"]), str(r["prompt_tokens"]), str(r["completion_tokens"]), f"{r['latency_s']:.2f}")
    tot = {k: sum(r[k] for r in rows) for k in ("calls", "cached", "prompt_tokens", "completion_tokens", "latency_s")}
    table.add_row("total", "", *(str(tot[k]) for k in ("calls", "cached", "prompt_tokens", "completion_tokens")), f"{tot['latency_s']:.2f}")
    console.print(table)


def _panorama(cfg, sim_seed: int | None, xyyaw: list[float] | None, images: list[Path] | None, angles: str | None):
    import math

    from pixnav_cli.planner.panorama import images_panorama, sim_panorama
    from pixnav_cli.planner.pipeline import check_endpoints

    if sim_seed is None:
        if xyyaw is not None:
            raise InputError("--pose places the robot in a simulated house: use it with --sim-seed N")
        return images_panorama(images or [], _floats(angles, "--angles"), cfg.planner.view_spacing_deg)
    if images or angles:
        raise InputError("give images (with --angles) or --sim-seed, not both")
    check_endpoints(cfg.planner, "sim")  # before building the house
    return sim_panorama(cfg, None if xyyaw is None else (xyyaw[0], xyyaw[1], math.radians(xyyaw[2])))


def load_memory(path: Path | None):
    from pydantic import ValidationError

    from pixnav_cli.planner.types import PlanMemory

    if path is None:
        return PlanMemory()
    if not path.is_file():
        raise InputError(f"memory file {path} not found: check the --memory path")
    try:
        return PlanMemory.model_validate_json(path.read_text())
    except ValidationError as exc:
        raise InputError(f"{path} is not a PlanMemory ({exc.errors()[0]['msg']}): see docs/planner.md for its fields") from None


def result_line(result) -> str:
    g = result.goal
    sight = result.sight()
    return (
        f"goal: view {g.view_id} (heading {g.angle_deg:g} deg), pixel {g.pixel[0]},{g.pixel[1]} "
        f"({g.source} of {g.query}, {g.backend}); target {result.target} {sight}; templates {','.join(result.templates.values()) or '-'}"
    )


def _floats(text: str | None, flag: str, n: int | None = None) -> list[float] | None:
    if text is None:
        return None
    return parse_numbers(text, flag, n, "1.5,2.0,90" if n == 3 else "0,60,120")


def _grounding(kind: str | None, url: str | None) -> dict | None:
    if kind is None and url is None:
        return None
    kind = kind or "http"
    return {"type": kind, "url": url} if kind == "http" and url else {"type": kind}


@app.callback(invoke_without_command=True)
def plan_cmd(
    ctx: typer.Context,
    images: list[Path] = typer.Argument(None, help="Panorama image(s), left-to-right by angle; or use --sim-seed"),
    target: str = typer.Option(None, "--target", "-t", help="Object to find, e.g. bed, toilet, tv_monitor"),
    angles: str = typer.Option(None, "--angles", help="Heading of each image in degrees CCW, e.g. 0,60,120 (default: planner.view_spacing_deg apart)"),
    sim_seed: int = typer.Option(None, "--sim-seed", help="Capture the panorama in simulated house N (sets scene.seed)"),
    split: str = typer.Option(None, "--split", help="House split for --sim-seed: train, val or test (scene.split)"),
    pose: str = typer.Option(None, "--pose", help="Robot pose in the simulated house: x,y,yaw_deg (default: centre of the largest room)"),
    planner: str = typer.Option(None, "--planner", help="llm, prior or frontier (planner.type); prior and frontier need no model"),
    perception: str = typer.Option(None, "--perception", help="vlm, sim, learned or auto (planner.perception; auto: sim in the simulator, vlm for images, learned for images with no server)"),
    grounding: str = typer.Option(None, "--grounding", help="vlm, http, sim, learned or auto (planner.grounding.type)"),
    grounding_url: str = typer.Option(None, "--grounding-url", help="Detection service URL for --grounding http"),
    llm_url: str = typer.Option(None, "--llm-url", help="OpenAI-compatible base URL up to /v1 (planner.llm.base_url)"),
    llm_model: str = typer.Option(None, "--llm-model", help="Model for summarize/cluster/plan (planner.llm.model)"),
    vlm_model: str = typer.Option(None, "--vlm-model", help="Vision model for perceive/ground (planner.vlm.model; default: the llm's)"),
    memory: Path = typer.Option(None, "--memory", help="JSON PlanMemory of visited rooms from earlier steps"),
    no_cache: bool = typer.Option(False, "--no-cache", help="Do not read or write the reply cache (planner.cache)"),
    as_json: bool = typer.Option(False, "--json", help="Print the full result as JSON on stdout"),
    out_png: Path = typer.Option(None, "--out", help="Write the annotated panorama (chosen view, mask/box, pixel) here"),
    trace: Path = typer.Option(None, "--trace", help="Save every prompt, raw reply and parsed stage to this JSON file"),
    replay: Path = typer.Option(None, "--replay", help="Recompute the result from a saved trace, with no server"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No stage panels on stderr"),
) -> None:
    """Plan where to go: perceive -> summarize -> cluster -> plan -> ground, shown stage by stage."""
    from pixnav_cli.planner import pipeline
    from pixnav_cli.planner import trace as traces
    from pixnav_cli.planner.panorama import panorama_from_json

    hook = None if quiet else stage_panel
    if replay is not None:
        tr = traces.load_trace(replay)
        result, _ = traces.replay(tr, on_stage=hook)
        panorama = panorama_from_json(tr.panorama)
    else:
        xyyaw = _floats(pose, "--pose", 3)
        cfg = resolve_config(
            ctx, scene__seed=sim_seed, scene__split=split, planner__type=planner, planner__perception=perception,
            planner__grounding=_grounding(grounding, grounding_url), planner__llm__base_url=llm_url,
            planner__llm__model=llm_model, planner__vlm__model=vlm_model, planner__cache=False if no_cache else None,
        )
        source = "images" if sim_seed is None else "sim"
        pcfg, fallback = pipeline.offline_fallback(cfg.planner, source, keep_type=planner is not None)
        if fallback:
            console.print(f"note: {fallback}", highlight=False)
            cfg = cfg.model_copy(update={"planner": pcfg})
        note = pipeline.check_target(target, cfg.planner, source)
        if note:
            console.print(f"note: {note}", highlight=False)
        panorama = _panorama(cfg, sim_seed, xyyaw, images, angles)
        mem = load_memory(memory)
        session = pipeline.build_session(cfg.planner, panorama)
        try:
            result = pipeline.plan(target, panorama, cfg.planner, mem, session=session, on_stage=hook)
        except PixnavError as exc:
            if trace is not None:  # keep what was asked and answered up to the failure
                traces.save_trace(trace, traces.make_trace(target, cfg.planner, mem, panorama, session, None, str(exc)))
                console.print(f"trace of the failed run written to {trace}")
            raise
        finally:
            session.close()
        if trace is not None:
            traces.save_trace(trace, traces.make_trace(result.target, cfg.planner, mem, panorama, session, result))
            console.print(f"trace written to {trace}")
    if out_png is not None:
        from pixnav_cli.planner.annotate import save_annotated

        console.print(f"annotated panorama written to {save_annotated(out_png, panorama, result)}")
    usage_table(result.usage)
    if as_json:
        out.print_json(json.dumps(result.model_dump(mode="json")))
    else:
        out.print(result_line(result), markup=False, highlight=False, soft_wrap=True)
