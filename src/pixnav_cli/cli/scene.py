"""`pixnav scene`: look at one house or scan (top-down map, first-person views, ground truth), or export a
house in HM3D's layout."""

from __future__ import annotations

from pathlib import Path

import typer

from pixnav_cli.cli.common import out, resolve_config

app = typer.Typer()


@app.callback(invoke_without_command=True)
def scene(
    ctx: typer.Context,
    seed: int | None = typer.Option(None, "--seed", help="House index inside the split (scene.seed)"),
    split: str | None = typer.Option(None, "--split", help="House split: train, val or test (scene.split)"),
    out_dir: Path = typer.Option(Path("house"), "--out", "-o", help="Folder to write the pictures and house.json into"),
    views: int = typer.Option(4, "--views", min=0, max=32, help="First-person views to render"),
    scan: Path | None = typer.Option(None, "--scan", help="A scan file or folder to look at instead of a house "
                                     "(scene.source=scans, scene.scans; docs/scans.md)"),
    export: Path | None = typer.Option(None, "--export", help="Write the house in HM3D's layout into this folder "
                                       "(.glb, .semantic.glb, .semantic.txt) instead of pictures"),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON"),
) -> None:
    """Write topdown.png, view_k_{rgb,depth,semantic,sheet}.png and house.json (scene.json for a scan)."""
    from pixnav_cli.sim.scene import export_house, export_scene

    scan_flags = {"scene__source": "scans", "scene__scans": str(scan)} if scan is not None else {}
    cfg = resolve_config(ctx, scene__seed=seed, scene__split=split, **scan_flags)
    if export is not None:
        done = export_house(cfg, export)
        if as_json:
            import json

            out.print_json(json.dumps({k: str(v) for k, v in done.__dict__.items()}))
        else:
            out.print(f"house {cfg.scene.split} {cfg.scene.seed} -> {done.glb} ({done.triangles:,} triangles), "
                      f"{done.semantic_glb.name}, {done.semantic_txt.name} ({done.instances} instances)")
        return
    summary = export_scene(cfg, out_dir, views=views)
    if as_json:
        import json

        out.print_json(json.dumps(summary.to_dict()))
        return
    from rich.table import Table

    what = f"house {summary.split} {summary.index} (seed {summary.seed})" if summary.source == "procedural" else f"scan {summary.source}"
    rooms = Table(title=f"{what} -> {summary.out_dir}/", title_justify="left")
    for col in ("room", "type", "area m2", "objects"):
        rooms.add_column(col, justify="right" if col != "type" else "left")
    for r in summary.rooms:
        rooms.add_row(str(r["id"]), r["type"], f"{r['area_m2']:.1f}", str(r["objects"]))
    cats = Table(title="objects by category", title_justify="left")
    cats.add_column("category")
    cats.add_column("count", justify="right")
    for c, n in summary.objects_by_category.items():
        cats.add_row(c, str(n))
    out.print(rooms)
    out.print(cats)
    out.print(f"navigable {summary.navigable_m2:.1f} m2, build {summary.build_time_s * 1000:.0f} ms, {len(summary.files)} files")
