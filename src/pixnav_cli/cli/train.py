"""`pixnav train`: train the PixNav policy on a trajectory store (torch is imported lazily)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer

from pixnav_cli.cli.common import console, global_options, out, resolve_config
from pixnav_cli.cli.progress import train_progress
from pixnav_cli.errors import InputError, check_resume_force

app = typer.Typer()


def _flag(value: bool) -> bool | None:
    """`--no-tracking` given -> False for the config; not given -> None (keep the config's value)."""
    return False if value else None


@app.callback(invoke_without_command=True)
def train(
    ctx: typer.Context,
    data: list[str] = typer.Option(..., "--data", "-d", help="Training store (made by `pixnav gen`: a directory or s3:// URL); repeat it to train on several (expert data plus DAgger rounds)"),
    val: str | None = typer.Option(None, "--val", help="Validation store, evaluated every train.val_interval steps"),
    out_dir: Path = typer.Option(Path("runs/policy"), "--out", "-o", help="Run directory: checkpoints and metrics.jsonl"),
    preset: str | None = typer.Option(None, "--preset", help="Model size: paper, small or tiny (model.preset)"),
    steps: int | None = typer.Option(None, "--steps", help="Total optimizer steps (train.steps)"),
    batch_size: int | None = typer.Option(None, "--batch-size", help="Episodes per step (train.batch_size)"),
    lr: float | None = typer.Option(None, "--lr", help="Peak learning rate (train.lr)"),
    device: str | None = typer.Option(None, "--device", help="auto, cpu or cuda (train.device)"),
    workers: int | None = typer.Option(None, "--workers", help="DataLoader workers (train.num_workers)"),
    seed: int | None = typer.Option(None, "--seed", help="Seed for init, data order, dropout (train.seed)"),
    logger: str | None = typer.Option(None, "--logger", help="auto, tensorboard, wandb or none: where curves go besides metrics.jsonl (train.logger)"),
    no_tracking: bool = typer.Option(False, "--no-tracking", help="Ablation: no tracking head (model.use_tracking=false)"),
    no_distance: bool = typer.Option(False, "--no-distance", help="Ablation: no distance head (model.use_distance=false)"),
    no_fusion: bool = typer.Option(False, "--no-fusion", help="Ablation: goal only as memory (model.use_fusion=false)"),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out exactly (its stored config; --steps may extend it)"),
    force: bool = typer.Option(False, "--force", help="Start over in an --out that already holds a run (deletes its run files)"),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON"),
) -> None:
    """Train the PixNav policy; writes OUT/last.safetensors, OUT/best.safetensors and OUT/metrics.jsonl."""
    from pixnav_cli.policy.train import resume_config, train_policy

    check_resume_force(resume, force)
    flags = dict(train__steps=steps, train__batch_size=batch_size, train__lr=lr, train__device=device,
                 train__num_workers=workers, train__seed=seed, train__logger=logger)
    if resume:  # the run's own config; only the length and where it runs may change
        opts = global_options(ctx)
        fixed = {"--preset": preset, "--batch-size": batch_size, "--lr": lr, "--seed": seed, "--no-tracking": no_tracking or None,
                 "--no-distance": no_distance or None, "--no-fusion": no_fusion or None,
                 "--config": opts.config_file, "--set": opts.sets or None}
        given = [k for k, v in fixed.items() if v is not None]
        if given:
            raise InputError(f"--resume continues the run in {out_dir} with its own config, so {', '.join(given)} cannot change it: "
                             "drop them, or start a new run in another --out (train.init_from=... starts from its weights)")
        cfg = resume_config(out_dir, **{"train.steps": steps, "train.device": device, "train.num_workers": workers,
                                        "train.logger": logger})
    else:
        cfg = resolve_config(ctx, model__preset=preset, model__use_tracking=_flag(no_tracking),
                             model__use_distance=_flag(no_distance), model__use_fusion=_flag(no_fusion), **flags)
    if os.environ.get("RANK", "0") != "0":  # under torchrun only rank 0 shows progress and results
        train_policy(cfg, data, out_dir, val=val, resume=resume, force=force)
        return
    with train_progress(console, cfg.train.steps) as on_step:
        summary = train_policy(cfg, data, out_dir, val=val, resume=resume, on_step=on_step, force=force, warn=lambda m: console.print(m, soft_wrap=True))
    result = {"step": summary.step, "params": summary.params, "last": str(summary.last),
              "best": str(summary.best) if summary.best else None, "train": summary.train, "val": summary.val}
    if as_json:
        out.print_json(json.dumps(result))
        return
    t, v = summary.train, summary.val
    out.print(f"trained {summary.step} steps ({summary.params / 1e6:.2f}M params) -> {summary.last}")
    if t:
        out.print(f"train: loss {t['loss']:.3f}  action acc {t['action_acc']:.3f}  track {t.get('track_px', float('nan')):.1f} px  "
                  f"{t['samples_per_s']:.1f} episodes/s")
    if v:
        out.print(f"val:   loss {v['loss']:.3f}  action acc {v['action_acc']:.3f}  track {v.get('track_px', float('nan')):.1f} px")
