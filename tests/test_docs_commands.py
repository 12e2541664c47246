"""Every `pixnav` command shown in README.md and docs/*.md parses as typed (issue #32, item 8).

Commands come from shell fences (```bash, ```sh, ```shell, ```console and bare ```) and from inline code
that starts with `pixnav `. Each one goes through click's own parser, group by group down to its command,
without running it, and the values that name a config key go through the config loader: unknown
commands and options, bad choices, bad numbers, bad `--set` keys and missing required options fail, naming
the doc file and line. A usage synopsis parses without its optional `[--steps N]` groups, and the options
named in them must exist. Inline code in a sentence (`pixnav data verify`) may leave out required
arguments; inline code holding `...`, `a|b` or `<x>` is a synopsis in prose and is left out. The README's
command table is the tour: its inline commands must be complete.
"""

from __future__ import annotations

import itertools
import re
import shlex
from dataclasses import dataclass, replace
from pathlib import Path, PurePath

import pytest
import typer
from typer.core import TyperGroup

from pixnav_cli.cli.common import hoist_root_options
from pixnav_cli.cli.main import app
from pixnav_cli.config import load_config
from pixnav_cli.errors import PixnavError

ROOT = Path(__file__).resolve().parents[1]
PIXNAV = typer.main.get_command(app)  # the click command tree `pixnav` runs; parsing leaves it unchanged
SHELL_FENCES = {"", "bash", "sh", "shell", "console", "zsh"}
SEPARATORS = {"&&", "||", ";", "|", "&", "(", ")"}
CONFIG_KEY = re.compile(r"\(([a-z_]+(?:\.[a-z_]+)+)[;)]")  # a flag's help ends with its config key
MISSING = re.compile(r"[Mm]issing (argument|option|parameter|command)|requires an argument")


@dataclass(frozen=True)
class DocCommand:
    where: str  # "docs/planner.md:30"
    args: tuple[str, ...]  # after `pixnav`
    synopsis: tuple[str, ...] = ()  # option names inside [...] groups of a usage synopsis
    broken: str | None = None  # the line is not valid shell
    prose: bool = False  # inline code in a sentence: it may stop short of the required arguments

    def __str__(self) -> str:
        return shlex.join(["pixnav", *self.args])


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def shell_lines(text: str) -> list[tuple[int, str]]:
    """(line number, logical line) of every shell fence: `\\` continuations joined, `$ ` prompts dropped."""
    lines, fence, pending, start = [], None, "", 0
    for no, raw in enumerate(text.splitlines(), 1):
        s = raw.strip()
        if s.startswith("```"):
            fence = s[3:].strip().lower() if fence is None else None
            continue
        if fence not in SHELL_FENCES:
            continue
        if not pending:
            start, s = no, s[2:] if s.startswith("$ ") else s
        if s.endswith("\\"):
            pending += s[:-1] + " "
            continue
        lines.append((start, pending + s))
        pending = ""
    return lines


def inline_spans(text: str) -> list[tuple[int, str]]:
    """(line number, text) of inline code that starts with `pixnav ` (a span may wrap onto the next line)."""
    masked = re.sub(r"^\s*```.*?^\s*```", lambda m: re.sub(r"[^\n]", " ", m.group()), text, flags=re.S | re.M)
    return [(masked.count("\n", 0, m.start()) + 1, " ".join(m.group(1).replace("\\|", "|").split()))
            for m in re.finditer(r"(?<!`)`(pixnav [^`]+)`(?!`)", masked)]


def expand_loops(lines: list[tuple[int, str]]) -> list[tuple[int, str]]:
    """`for p in a b; do ... $p ...; done` -> one line per value (nested loops too); other lines unchanged."""
    out, loops = [], []  # loops: [(name, values)]
    for no, line in lines:
        m = re.match(r"for (\w+) in ([^;]+); do\b(.*)", line)
        if m:
            loops.append((m.group(1), m.group(2).split()))
            line = m.group(3)
        ends = len(re.findall(r"(?:^|;)\s*done\b", line))
        body = re.sub(r"(?:^|;)\s*done\b.*", "", line).strip()
        if body:
            names = [name for name, _ in loops]
            for values in itertools.product(*(vals for _, vals in loops)):
                env = dict(zip(names, values, strict=True))
                out.append((no, re.sub(r"\$\{?(\w+)\}?", lambda v, env=env: env.get(v.group(1), v.group()), body)))
        if ends:
            del loops[-ends:]
    return out


