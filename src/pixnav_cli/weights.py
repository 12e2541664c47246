"""Small trained networks as safetensors files with a string header (the segmenter, the Stop module), and the
resume steps their training loops share. Torch and safetensors are imported only inside the functions."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import write_bytes_atomically


def read_weights(path: str | Path, what: str, fix: str) -> tuple[dict, dict]:
    """(header, tensors) of a safetensors file; refused with `fix` when it is missing or unreadable. `what`
    names the thing in the message ("segmenter", "Stop module")."""
    from safetensors import SafetensorError, safe_open

    path = Path(path).expanduser()
    if not path.is_file():
        raise InputError(f"no {what} at {path}: {fix}")
    try:
        with safe_open(str(path), "pt") as f:
            header = f.metadata() or {}
            state = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open has no __iter__)
    except (SafetensorError, OSError, ValueError) as exc:
        raise InputError(f"{path} is not a readable safetensors file ({exc}): {fix}") from None
    return header, state


def run_state(out: Path, settings: dict, what: str) -> dict | None:
    """The checkpoint `out/last.pt` of a killed training run, refused when it was made with other `settings`; None
    for a new run. A new run's `out/metrics.jsonl` (rows of a run killed before its first checkpoint) is removed,
    so the run that starts over does not append to them. `what` names the run in the message ("Stop module")."""
    import torch

    last, log_path = out / "last.pt", out / "metrics.jsonl"
    if not last.exists():
        log_path.unlink(missing_ok=True)
        return None
    state = torch.load(last, weights_only=False)
    if state["settings"] != settings:
        raise InputError(f"{out} holds a {what} run with other settings: give another out folder, or the same settings")
    return state


def resume_training(state: dict, model, opt, log_path: Path, log: Callable[[str], None]) -> tuple[int, float]:
    """Load a killed run's checkpoint `state` (model, opt, step, best) into `model` and `opt`, and drop the rows
    of `log_path` logged after it (they are logged again when those steps run again) -> (step, best)."""
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["opt"])
    step, best = state["step"], state["best"]
    if log_path.exists():
        rows = [r for r in log_path.read_text().splitlines() if r.strip() and json.loads(r)["step"] <= step]
        write_bytes_atomically(log_path, "".join(r + "\n" for r in rows))
    log(f"resumed at step {step}")
    return step, best
