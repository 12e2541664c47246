"""Versioned prompt templates: `prompts/<name>.v<N>.txt` with a header that names their variables.

File format::

    # prompt: plan
    # version: 1
    # role: llm
    # variables: target, records, graph, memory, schema
    # about: one line on what the prompt is for
    ---
    body with {{target}} placeholders

A placeholder not named in the header, or a header variable the body never uses, is an error when the
template is loaded; rendering with a missing or extra value is an error too. Without a pinned version the
highest one wins.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

from pydantic import BaseModel

from pixnav_cli.errors import ConfigError

PLACEHOLDER = re.compile(r"\{\{\s*([A-Za-z_][A-Za-z0-9_]*)\s*\}\}")
FILENAME = re.compile(r"^(?P<name>[a-z][a-z0-9_]*)\.v(?P<version>\d+)\.txt$")
HEADER_KEYS = {"prompt", "version", "role", "variables", "about"}


class PromptTemplate(BaseModel):
    name: str
    version: int
    role: str
    variables: list[str]
    about: str
    body: str
    path: str

    @property
    def ref(self) -> str:
        """`name.vN`, recorded in every result."""
        return f"{self.name}.v{self.version}"

    def render(self, **values: object) -> str:
        missing = sorted(set(self.variables) - set(values))
        extra = sorted(set(values) - set(self.variables))
        if missing or extra:
            raise ConfigError(
                f"prompt {self.ref} needs exactly {self.variables}; missing {missing}, unexpected {extra}: "
                f"fix the caller or the header of {self.path}"
            )
        text = PLACEHOLDER.sub(lambda m: str(values[m.group(1)]), self.body)
        return text


def default_prompts_dir() -> Path:
    """The packaged templates (`src/pixnav_cli/planner/prompts/`; the repository's `prompts/` links here)."""
    return Path(__file__).resolve().parent / "prompts"


def prompts_dir(configured: str = "") -> Path:
    """`planner.prompts_dir` if set, else `$PIXNAV_PROMPTS_DIR`, else the packaged copy."""
    chosen = configured or os.environ.get("PIXNAV_PROMPTS_DIR", "")
    path = Path(chosen).expanduser() if chosen else default_prompts_dir().resolve()
    if not path.is_dir():
        raise ConfigError(f"prompt directory {path} not found: fix --set planner.prompts_dir=DIR (or PIXNAV_PROMPTS_DIR)")
    return path


def parse_template(path: Path) -> PromptTemplate:
    match = FILENAME.match(path.name)
    if not match:
        raise ConfigError(f"prompt file {path} must be named <name>.v<N>.txt, e.g. plan.v1.txt")
    text = path.read_text(encoding="utf-8")
    head, sep, body = text.partition("\n---\n")
    if not sep:
        raise ConfigError(f"prompt {path} has no '---' line between its header and its body: add one")
    header: dict[str, str] = {}
    for line in head.splitlines():
        key, colon, value = line.lstrip("# ").partition(":")
        if not colon or key.strip() not in HEADER_KEYS:
            raise ConfigError(f"prompt {path}: bad header line {line!r}; keys are {sorted(HEADER_KEYS)}")
        header[key.strip()] = value.strip()
    for key in ("prompt", "version", "variables"):
        if key not in header:
            raise ConfigError(f"prompt {path}: header needs a '# {key}:' line")
    if header["prompt"] != match["name"] or header["version"] != match["version"]:
        raise ConfigError(f"prompt {path}: header says {header['prompt']}.v{header['version']}, file name disagrees: rename one")
    variables = [v.strip() for v in header["variables"].split(",") if v.strip()]
    used = set(PLACEHOLDER.findall(body))
    if used - set(variables):
        raise ConfigError(f"prompt {path}: body uses {sorted(used - set(variables))} not named in '# variables:': add them")
    if set(variables) - used:
        raise ConfigError(f"prompt {path}: header names {sorted(set(variables) - used)} the body never uses: remove them")
    return PromptTemplate(
        name=match["name"],
        version=int(match["version"]),
        role=header.get("role", ""),
        variables=variables,
        about=header.get("about", ""),
        body=body.strip("\n") + "\n",
        path=str(path),
    )


@lru_cache(maxsize=8)
def _load_all(directory: str, mtime: float) -> dict[str, PromptTemplate]:
    found = {}
    for path in sorted(Path(directory).glob("*.txt")):
        tpl = parse_template(path)
        found[tpl.ref] = tpl
    return found


def load_templates(configured_dir: str = "") -> dict[str, PromptTemplate]:
    """Every template in the prompt directory, keyed by `name.vN`."""
    directory = prompts_dir(configured_dir)
    return dict(_load_all(str(directory), directory.stat().st_mtime))


def get_template(name: str, configured_dir: str = "") -> PromptTemplate:
    """`plan` (highest version) or `plan.v1` (that version)."""
    templates = load_templates(configured_dir)
    if name in templates:
        return templates[name]
    versions = [t for t in templates.values() if t.name == name]
    if not versions:
        names = sorted({t.name for t in templates.values()})
        raise ConfigError(f"no prompt named '{name}': choose one of {names} (pixnav prompts list)")
    return max(versions, key=lambda t: t.version)