def commands_in(where: str, line: str) -> list[DocCommand]:
    """The `pixnav ...` (or `python -m pixnav_cli ...`) commands on one shell line, with their arguments."""
    if not re.search(r"\bpixnav(_cli)?\b", line):
        return []
    optional = []  # a synopsis's optional groups: `[--steps N]`, `[--resume | --force]`, `[RUN...]`
    while (m := re.search(r"(?<=\s)\[[^\[\]]*\]", line)):
        optional += re.findall(r"--?[A-Za-z][\w-]*", m.group())
        line = line[:m.start()] + line[m.end():]
    lexer = shlex.shlex(line, posix=True, punctuation_chars=";&|()")
    lexer.whitespace_split, lexer.commenters = True, "#"
    try:
        words = list(lexer)
    except ValueError as exc:
        return [DocCommand(where, (), broken=f"{exc}: {line}")]
    found = []
    for sep, group in itertools.groupby(words, key=lambda w: w in SEPARATORS):
        seg = [w for w in group if w not in {">", ">>", "2>"}]
        while seg and (re.match(r"\w+=", seg[0]) or seg[0] in {"do", "then", "time", "env", "exec"}):
            seg.pop(0)  # VAR=value pixnav ..., for ...; do pixnav ...
        if sep or not seg:
            continue
        if seg[0] == "pixnav":
            args = seg[1:]
        elif "pixnav_cli" in seg[1:] and seg[seg.index("pixnav_cli") - 1] == "-m":
            args = seg[seg.index("pixnav_cli") + 1:]
        else:
            continue
        helps = {"-h", "--help"} & set(args)  # help exits before the rest is checked: check what precedes it
        found.append(DocCommand(where, tuple(a for a in args if a not in helps), tuple(optional), prose=bool(helps)))
    return found


def doc_commands() -> list[DocCommand]:
    cmds = []
    for path in doc_files():
        text, name = path.read_text(), path.relative_to(ROOT).as_posix()
        for no, line in expand_loops(shell_lines(text)):
            cmds += commands_in(f"{name}:{no}", line)
        for no, span in inline_spans(text):
            if re.search(r"\.\.\.|\||<", span):  # `pixnav train ...`, `list|show NAME`: a synopsis in prose
                continue
            tour = name == "README.md" and text.splitlines()[no - 1].startswith("|")  # the command table
            cmds += [replace(c, prose=not tour) for c in commands_in(f"{name}:{no}", span)]
    return cmds


def parse_error(args: list[str] | tuple[str, ...], synopsis: tuple[str, ...] = ()) -> str | None:
    """Run click's parser (typer's copy of it) on `pixnav ARGS` down the group chain as `TyperGroup.invoke`
    does, invoking nothing, then the config loader on the values that name a config key; None or the error.
    The root's options may follow the command, as `PixnavGroup.main` allows (`hoist_root_options`)."""
    cmd, name, rest, ctxs = PIXNAV, "pixnav", list(args), []
    try:
        rest = hoist_root_options(PIXNAV, rest)
        while True:
            ctxs.append(cmd.make_context(name, rest, parent=ctxs[-1] if ctxs else None))
            if not isinstance(cmd, TyperGroup):
                break
            rest = [*ctxs[-1]._protected_args, *ctxs[-1].args]
            if not rest:
                if not cmd.invoke_without_command:
                    return f"{ctxs[-1].command_path}: missing command"
                break
            name, cmd, rest = cmd.resolve_command(ctxs[-1], rest)
    except typer.Exit:  # --help, --version
        return None
    except typer.TyperException as exc:  # click's UsageError, BadParameter, NoSuchOption, MissingParameter
        where = exc.ctx.command_path if getattr(exc, "ctx", None) else "pixnav"
        return f"{where}: {'missing command' if type(exc).__name__ == 'NoArgsIsHelpError' else exc.format_message()}"
    except PixnavError as exc:  # a command's own parse-time check (`plan` without --target)
        return f"{' '.join(['pixnav', *(c.info_name for c in ctxs[1:]), name])}: {exc}"
    known = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
    unknown = [o for o in synopsis if o not in known]
    if unknown:
        return f"{ctxs[-1].command_path}: synopsis names unknown options {unknown}"
    return config_error(ctxs)


