"""Rich tables for results printed on stdout."""

from __future__ import annotations

from rich.table import Table


def info_table(info: dict) -> Table:
    t = Table(title=f"dataset {info['path']}", show_header=False, title_justify="left")
    t.add_column("key", style="bold")
    t.add_column("value")
    t.add_row("split", str(info["split"]))
    t.add_row("episodes", f"{info['episodes']:,}")
    t.add_row("frames", f"{info['frames']:,} (mean length {info['mean_length']:.1f})")
    t.add_row("lengths", "  ".join(f"{k}: {v}" for k, v in info["length_histogram"].items() if v))
    total = max(sum(info["actions"].values()), 1)
    t.add_row("actions", "  ".join(f"{k} {100 * v / total:.1f}%" for k, v in info["actions"].items()))
    g = info["geodesic_m"]
    t.add_row("geodesic", f"mean {g['mean']:.2f} m; 1-3 m: {g['1-3m']}; 3-5 m: {g['3-5m']}")
    per = info["bytes_per_frame"]
    t.add_row("disk", f"{info['disk_bytes'] / 1e6:.1f} MB" + (f" ({per / 1e3:.1f} kB/frame)" if per is not None else " (no frames yet)"))
    stats = info.get("stats") or {}
    if stats.get("discards"):
        t.add_row("discarded", "  ".join(f"{k}: {v}" for k, v in sorted(stats["discards"].items())))
    if info.get("truncated"):
        t.add_row("truncated", str(info["truncated"]))
    cam = info["camera"]
    rng = info.get("camera_ranges", {})
    hs, fs = rng.get("camera_height_m") or [cam["height_m"]] * 2, rng.get("camera_hfov_deg") or [cam["hfov_deg"]] * 2
    hfov = f"{fs[0]:.1f}" if fs[0] == fs[1] else f"{fs[0]:.1f}-{fs[1]:.1f}"
    height = f"{hs[0]:.2f}" if hs[0] == hs[1] else f"{hs[0]:.2f}-{hs[1]:.2f}"
    t.add_row("camera", f"{cam['width']}x{cam['height']}, hfov {hfov} deg, height {height} m")
    return t


def _ok(x) -> bool:
    return x is not None and x == x


def pct(x, ci=None, *, inline: bool = False) -> str:
    """A rate as a percentage; with `ci`, its interval below it (or in brackets after it: `inline`)."""
    if not _ok(x):
        return "-"
    text = f"{100 * x:.1f}"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        text += f" ({100 * ci[0]:.1f}-{100 * ci[1]:.1f})" if inline else f"\n{100 * ci[0]:.1f}-{100 * ci[1]:.1f}"
    return text


def num(x, ci=None, digits: int = 2) -> str:
    """A number; with `ci`, its interval below it."""
    if not _ok(x):
        return "-"
    text = f"{x:.{digits}f}"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        text += f"\n{ci[0]:.2f}-{ci[1]:.2f}"
    return text


def results_table(result: dict) -> Table:
    """`pixnav eval` (pixel goals): SR, SPL and DTG with intervals per level."""
    proto = result["protocol"]
    t = Table(title=f"{result['policy']['name']}: {proto['name']} protocol, {proto['split']} split, seed {proto['seed']}",
              title_justify="left")
    for col in ("level", "n", "SR %\n95% CI", "SPL %\n95% CI", "DTG m\n95% CI", "steps", "bumps", "stop %"):
        t.add_column(col, justify="right")
    for name, s in result["levels"].items():
        t.add_row(
            f"{name} m",
            str(s["episodes"]),
            pct(s["sr"], s["sr_ci95"]),
            pct(s["spl"], s["spl_ci95"]),
            num(s["dtg_m"], s["dtg_ci95"]),
            num(s["mean_steps"], digits=1),
            num(s["mean_collisions"], digits=1),
            pct(s["stop_rate"]),
        )
    return t


def sweep_table(result: dict) -> Table:
    """The paper's Table 2 layout: one row per camera, SR/SPL/DTG per level, change vs the baseline."""
    proto = result["protocol"]
    levels = list(result["cameras"][0]["levels"])
    t = Table(title=f"camera sweep: {result['policy']['name']} ({proto['name']} protocol, {proto['split']} split, "
              f"{proto['episodes_per_level']} episodes per level)", title_justify="left")
    t.add_column("height\nm", justify="right")
    t.add_column("HFOV\ndeg", justify="right")
    for lv in levels:
        for m in ("SR %", "SPL %", "DTG m"):
            t.add_column(f"{lv} m\n{m}", justify="right")
    for cam in result["cameras"]:
        cells = [f"{cam['height_m']:.2f}", f"{cam['hfov_deg']:g}"]
        for lv in levels:
            s, rel = cam["levels"][lv], cam["relative_to_baseline"][lv]
            for key, scale in (("sr", 100), ("spl", 100), ("dtg_m", 1)):
                v = s[key]
                text = "-" if v is None or v != v else (f"{scale * v:.1f}" if scale == 100 else f"{v:.2f}")
                if not cam["baseline"] and rel[key] is not None:
                    text += f"\n{100 * rel[key]:+.0f}%"
                cells.append(text)
        t.add_row(*cells, style="bold" if cam["baseline"] else None)
    return t


