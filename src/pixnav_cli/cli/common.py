"""Pieces every command shares: global options, config resolution, consoles, error display."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from typer.core import TyperGroup

from pixnav_cli.errors import PixnavError
from pixnav_cli.interrupts import (
    disk_full_error,
    disk_full_message,
    exit_code,
    kept,
    signal_name,
    stop_signals,
)

#: chatter, progress and errors
console = Console(stderr=True)
#: results
out = Console()


@dataclass
class GlobalOptions:
    config_file: Path | None = None
    sets: list[str] = field(default_factory=list)
    verbose: int = 0


#: help of the --executor and --ray-address flags (gen, eval, sweep-camera); \\[ keeps rich from reading [ray] as markup
EXECUTOR_HELP = "local (worker processes here) or ray (a Ray cluster; pip install 'pixnav-cli\\[ray]') (executor.kind)"
RAY_ADDRESS_HELP = "Ray cluster: auto, HOST:PORT or ray://HOST:PORT (executor.ray_address)"


def show_error(message: str) -> None:
    """Print one red error line on stderr."""
    from rich.markup import escape

    Console(stderr=True, highlight=False, soft_wrap=True).print(f"[bold red]error:[/] {escape(message)}")


class PixnavGroup(TyperGroup):
    """Root group: a PixnavError from any subcommand becomes one red line and exit code 2."""

    def invoke(self, ctx: Any) -> Any:
        try:
            with stop_signals():
                return super().invoke(ctx)
        except PixnavError as exc:
            show_error(str(exc))
            _quiet_shutdown()
            raise typer.Exit(code=2) from None
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: every finally has run (stores committed)
            note = kept()
            Console(stderr=True, highlight=False, soft_wrap=True).print(
                f"stopped by {signal_name(exc)}: {note}" if note else f"stopped by {signal_name(exc)}")
            _quiet_shutdown()
            raise typer.Exit(code=exit_code(exc)) from None
        except Exception as exc:
            full = disk_full_error(exc)
            if full is None:
                raise
            show_error(disk_full_message(full))
            _quiet_shutdown()
            raise typer.Exit(code=2) from None


def _quiet_shutdown() -> None:
    """After the error line, no more output: zarr reads and writes that the error abandoned are still pending
    on zarr's event loop, and at exit asyncio would log "Task was destroyed but it is pending!", "Exception
    ignored in <coroutine ...>: Event loop is closed" and "coroutine ... was never awaited" for them."""
    import logging
    import sys
    import warnings

    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    sys.unraisablehook = lambda *_: None  # the exit is already explained in one line
    warnings.filterwarnings("ignore", category=RuntimeWarning, message="coroutine .* was never awaited")
    warnings.filterwarnings("ignore", message="Enable tracemalloc")


def global_options(ctx: typer.Context) -> GlobalOptions:
    root = ctx.find_root()
    return root.obj if isinstance(root.obj, GlobalOptions) else GlobalOptions()


def resolve_config(ctx: typer.Context, **flags: Any):
    """Resolve the config for a command: defaults < --config < --set < command flags.

    Flags are dotted keys passed as keyword arguments with '.' replaced by '__'
    (``resolve_config(ctx, camera__hfov_deg=hfov)``); None means the flag was not given.
    """
    from pixnav_cli.config import load_config

    opts = global_options(ctx)
    dotted = {key.replace("__", "."): value for key, value in flags.items()}
    return load_config(opts.config_file, opts.sets, dotted, flag_names=_flag_names(ctx, dotted))


def _flag_names(ctx: typer.Context, dotted: dict[str, Any]) -> dict[str, str]:
    """Dotted key -> the command's flag that gave it (`gen.episodes` -> `--episodes`), for error messages:
    the flag whose value it is (or the first of whose repeated values), and where several flags hold that
    value, the one named like the key (`eval.levels` <- `--level`)."""
    names = {}
    for key, value in dotted.items():
        if value is None:
            continue
        holders = []
        for p in ctx.command.params:
            given = ctx.params.get(p.name)
            if isinstance(given, bool) != isinstance(value, bool):  # False == 0: a switch is not a number
                continue
            if p.opts and p.opts[0].startswith("--") and given is not None and (
                    given == value or (isinstance(given, list | tuple) and given and given[0] == value)):
                holders.append(p)
        named = [p for p in holders if p.name == key.rsplit(".", 1)[-1] or p.name in key]
        pick = named[:1] or (holders if len(holders) == 1 else [])
        if pick:
            names[key] = pick[0].opts[0]
    return names


def parse_numbers(text: str, flag: str, n: int | None = None, example: str = "1.5,2.0,90") -> list[float]:
    """'1,2.5,90' -> [1.0, 2.5, 90.0]: comma-separated finite numbers (exactly `n` when given)."""
    import math

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise PixnavError(f"bad {flag} '{text}': write comma-separated numbers, for example {flag} {example}") from None
    if not all(math.isfinite(v) for v in values):
        raise PixnavError(f"bad {flag} '{text}': numbers must be finite, for example {flag} {example}")
    if n is not None and len(values) != n:
        raise PixnavError(f"bad {flag} '{text}': give exactly {n} numbers, for example {flag} {example}")
    return values


def parse_pixel(text: str) -> tuple[float, float]:
    """Parse 'X,Y' into a pixel tuple."""
    x, y = parse_numbers(text, "--pixel", 2, "80,60")
    return x, y