def config_error(ctxs) -> str | None:
    """What the config loader refuses: the root's --config (a file the docs name as a placeholder, such as
    run.yaml, is left out) and --set, and each single-valued flag whose help names its key, `(eval.protocol)`."""
    config_file, sets = ctxs[0].params["config"], ctxs[0].params["set_"]
    if config_file is not None:
        config_file = ROOT / config_file if (ROOT / config_file).is_file() else None
    flags = {}
    for ctx in ctxs[1:]:
        for p in ctx.command.params:
            key = CONFIG_KEY.search(getattr(p, "help", None) or "")
            value = ctx.params.get(p.name)
            if key and value is not None and not isinstance(value, bool) and not getattr(p, "multiple", False):
                flags[key.group(1)] = str(value) if isinstance(value, PurePath) else value
    try:
        load_config(config_file, sets, flags)
    except PixnavError as exc:
        return f"{ctxs[-1].command_path}: {exc}"
    return None


COMMANDS = doc_commands()


@pytest.mark.parametrize("doc", COMMANDS, ids=[c.where for c in COMMANDS])
def test_doc_command_parses(doc: DocCommand) -> None:
    error = doc.broken or parse_error(doc.args, doc.synopsis)
    if doc.prose and error and MISSING.search(error):
        error = None  # `pixnav data verify` in a sentence names the command; its store is said around it
    assert error is None, f"{doc.where}: `{doc}` does not parse as typed: {error}"


def test_the_tour_is_found() -> None:
    typed = {str(c) for c in COMMANDS}
    for cmd in ("pixnav gen --episodes 2000 --out data/train.zarr", "pixnav sweep-camera --height 0.48",
                "pixnav plan image.png --target bed", "pixnav plan --sim-seed 7 --planner prior --target bed"):
        assert cmd in typed
    assert len({c.where.split(":")[0] for c in COMMANDS}) >= 8 and len(COMMANDS) > 80


@pytest.mark.parametrize("args", [
    "gen --episodes 100000", "sweep-camera --height 0.48", "plan image.png --target bed",
    "--config run.yaml --set gen.workers=8 gen --episodes 100000", "plan --replay plan.json", "runs show RUN",
])
def test_plain_commands_parse(args: str) -> None:
    assert parse_error(shlex.split(args)) is None


@pytest.mark.parametrize(("args", "says"), [
    ("plan --sim-seed 7 --planner prior", "--target"),  # the README's line before issue #32
    ("gen --episods 10", "--episods"),
    ("eval --protocol strikt", "strikt"),
    ("plan --sim-seed 7 --planner priro --target bed", "priro"),
    ("--set planner.type=priro plan --sim-seed 7 --target bed", "priro"),
    ("gen --episodes ten", "--episodes"),
    ("nosuch --x 1", "nosuch"),
    ("report", "missing command"),
])
def test_broken_commands_fail(args: str, says: str) -> None:
    error = parse_error(shlex.split(args))
    assert error is not None and says in error


def test_extraction() -> None:
    text = "\n".join([
        "```bash", "$ pixnav gen --episodes 3 \\", "    --out a.zarr   # three", "for p in x y; do",
        "  pixnav eval --policy $p --report r-${p}.json", "done", "OMP_NUM_THREADS=1 pixnav data info a.zarr && ls",
        "```", "```python", "pixnav = 1", "```",
        "```", "pixnav train --data d [--steps N] [--lr LR]", "```", "see `pixnav runs show RUN` or `pixnav train ...`",
    ])
    cmds = expand_loops(shell_lines(text))
    found = [c for no, line in cmds for c in commands_in(f"x:{no}", line)]
    assert [(c.where, str(c)) for c in found] == [
        ("x:2", "pixnav gen --episodes 3 --out a.zarr"),
        ("x:5", "pixnav eval --policy x --report r-x.json"), ("x:5", "pixnav eval --policy y --report r-y.json"),
        ("x:7", "pixnav data info a.zarr"), ("x:13", "pixnav train --data d"),
    ]
    assert found[-1].synopsis == ("--steps", "--lr")
    assert inline_spans(text) == [(15, "pixnav runs show RUN"), (15, "pixnav train ...")]
    assert parse_error(("train", "--data", "d"), ("--steps", "--lr")) is None
    assert "--stepz" in parse_error(("train", "--data", "d"), ("--stepz",))