def objectnav_table(result: dict) -> Table:
    """`pixnav eval --task objectnav`: SR, SPL, DTG and the planner's cost, overall and per target."""
    a, proto = result["agent"], result["protocol"]
    t = Table(title=f"objectnav: planner {a['planner']}, perception {a['perception']}, policy {a['policy']['name']}; "
                    f"{proto['name']} protocol (Stop < {proto['success_distance_m']:g} m of a viewpoint), "
                    f"{proto['split']} split, seed {proto['seed']}", title_justify="left")
    for col in ("target", "episodes", "SR % (95% CI)", "SPL % (95% CI)", "DTG m", "steps", "cycles", "plan calls",
                "model calls", "tokens", "model s"):
        t.add_column(col, justify="right")
    rows = [("all", result["summary"])] + list(result["per_category"].items())
    for name, s in rows:
        if not s.get("episodes"):
            continue
        t.add_row(name, str(s["episodes"]), pct(s["sr"], s["sr_ci95"], inline=True),
                  pct(s["spl"], s["spl_ci95"], inline=True), num(s["dtg_m"]),
                  num(s["mean_steps"], digits=0), num(s["mean_plans"], digits=1),
                  num(s.get("mean_planner_calls"), digits=1), num(s["mean_model_calls"], digits=1),
                  num(s["mean_prompt_tokens"] + s["mean_completion_tokens"], digits=0), num(s["mean_model_latency_s"]))
    other = {p: b["overall"] for p, b in result["protocols"].items() if p != proto["name"]}
    for p, s in other.items():
        if s.get("episodes"):
            t.caption = (f"same rollouts under {p}: SR {pct(s['sr'], s['sr_ci95'], inline=True)} %, "
                         f"SPL {pct(s['spl'], s['spl_ci95'], inline=True)} %")
    return t


def planner_table(result: dict) -> Table:
    """`pixnav eval --task planner`: each baseline's room localization and clustering scores."""
    p = result["protocol"]
    t = Table(title=f"planner cluster stage: {p['panoramas']} panoramas, {p['split']} split, seed {p['seed']}, "
                    f"perception {p['perception']} (view room types {pct(result['view_type_accuracy'])} % right)",
              title_justify="left")
    t.add_column("metric")
    for name in result["summary"]:
        t.add_column(name, justify="right")
    rows = [
        ("room localization % (95% CI)", lambda s: pct(s["localization"]["rate"], s["localization"]["ci95"], inline=True)),
        ("room clustering % (95% CI)", lambda s: pct(s["clustering"]["rate"], s["clustering"]["ci95"], inline=True)),
        ("view-pair Rand index", lambda s: num(s["rand_index"], digits=3)),
        ("mean |room count error|", lambda s: num(s["mean_abs_room_count_error"])),
        ("model calls / panorama", lambda s: num(s["mean_calls"], digits=1)),
        ("tokens / panorama", lambda s: num(s["mean_tokens"], digits=0)),
        ("failed calls", lambda s: str(s["failed_calls"])),
    ]
    for label, cell in rows:
        t.add_row(label, *(cell(s) for s in result["summary"].values()))
    return t


def runs_table(summaries: list[dict]) -> Table:
    """`pixnav runs show`: one row per training run (val: the best validation by loss)."""
    t = Table(title="training runs (val: the best validation by loss)", title_justify="left")
    cols = [("run", "run", "{}"), ("steps", "steps", "{}"), ("train loss", "train_loss", "{:.3f}"),
            ("train acc", "train_acc", "{:.3f}"), ("train track px", "train_track_px", "{:.1f}"),
            ("val step", "val_best_step", "{}"), ("val loss", "val_loss", "{:.3f}"), ("val acc", "val_acc", "{:.3f}"),
            ("val track px", "val_track_px", "{:.1f}"), ("val t=0 px", "val_track_px_t0", "{:.1f}"),
            ("frames/s", "frames_per_s", "{:.0f}"), ("data wait", "data_wait_frac", "{:.2f}")]
    for title, *_ in cols:
        t.add_column(title, justify="left" if title == "run" else "right")
    for s in summaries:
        t.add_row(*[("-" if s[key] is None or s[key] != s[key] else fmt.format(s[key])) for _, key, fmt in cols])
    return t
