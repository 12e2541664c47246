"""`pixnav config show`: print the resolved config as YAML (with `--explain`, each key's description) or JSON."""

from __future__ import annotations

import json

import typer

from pixnav_cli.cli.common import out, resolve_config
from pixnav_cli.errors import InputError

app = typer.Typer(no_args_is_help=True)


@app.command("show")
def show(
    ctx: typer.Context,
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of YAML"),
    resolved: bool = typer.Option(True, "--resolved/--defaults", help="Apply --config/--set (default) or show defaults"),
    explain: bool = typer.Option(False, "--explain", help="Follow each key with its description and unit, as a YAML comment"),
) -> None:
    """Print the configuration a run would use."""
    from pixnav_cli.config import PixnavConfig, config_to_yaml

    if explain and as_json:
        raise InputError("--explain writes YAML comments, which JSON has not: drop --json or --explain")
    cfg = resolve_config(ctx) if resolved else PixnavConfig()
    if as_json:
        out.print_json(json.dumps(cfg.model_dump(mode="json")))
    else:
        out.print(config_to_yaml(cfg, explain=explain), end="", markup=False, highlight=False, soft_wrap=True)  # never rewrapped
