"""`pixnav gen`: expert pixel-goal trajectories into a zarr store."""

from __future__ import annotations

import typer

from pixnav_cli.cli.common import EXECUTOR_HELP, RAY_ADDRESS_HELP, console, out, resolve_config

app = typer.Typer()


@app.callback(invoke_without_command=True)
def gen(
    ctx: typer.Context,
    out_path: str = typer.Option("data/train.zarr", "--out", "-o", help="Store to write: a directory or s3://bucket/prefix"),
    episodes: int | None = typer.Option(None, "--episodes", "-n", help="Episodes to store (gen.episodes)"),
    split: str | None = typer.Option(None, "--split", help="House split: train, val or test (scene.split)"),
    workers: int | None = typer.Option(None, "--workers", "-j", help="Worker processes, 0 = all cores (gen.workers)"),
    seed: int | None = typer.Option(None, "--seed", help="Base seed (gen.seed)"),
    houses: int | None = typer.Option(None, "--houses", help="Distinct houses to draw from (gen.houses)"),
    relabel_with: str | None = typer.Option(None, "--relabel-with", help="DAgger: this checkpoint drives, the expert labels each visited state (gen.relabel_with)"),
    beta: float | None = typer.Option(None, "--beta", help="DAgger: chance a step executes the expert's action instead (gen.relabel_beta)"),
    executor: str | None = typer.Option(None, "--executor", help=EXECUTOR_HELP),
    ray_address: str | None = typer.Option(None, "--ray-address", help=RAY_ADDRESS_HELP),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted or shorter store with the same config"),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing store"),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON"),
) -> None:
    """Generate expert trajectories: a pixel goal in the first frame, shortest-path actions, per-step labels
    (with --relabel-with CKPT: the checkpoint drives and the expert labels, for DAgger)."""
    from pixnav_cli.cli.progress import gen_progress
    from pixnav_cli.data.generate import generate
    from pixnav_cli.data.inspect import store_info
    from pixnav_cli.data.store import TrajectoryStore
    from pixnav_cli.policy.dagger import CHECKPOINT_LEARNER

    cfg = resolve_config(ctx, gen__episodes=episodes, scene__split=split, gen__workers=workers, gen__seed=seed, gen__houses=houses,
                         gen__relabel_with=relabel_with, gen__relabel_beta=beta, executor__kind=executor, executor__ray_address=ray_address)
    with gen_progress(console, cfg.gen.episodes) as update:
        stats = generate(cfg, out_path, resume=resume, force=force, progress=update, learner=CHECKPOINT_LEARNER,
                         warn=lambda m: console.print(m, soft_wrap=True))
    if stats.resumed_from >= cfg.gen.episodes:
        console.print(f"{out_path} already holds {stats.resumed_from} episodes, so --episodes {cfg.gen.episodes} asks for no more: "
                      "nothing generated (raise --episodes to extend it)")
    info = store_info(TrajectoryStore.open(out_path))
    info["this_run"] = stats.to_dict()
    if as_json:
        import json

        out.print_json(json.dumps(info))
    else:
        from pixnav_cli.cli.tables import info_table

        out.print(info_table(info))
