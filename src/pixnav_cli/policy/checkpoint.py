"""Policy checkpoints: safetensors weights that carry their resolved config, plus resumable training state.

A checkpoint `STEM` is three files (see docs/policy.md):

    STEM.safetensors   weights (model state_dict, BatchNorm statistics included); header metadata holds
                       the format name, the resolved PixnavConfig (JSON) and `meta` (step, metrics)
    STEM.json          the same config and meta, human-readable, plus the weights' sha256
    STEM.optim.pt      optimizer, LR schedule, RNG states and step (only for `pixnav train --resume`)

`load_checkpoint` needs only the .safetensors file.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from pixnav_cli.config import PixnavConfig
from pixnav_cli.errors import CheckpointError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically

FORMAT_NAME = "pixnav-policy"
FORMAT_VERSION = 1


def stem_of(path: str | Path) -> Path:
    """`runs/x/last.safetensors` or `runs/x/last` -> `runs/x/last`."""
    path = Path(path)
    return path.with_suffix("") if path.suffix == ".safetensors" else path


#: checkpoints shipped inside the package (src/pixnav_cli/assets/), by name; how each was trained: docs/results.md
PRETRAINED = {"pretrained": "pretrained.safetensors"}


def pretrained_path(name: str) -> Path | None:
    """The shipped checkpoint called `name`, or None if there is none of that name in this install."""
    if name not in PRETRAINED:
        return None
    path = Path(__file__).resolve().parents[1] / "assets" / PRETRAINED[name]
    return path if path.is_file() else None


def resolve_checkpoint(name_or_path: str | Path) -> Path:
    """A checkpoint's .safetensors path from a shipped name (`pretrained`), a file path, a stem
    (`runs/x/best`) or a run directory (its `best`, else its `last`)."""
    path = Path(name_or_path)
    if not path.exists() and (shipped := pretrained_path(str(name_or_path))) is not None:
        return shipped
    candidates = [path, path.with_name(path.name + ".safetensors")]
    if path.is_dir():
        candidates = [path / "best.safetensors", path / "last.safetensors"]
    for candidate in candidates:
        if candidate.is_file() and candidate.suffix == ".safetensors":
            return candidate
    if path.is_dir():
        raise CheckpointError(f"{path} holds no best.safetensors or last.safetensors: train one with `pixnav train --out {path}`")
    if not path.suffix and len(path.parts) == 1:  # a bare name, e.g. "pretrained"
        if str(path) in PRETRAINED:
            raise CheckpointError(
                f"this install lacks the '{path}' weights (pixnav_cli/assets/{PRETRAINED[str(path)]} is missing): "
                "reinstall pixnav, or rebuild them with `make pretrained`"
            )
        raise CheckpointError(
            f"no checkpoint named '{path}' (known names: {', '.join(PRETRAINED)}): train one with "
            "`pixnav train --out DIR` and pass DIR"
        )
    raise CheckpointError(
        f"no checkpoint at {path}: pass a .safetensors file or a run directory written by `pixnav train --out DIR`"
    )


def _state_dict(model) -> dict:
    model = getattr(model, "module", model)  # unwrap DDP
    return {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}


def _tensor_hash(tensors: dict) -> str:
    import torch

    h = hashlib.sha256()
    for name in sorted(tensors):
        t = tensors[name]
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def _write_weights(path: Path, tensors: dict, cfg: PixnavConfig, meta: dict[str, Any]) -> Path:
    """`path` (.safetensors) with the checkpoint header, atomically (temp file + rename)."""
    from safetensors.torch import save_file

    path.parent.mkdir(parents=True, exist_ok=True)
    header = {"format": FORMAT_NAME, "version": str(FORMAT_VERSION),
              "config": json.dumps(cfg.model_dump(mode="json")), "meta": json.dumps(meta)}
    nbytes = sum(t.numel() * t.element_size() for t in tensors.values())
    return replace_atomically(path, lambda tmp: save_file(tensors, str(tmp), metadata=header), f"the checkpoint {path}", nbytes)


def save_checkpoint(stem: str | Path, model, cfg: PixnavConfig, meta: dict[str, Any] | None = None) -> Path:
    """Write STEM.safetensors and STEM.json atomically (temp file + rename); returns the .safetensors path."""
    stem = stem_of(stem)
    tensors = _state_dict(model)
    meta = dict(meta or {})
    weights = _write_weights(stem.with_name(stem.name + ".safetensors"), tensors, cfg, meta)
    info = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "sha256": _tensor_hash(tensors), "meta": meta,
            "config": cfg.model_dump(mode="json")}
    sidecar = stem.with_name(stem.name + ".json")
    write_bytes_atomically(sidecar, json.dumps(info, indent=2), f"the checkpoint's sidecar {sidecar}")
    return weights


def read_header(path: str | Path) -> tuple[PixnavConfig, dict]:
    """(config, meta) stored in a checkpoint, without loading the weights."""
    from safetensors import safe_open

    path = resolve_checkpoint(path)
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
    except Exception as exc:
        raise CheckpointError(f"{path} is not a readable safetensors file ({exc.__class__.__name__}): re-train or re-download it") from None
    if header.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path} is not a pixnav policy checkpoint (format={header.get('format')!r}): use one written by `pixnav train`")
    if int(header.get("version", "0")) > FORMAT_VERSION:
        raise CheckpointError(f"{path} has checkpoint version {header['version']}; this pixnav reads <= {FORMAT_VERSION}: upgrade pixnav")
    try:
        cfg = PixnavConfig.model_validate(json.loads(header["config"]))
    except Exception as exc:
        raise CheckpointError(f"{path} carries a config this pixnav cannot read ({exc.__class__.__name__}): re-train with this version") from None
    return cfg, json.loads(header.get("meta", "{}"))


def load_checkpoint(path: str | Path, device: str = "cpu"):
    """-> (model in eval mode, PixnavConfig, meta). `path` may be a file, a stem or a run directory."""
    import torch
    from safetensors.torch import load_file

    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    path = resolve_checkpoint(path)
    cfg, meta = read_header(path)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    tensors = load_file(str(path), device="cpu")
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise CheckpointError(f"{path} does not match its own model config ({first}): the file is corrupt; re-train it") from None
    meta = {**meta, "path": str(path)}
    return model.to(torch.device(device)).eval(), cfg, meta


def checkpoint_hash(path: str | Path) -> str:
    """sha256 (hex) over the checkpoint's tensors (names, dtypes, shapes, bytes), independent of metadata."""
    from safetensors.torch import load_file

    return _tensor_hash(load_file(str(resolve_checkpoint(path)), device="cpu"))


def export_checkpoint(source: str | Path, out: str | Path, **overrides: Any) -> Path:
    """Write `source`'s weights as one self-contained file `out` (.safetensors, no sidecar), with dotted
    config overrides applied (e.g. `**{"model.runner.stop_ahead_steps": 2}`); the meta records where it came
    from. This is how `make pretrained` packages the shipped skill. The tensors (and so the sha256) are unchanged."""
    from pixnav_cli.config import with_overrides

    out = Path(out)
    if out.suffix != ".safetensors":
        raise CheckpointError(f"export target {out} must end in .safetensors")
    src = resolve_checkpoint(source)
    model, cfg, meta = load_checkpoint(src)  # loading checks the weights against their config
    tensors = _state_dict(model)
    meta = {k: v for k, v in meta.items() if k != "path"}
    source_record = {"path": str(src), "sha256": _tensor_hash(tensors), "overrides": overrides}
    if "exported_from" in meta:  # an export of an export: keep the whole lineage
        source_record["previous"] = meta["exported_from"]
    meta["exported_from"] = source_record
    return _write_weights(out, tensors, with_overrides(cfg, **overrides), meta)
