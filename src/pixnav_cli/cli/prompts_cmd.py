"""`pixnav prompts list|show NAME`: the versioned prompt templates the planner uses."""

from __future__ import annotations

import typer

from pixnav_cli.cli.common import out, resolve_config

app = typer.Typer(no_args_is_help=True)


@app.command("list")
def list_cmd(ctx: typer.Context) -> None:
    """List every template: name, version, model role, variables."""
    from rich.table import Table

    from pixnav_cli.planner.prompts import load_templates, prompts_dir

    cfg = resolve_config(ctx)
    table = Table("name", "version", "role", "variables", title=f"prompts in {prompts_dir(cfg.planner.prompts_dir)}")
    for tpl in sorted(load_templates(cfg.planner.prompts_dir).values(), key=lambda t: (t.name, t.version)):
        table.add_row(tpl.name, f"v{tpl.version}", tpl.role, ", ".join(tpl.variables))
    out.print(table)
    out.print("pixnav prompts show NAME prints one (header and body)", style="dim")


@app.command("show")
def show_cmd(ctx: typer.Context, name: str = typer.Argument(..., help="Template name (newest version) or name.vN")) -> None:
    """Print a template file verbatim (header and body)."""
    import sys
    from pathlib import Path

    from pixnav_cli.planner.prompts import get_template

    cfg = resolve_config(ctx)
    tpl = get_template(name, cfg.planner.prompts_dir)
    sys.stdout.write(Path(tpl.path).read_text())  # byte for byte: rich would rewrap long lines at the terminal width
    sys.stdout.flush()
