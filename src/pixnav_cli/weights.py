"""Small trained networks as safetensors files with a string header (the segmenter, the Stop module), and the
resume steps their training loops share. Torch and safetensors are imported only inside the functions."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import replace_atomically, write_bytes_atomically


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


def warmup_cosine(opt, lr: float, step: int, steps: int, warmup: int = 100) -> None:
    """Set `opt`'s learning rate for `step` of `steps`: a linear warmup over `warmup` steps, then a cosine from
    `lr` down to 5 % of it."""
    import math

    for g in opt.param_groups:
        g["lr"] = lr * min(1.0, (step + 1) / warmup) * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * step / steps)))


def record_eval(out: Path, loss, score: dict, model, opt, step: int, best: float, settings: dict, seconds: float,
                log: Callable[[str], None]) -> None:
    """After an evaluation at `step`: its row (the batch loss, the val `score` as val_*, the seconds so far)
    appended to `out/metrics.jsonl`, and `out/last.pt` (weights, optimizer, step, best, settings) replaced
    atomically, so a killed run resumes from here (`run_state`, `resume_training`)."""
    import torch

    row = {"step": step, "loss": round(float(loss.detach()), 4), **{f"val_{k}": v for k, v in score.items()},
           "s": round(seconds, 1)}
    with open(out / "metrics.jsonl", "a") as f:
        f.write(json.dumps(row) + "\n")
    ckpt = {"model": model.state_dict(), "opt": opt.state_dict(), "step": step, "best": best, "settings": settings}
    replace_atomically(out / "last.pt", lambda tmp: torch.save(ckpt, tmp))
    log(json.dumps(row))
