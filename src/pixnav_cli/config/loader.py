"""Resolve a `PixnavConfig` from defaults, a YAML file, `--set` overrides and command flags."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from pixnav_cli.config.tree import PixnavConfig
from pixnav_cli.errors import ConfigError


def _deep_merge(base: dict, update: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


_ANY_SECTION: Any = object()


def _is_model_union(annotation: Any) -> bool:
    """True for `A | B` / `Annotated[A | B, Field(discriminator=...)]` where every member is a section."""
    args = getattr(annotation, "__args__", None) or ()
    if getattr(annotation, "__metadata__", None) is not None:  # Annotated[...]
        return _is_model_union(args[0]) if args else False
    return bool(args) and all(isinstance(a, type) and issubclass(a, BaseModel) for a in args)


def _set_dotted(tree: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = tree
    model: type[BaseModel] | None = PixnavConfig
    for i, part in enumerate(parts):
        if model is _ANY_SECTION:
            model = None
        fields = model.model_fields if model is not None else {}
        if model is not None and part not in fields:
            where = ".".join(parts[:i]) or "the top level"
            valid = ", ".join(sorted(fields))
            raise ConfigError(f"unknown config key '{dotted}': '{part}' is not a key under {where} (valid: {valid})")
        annotation = fields[part].annotation if model is not None else None
        sub = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
        if sub is None and model is not None and _is_model_union(annotation):
            sub = _ANY_SECTION  # a discriminated union of sections: keys are checked when the tree is validated
        if i == len(parts) - 1:
            node[part] = value
        else:
            if sub is None:
                raise ConfigError(f"unknown config key '{dotted}': '{'.'.join(parts[: i + 1])}' is a value, not a section")
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"config key '{'.'.join(parts[: i + 1])}' must be a section (mapping)")
        model = sub


def parse_set(item: str) -> tuple[str, Any]:
    """Parse one `--set a.b=value`; the value is read as YAML (so 3, 0.5, true, [1,2] work)."""
    if "=" not in item:
        raise ConfigError(f"--set needs KEY=VALUE, got '{item}' (for example --set camera.hfov_deg=90)")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key, value


def _field_info(dotted: tuple) -> Any:
    """The pydantic FieldInfo at a dotted path of the config tree (None where the path leaves it)."""
    model: Any = PixnavConfig
    info = None
    for part in dotted:
        if not (isinstance(model, type) and issubclass(model, BaseModel)) or part not in model.model_fields:
            return None
        info = model.model_fields[part]
        model = info.annotation
    return info


def field_range(dotted: tuple) -> str:
    """Human-readable allowed range/choices of a field, from its pydantic metadata."""
    info = _field_info(dotted)
    if info is None:
        return ""
    bounds = []
    for meta in info.metadata:
        for attr, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            if getattr(meta, attr, None) is not None:
                bounds.append(f"{sym} {getattr(meta, attr)}")
    if bounds:
        return "allowed: " + " and ".join(bounds)
    args = getattr(info.annotation, "__args__", None)
    if args and all(isinstance(a, str) for a in args):
        return "allowed: " + ", ".join(args)
    return ""


def _union_tags(dotted: tuple, field: str) -> str:
    """The allowed values of the discriminator `field` of the section union at `dotted`."""
    info = _field_info(dotted)
    annotation = info.annotation if info else None
    args = getattr(annotation, "__args__", None) or ()
    if getattr(annotation, "__metadata__", None) is not None and args:
        args = getattr(args[0], "__args__", None) or ()
    tags = []
    for member in args:
        if isinstance(member, type) and issubclass(member, BaseModel) and field in member.model_fields:
            tags += list(getattr(member.model_fields[field].annotation, "__args__", ()))
    return ", ".join(map(str, tags))


def _flag_for(key: str, flag_of: dict[str, str | None]) -> str | None:
    """The command flag behind `key` (or behind a key above it: `objectnav.planner_baselines.0`), as typed, or
    'its command flag' where its name is not known; None where no flag set it."""
    bare = ".".join(p for p in key.split(".") if not p.isdigit())
    hits = [k for k in flag_of if bare == k or bare.startswith(k + ".")]
    if not hits:
        return None
    return flag_of[max(hits, key=len)] or "its command flag"


def validation_message(err: ValidationError, source: str = "", flag_of: dict[str, str | None] | None = None) -> str:
    """One line naming the key, the bad value, what is allowed and the fix (`flag_of`: the keys that command
    flags set, with the flag's name where known; such a flag is the thing to fix: it overrides --set)."""
    first = err.errors()[0]
    loc = tuple(str(p) for p in first["loc"])
    key = ".".join(loc) or "config"
    flag = _flag_for(key, flag_of or {})
    if flag:
        source = f" (from {flag})"
    value = first.get("input")
    allowed = field_range(tuple(first["loc"]))
    msg = first["msg"]
    if first["type"] == "union_tag_not_found":  # a section whose keys depend on its `type`
        field = first.get("ctx", {}).get("discriminator", "type").strip("'")
        allowed = _union_tags(tuple(first["loc"]), field)
        return (f"{key} needs its {field} set before its other keys{source}: add --set {key}.{field}=..."
                + (f" ({allowed})" if allowed else ""))
    if first["type"] == "extra_forbidden":
        return f"unknown config key '{key}'{source}: remove it or check its spelling (pixnav config show lists all keys)"
    parts = [f"bad config value {key}={value!r}{source}: {msg}"]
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
    `flag_names` maps those keys to the flags as typed (`gen.episodes` -> `--episodes`), for the error."""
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


def config_to_yaml(cfg: PixnavConfig) -> str:
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
