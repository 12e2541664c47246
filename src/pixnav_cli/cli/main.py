"""`pixnav`: the root command. Subcommand modules must import heavy libraries (torch, pybullet) lazily."""

from __future__ import annotations

from pathlib import Path

import typer

from pixnav_cli import __version__
from pixnav_cli.cli import config_cmd, data, gen, prompts_cmd, report, runs
from pixnav_cli.cli import drive as drive_cmd
from pixnav_cli.cli import eval as eval_cmd
from pixnav_cli.cli import plan as plan_cmd
from pixnav_cli.cli import scene as scene_cmd
from pixnav_cli.cli import sweep as sweep_cmd
from pixnav_cli.cli import train as train_cmd
from pixnav_cli.cli.common import SET_FLAGS, GlobalOptions, PixnavGroup

app = typer.Typer(
    cls=PixnavGroup,
    name="pixnav",
    help="Pixel-guided robot navigation: simulated houses, expert data, the PixNav policy, evaluation, "
    "LLM planning and robot driving.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"pixnav {__version__}")
        raise typer.Exit()


@app.callback()
def root(
    ctx: typer.Context,
    config: Path | None = typer.Option(None, "--config", "-c", help="YAML config file (sections as in `pixnav config show`)"),
    set_: list[str] = typer.Option([], *SET_FLAGS, metavar="KEY=VALUE", help="Override one key, e.g. --set camera.hfov_deg=90 (repeatable)"),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, help="More log output (-vv for debug)"),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version"),
) -> None:
    ctx.obj = GlobalOptions(config_file=config, sets=list(set_), verbose=verbose)


#: the subcommands, in the order of the README tour: (module, name, one-line help)
COMMANDS = (
    (config_cmd, "config", "Show the resolved configuration"),
    (scene_cmd, "scene", "Look at one procedural house: top-down map, first-person views, house.json"),
    (gen, "gen", "Generate expert pixel-goal trajectories into a zarr store"),
    (data, "data", "Inspect a trajectory store: info, verify, show"),
    (train_cmd, "train", "Train the PixNav policy on a trajectory store"),
    (report, "report", "Evaluation reports as HTML pages; two reports compared episode by episode"),
    (runs, "runs", "Look at training runs: a summary table and a PNG of their curves"),
    (eval_cmd, "eval", "Evaluate a policy or baseline on pixel-goal episodes (SR, SPL, DTG)"),
    (sweep_cmd, "sweep-camera", "Evaluate one policy under changed camera heights and FOVs (paper Table 2)"),
    (plan_cmd, "plan", "Plan a pixel goal from images or a simulated panorama with a VLM/LLM (or offline priors)"),
    (prompts_cmd, "prompts", "List and show the planner's versioned prompt templates"),
    (drive_cmd, "drive", "Drive a robot (sim, Create 3, ROS 2) to a pixel goal with a policy"),
)
for _module, _name, _help in COMMANDS:
    # a command without subcommands is a group with a callback: no "COMMAND [ARGS]..." in its usage line
    _leaf = not (_module.app.registered_commands or _module.app.registered_groups)
    app.add_typer(_module.app, name=_name, help=_help, **({"subcommand_metavar": ""} if _leaf else {}))


def main() -> None:
    app()


if __name__ == "__main__":
    main()
