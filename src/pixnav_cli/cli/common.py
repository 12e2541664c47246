"""Pieces every command shares: global options, config resolution, consoles, error display."""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperGroup, TyperOption

from pixnav_cli.errors import PixnavError, set_form_error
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
    """Root group: a PixnavError from any subcommand becomes one red line and exit code 2; the root's options
    may also follow the subcommand (`hoist_root_options`); help shows switches without a `<bool>` and the
    config's value as the default of an option that takes it from there (`show_config_defaults`)."""

    help_asked = False

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        for command in commands_of(self):
            for option in [*(p for p in command.params if isinstance(p, TyperOption)), command.get_help_option(ctx)]:
                if option is not None and not takes_value(option):  # no `<bool>` beside a switch, no `<int>` beside -v
                    option.metavar = ""
        return super().parse_args(ctx, args)

    def main(self, args: Sequence[str] | None = None, *rest: Any, **kwargs: Any) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        try:
            argv = hoist_root_options(self, argv)
        except PixnavError as exc:
            show_error(str(exc))
            sys.exit(2)
        words = argv[: argv.index("--")] if "--" in argv else argv
        self.help_asked = any(w in self.context_settings.get("help_option_names", ["--help"]) for w in words)
        return super().main(argv, *rest, **kwargs)

    def invoke(self, ctx: Any) -> Any:
        try:
            with stop_signals():
                if self.help_asked:
                    show_config_defaults(self, config_file=ctx.params.get("config"), sets=ctx.params.get("set_"))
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


def takes_value(option: TyperOption) -> bool:
    """False for a switch (--json) and a counter (-vv)."""
    return not (option.is_flag or option.count)


def commands_of(command: Any) -> Iterator[Any]:
    """A command and its subcommands, all the way down."""
    yield command
    for sub in getattr(command, "commands", {}).values():
        yield from commands_of(sub)


#: the root's --set, as typed
SET_FLAGS = ("--set", "-s")


def hoist_root_options(root: TyperGroup, argv: list[str]) -> list[str]:
    """`config show --set K=V -v` -> `--set K=V -v config show`: the root's options (but --help) may also
    follow the subcommand, where that command has no option of the same name; `--` ends the search. Raises
    the one-line ConfigError for a --set without '=' (`--set camera.hfov_deg 90`: "--set camera.hfov_deg=90")."""
    ours = {o: p for p in root.params if isinstance(p, TyperOption) and p.name != "help" for o in p.opts}
    i = _skip_options(argv, 0, ours, root)  # the root's own options, before the subcommand
    cmd, j = root, i
    while isinstance(cmd, TyperGroup) and j < len(argv) and argv[j] in cmd.commands:
        cmd, j = cmd.commands[argv[j]], j + 1
    theirs = {o: p for p in cmd.params if isinstance(p, TyperOption) for o in [*p.opts, *p.secondary_opts]}
    rest, hoisted = argv[j:], []
    k = 0
    while k < len(rest) and rest[k] != "--":
        word = rest[k]
        name = word.split("=", 1)[0] if word.startswith("--") else word
        if name in theirs:
            k += 1 + (theirs[name].nargs if takes_value(theirs[name]) and "=" not in word else 0)
        elif name in ours:
            end = _skip_options(rest, k, ours, root, once=True)
            hoisted += rest[k:end]
            del rest[k:end]
        else:
            k += 1
    return argv[:i] + hoisted + argv[i:j] + rest


def _skip_options(argv: list[str], i: int, ours: dict[str, TyperOption], root: TyperGroup, once: bool = False) -> int:
    """The index after the root's options from `i` on (after one of them with `once`), checking each --set."""
    while i < len(argv) and argv[i].startswith("-") and argv[i] != "--":
        word = argv[i]
        name, eq, value = word.partition("=") if word.startswith("--") else (word, "", "")
        takes = name in ours and takes_value(ours[name]) and not eq
        if name in SET_FLAGS:
            at = i if eq else i + 1  # where its KEY=VALUE is
            item = value if eq else (argv[at] if at < len(argv) else None)
            after = argv[at + 1] if at + 1 < len(argv) else None
            if item is not None and "=" not in item:
                plausible = after is not None and not after.startswith("-") and after not in root.commands
                raise set_form_error(item, after if plausible else None)
        i += 2 if takes else 1
        if once:
            break
    return i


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
    value, the one named like the key (`eval.levels` <- `--level`; `planner.grounding.type` <- `--grounding`)."""
    names = {}
    for key, value in dotted.items():
        if isinstance(value, dict):  # a section a flag gives whole (`planner.grounding` <- --grounding, --grounding-url)
            names |= _flag_names(ctx, {f"{key}.{sub}": v for sub, v in value.items()})
        if value is None or isinstance(value, dict):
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


#: an option's help that ends in the config key it sets: "Episodes to store (gen.episodes)"
_CONFIG_KEY = re.compile(r"\s*\(([a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)+)\)$")


def show_config_defaults(command: Any, config_file: Path | None = None, sets: list[str] | None = None) -> None:
    """Help for options whose default is the config's (the flag's own default is None; its help ends in the
    key): "Episodes to store  [default: 1000 (gen.episodes)]", from the config a run would use (--config, --set)."""
    from pixnav_cli.config import load_config

    tree = load_config(config_file, sets).model_dump(mode="json")
    for option in (p for c in commands_of(command) for p in c.params if isinstance(p, TyperOption)):
        found = _CONFIG_KEY.search(option.help or "")
        if not takes_value(option) or not found or option.default not in (None, [], ()):
            continue
        value: Any = tree
        for part in found.group(1).split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if value in (None, "", [], {}):
            continue
        shown = ", ".join(map(_plain, value)) if isinstance(value, list) else _plain(value)
        option.help = option.help[: found.start()] + f"\n\n[dim]\\[default: {escape(shown)} ({found.group(1)})][/dim]"


def _plain(value: Any) -> str:
    """A config value as a user would type it (true, not True)."""
    return str(value).lower() if isinstance(value, bool) else str(value)
