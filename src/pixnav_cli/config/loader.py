"""Resolve a `PixnavConfig` from defaults, a YAML file, `--set` overrides and command flags."""

from __future__ import annotations

import copy
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import UnionType
from typing import Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from pixnav_cli.config.tree import PixnavConfig
from pixnav_cli.errors import ConfigError, set_form_error, unknown_name


def _deep_merge(base: dict, update: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


_ANY_SECTION: Any = object()


def _sections(annotation: Any) -> list[type[BaseModel]]:
    """The section classes a field holds: [cls] for a section, every member of a (discriminated) union of
    sections (`Annotated[A | B, Field(discriminator=...)]` too), [] for a value."""
    if getattr(annotation, "__metadata__", None) is not None:  # Annotated[...]
        annotation = get_args(annotation)[0]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    args = get_args(annotation)
    return list(args) if args and all(isinstance(a, type) and issubclass(a, BaseModel) for a in args) else []


def _choices(annotation: Any) -> list:
    """The values a Literal field allows (those of every Literal in a union); [] for any other field."""
    if get_origin(annotation) is Literal:
        return list(get_args(annotation))
    return [c for a in get_args(annotation) for c in _choices(a)] if get_origin(annotation) in (Union, UnionType) else []


def _set_dotted(tree: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = tree
    model: type[BaseModel] | None = PixnavConfig
    for i, part in enumerate(parts):
        if model is _ANY_SECTION:
            model = None
        fields = model.model_fields if model is not None else {}
        if model is not None and part not in fields:
            raise ConfigError(unknown_key(".".join(parts[: i + 1]), fields, "" if i == len(parts) - 1 else f" (in {dotted})"))
        sections = _sections(fields[part].annotation) if model is not None else []
        # a discriminated union of sections: its keys are checked when the tree is validated
        sub = sections[0] if len(sections) == 1 else (_ANY_SECTION if sections else None)
        if i == len(parts) - 1:
            node[part] = value
        else:
            if sub is None:
                raise ConfigError(f"unknown config key '{dotted}': '{'.'.join(parts[: i + 1])}' is a value, not a section")
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"config key '{'.'.join(parts[: i + 1])}' must be a section (mapping)")
        model = sub


def unknown_key(key: str, known: Iterable[str], source: str = "") -> str:
    """`camera.hfov_dg` -> "unknown camera key 'hfov_dg': did you mean 'hfov_deg'? use one of ..." (`known`: the
    keys of the section it is in)."""
    section, _, name = key.rpartition(".")
    return unknown_name(f"{section} key" if section else "config key", name, known, source=source)


def parse_set(item: str) -> tuple[str, Any]:
    """Parse one `--set a.b=value`; the value is read as YAML (so 3, 0.5, true, [1,2] work)."""
    if "=" not in item:
        raise set_form_error(item)
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key, value


def _locate(loc: tuple) -> tuple[str, Any, type[BaseModel] | None]:
    """A pydantic error location in config terms: the dotted key (without the union tags pydantic puts in,
    `robot.backend.ros2.mode` -> `robot.backend.mode`), the annotation it ends at (None where the location
    leaves the tree) and the section that holds its last key."""
    key: list[str] = []
    annotation: Any = PixnavConfig
    parent: type[BaseModel] | None = None
    for part in map(str, loc):
        sections = _sections(annotation)
        member = next((s for s in sections if len(sections) > 1 and any(
            part in map(str, _choices(f.annotation)) for f in s.model_fields.values())), None)
        if member is not None:  # the tag of the union member pydantic validated against
            annotation = member
            continue
        key.append(part)
        if len(sections) == 1 and part in sections[0].model_fields:
            parent, annotation = sections[0], sections[0].model_fields[part].annotation
        elif part.isdigit() and get_origin(annotation) is list:
            annotation = get_args(annotation)[0]
        else:
            parent, annotation = (sections[0] if len(sections) == 1 else None), None
    return ".".join(key), annotation, parent


def field_range(dotted: tuple) -> str:
    """Human-readable allowed range/choices of a field, from its pydantic metadata."""
    key, annotation, parent = _locate(dotted)
    info = parent.model_fields.get(key.rsplit(".", 1)[-1]) if parent is not None else None
    if info is None:
        return ""
    bounds = []
    for meta in info.metadata:
        for attr, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            if getattr(meta, attr, None) is not None:
                bounds.append(f"{sym} {getattr(meta, attr)}")
    if bounds:
        return "allowed: " + " and ".join(bounds)
    choices = _choices(annotation)
    if choices and all(isinstance(a, str) for a in choices):
        return "allowed: " + ", ".join(choices)
    return ""


def _union_tags(annotation: Any, field: str) -> list:
    """The allowed values of the discriminator `field` of a union of sections."""
    return [tag for member in _sections(annotation) if field in member.model_fields
            for tag in _choices(member.model_fields[field].annotation)]


def _flag_for(key: str, flag_of: dict[str, str | None]) -> str | None:
    """The command flag behind `key` (or behind a key above it: `objectnav.planner_baselines.0`), as typed, or
    'its command flag' where its name is not known; None where no flag set it."""
    bare = ".".join(p for p in key.split(".") if not p.isdigit())
    hits = [k for k in flag_of if bare == k or bare.startswith(k + ".")]
    if not hits:
        return None
    return flag_of[max(hits, key=len)] or "its command flag"


def _unknown_choice(key: str, value: Any, choices: list, source: str, flag: str | None) -> str:
    """A value that is none of a field's names: named by the flag as typed where one gave it, else by its key."""
    if flag and flag.startswith("-"):
        return unknown_name(flag, value, choices)
    return unknown_name(key, value, choices, source=source)


def validation_message(err: ValidationError, source: str = "", flag_of: dict[str, str | None] | None = None) -> str:
    """One line naming the key, the bad value, what is allowed and the fix (`flag_of`: the keys that command
    flags set, with the flag's name where known; such a flag is the thing to fix: it overrides --set)."""
    first = err.errors()[0]
    key, annotation, parent = _locate(tuple(first["loc"]))
    key = key or "config"
    flag = _flag_for(key, flag_of or {})
    if flag:
        source = f" (from {flag})"
    value = first.get("input")
    kind = first["type"]
    if kind in ("union_tag_not_found", "union_tag_invalid"):  # a section whose keys depend on its `type`
        field = first.get("ctx", {}).get("discriminator", "type").strip("'")
        tags = _union_tags(annotation, field)
        if kind == "union_tag_invalid":
            tag_key = f"{key}.{field}"
            return _unknown_choice(tag_key, first["ctx"]["tag"], tags, source, _flag_for(tag_key, flag_of or {}))
        return (f"{key} needs its {field} set before its other keys{source}: add --set {key}.{field}=..."
                + (f" ({', '.join(tags)})" if tags else ""))
    if kind == "extra_forbidden" and parent is not None:
        return unknown_key(key, parent.model_fields, source)
    if kind == "extra_forbidden":
        return f"unknown config key '{key}'{source}: remove it or check its spelling (pixnav config show lists all keys)"
    choices = _choices(annotation) if kind == "literal_error" else []
    if choices and isinstance(value, str):
        return _unknown_choice(key, value, choices, source, flag)
    parts = [f"bad config value {key}={value!r}{source}: {first['msg']}"]
    allowed = field_range(tuple(first["loc"]))
    if allowed:
        parts.append(allowed)
    parts.append(f"fix the value of {flag}" if flag else f"fix with --set {key}=...")  # a flag overrides --set
    return "; ".join(parts)


def load_config(
    config_file: Path | str | None = None,
    sets: list[str] | None = None,
    flags: dict[str, Any] | None = None,
    base: dict | None = None,
    flag_names: dict[str, str] | None = None,
) -> PixnavConfig:
    """Build the resolved config. `flags` maps dotted keys to command-flag values (None means 'not given');
    `flag_names` maps those keys, or keys inside a section a flag gives whole (`planner.grounding.type`), to
    the flags as typed (`gen.episodes` -> `--episodes`), for the error."""
    tree: dict = copy.deepcopy(base) if base else {}
    source = ""
    if config_file is not None:
        path = Path(config_file)
        if path.is_dir():
            raise ConfigError(f"--config {path} is a folder: give a YAML file, for example --config configs/pretrained.yaml")
        if not path.is_file():
            raise ConfigError(f"config file {path} not found: check the path given to --config")
        try:
            loaded = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise ConfigError(f"config file {path} is not valid YAML ({exc.__class__.__name__}): fix its syntax") from None
        if not isinstance(loaded, dict):
            raise ConfigError(f"config file {path} must hold a mapping of sections, e.g. 'camera: {{hfov_deg: 90}}'")
        tree = _deep_merge(tree, loaded)
        source = f" (from {path})"
    for item in sets or []:
        key, value = parse_set(item)
        _set_dotted(tree, key, value)
    for key, value in (flags or {}).items():
        if value is not None:
            _set_dotted(tree, key, value)
    given = {k: (flag_names or {}).get(k) for k, v in (flags or {}).items() if v is not None}
    given |= {k: name for k, name in (flag_names or {}).items() if any(k.startswith(g + ".") for g in given)}
    try:
        return PixnavConfig.model_validate(tree)
    except ValidationError as err:
        raise ConfigError(validation_message(err, source, given)) from None


def with_overrides(cfg: PixnavConfig, **dotted: Any) -> PixnavConfig:
    """A copy of `cfg` with dotted-key overrides applied and validated (`with_overrides(c, **{'camera.hfov_deg': 60})`)."""
    tree = cfg.model_dump()
    for key, value in dotted.items():
        _set_dotted(tree, key, value)
    try:
        return PixnavConfig.model_validate(tree)
    except ValidationError as err:
        raise ConfigError(validation_message(err)) from None


def config_to_yaml(cfg: PixnavConfig, explain: bool = False) -> str:
    """The config as YAML; with `explain`, each key followed by its description as a comment (still YAML that
    loads to the same tree)."""
    if not explain:
        return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
    return "".join(line + "\n" for line in _explained(cfg, 0))


def _explained(section: BaseModel, depth: int) -> Iterator[str]:
    """`key: value  # description` for each value, a `# description` line above each section's `key:`."""
    indent = "  " * depth
    dumped = section.model_dump(mode="json")
    for name, info in type(section).model_fields.items():
        about = " ".join((info.description or "").split())
        value = getattr(section, name)
        if isinstance(value, BaseModel):
            yield f"{indent}# {about}" if about else f"{indent}#"
            yield f"{indent}{name}:"
            yield from _explained(value, depth + 1)
        else:  # a one-element flow list, unwrapped: any value on one line, without a document end marker
            flow = yaml.safe_dump([dumped[name]], default_flow_style=True, width=float("inf"), sort_keys=False,
                                  allow_unicode=True).strip()[1:-1]
            yield f"{indent}{name}: {flow}" + (f"  # {about}" if about else "")
