"""Rich tables for results printed on stdout.

A results table is a `FittedTable`: its columns, each with a long and a short header, and cells that may
be a value with its interval. It picks its layout when printed, from the console's width (the terminal,
or COLUMNS, or `Console(width=...)`), and never cuts a number short.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from rich.console import Console, ConsoleOptions, RenderResult
from rich.measure import Measurement
from rich.table import Table
from rich.text import Text

#: a cell: its text, or (value, interval) that a wide layout writes on one line and a narrow one stacks
Cell = str | tuple[str, str]


@dataclass(frozen=True)
class Column:
    header: str  # wide layouts: one line
    short: str  # narrow layouts: short lines ("SR %\n95% CI")
    cells: Sequence[Cell]
    group: str = ""  # the narrowest layout prints each group of columns as its own table


@dataclass(frozen=True)
class Layout:
    inline: bool = True  # an interval in brackets after its value (False: on the line below it)
    short: bool = False  # the columns' short headers
    drop_blank: bool = False  # leave out a column that holds the same 0 or - in every row (the caption says so)
    split: bool = False  # one table per column group, each with the key columns


#: widest first; a table prints in the first that fits the console
LAYOUTS = (Layout(), Layout(short=True), Layout(short=True, drop_blank=True),
           Layout(inline=False, short=True, drop_blank=True), Layout(inline=False, short=True, drop_blank=True, split=True))


def cell_text(cell: Cell, inline: bool = True) -> str:
    if isinstance(cell, str):
        return cell
    value, interval = cell
    return f"{value} ({interval})" if inline else f"{value}\n{interval}"


def _blank(cell: Cell) -> bool:
    """0 or '-' (nothing to read in it)."""
    if not isinstance(cell, str):
        return False
    try:
        return cell == "-" or float(cell) == 0
    except ValueError:
        return False


class FittedTable:
    """A table that prints in the first of `LAYOUTS` whose natural width fits the console. Too wide even
    then (a very narrow terminal), rich narrows its columns and folds their cells onto more lines: every
    column has overflow='fold', so no digit is ever replaced by an ellipsis. The first `keys` columns name
    the rows: left-aligned, and repeated in every table of a split layout."""

    def __init__(self, title: str, columns: Sequence[Column], *, keys: int = 1, caption: str = "",
                 row_styles: Sequence[str | None] | None = None) -> None:
        self.title, self.columns, self.keys, self.caption = title, list(columns), keys, caption
        self.row_styles = list(row_styles) if row_styles is not None else None

    def tables(self, layout: Layout) -> list[Table]:
        """The tables of one layout (more than one only when split)."""
        keys, rest = self.columns[: self.keys], self.columns[self.keys :]
        notes = [self.caption] if self.caption else []
        if layout.drop_blank:
            blank = [c for c in rest if len(set(c.cells)) == 1 and _blank(c.cells[0])]
            if blank:
                rest = [c for c in rest if all(c is not b for b in blank)]
                notes.append("the same in every row: " + ", ".join(f"{c.header} {c.cells[0]}" for c in blank))
        groups = list(dict.fromkeys(c.group for c in rest)) if layout.split else [None]
        tables = []
        for i, group in enumerate(groups):
            cols = keys + [c for c in rest if group is None or c.group == group]
            title = self.title if group is None else (f"{self.title}\n{group}" if i == 0 else group)
            t = Table(title=title, title_justify="left", caption="\n".join(notes) if i == len(groups) - 1 else None,
                      caption_justify="left")
            for k, c in enumerate(cols):
                t.add_column(c.short if layout.short else c.header, justify="left" if k < self.keys else "right",
                             overflow="fold")
            for r in range(len(cols[0].cells)):
                t.add_row(*(cell_text(c.cells[r], layout.inline) for c in cols),
                          style=self.row_styles[r] if self.row_styles else None)
            tables.append(t)
        return tables

    def layouts(self) -> Iterator[list[Table]]:
        for layout in LAYOUTS:
            if layout.split and len({c.group for c in self.columns[self.keys :]}) < 2:
                continue
            yield self.tables(layout)

    def fitting(self, console: Console, options: ConsoleOptions) -> list[Table]:
        """The tables of the first layout whose natural width fits `options.max_width` (else the narrowest)."""
        unbounded = options.update_width(10_000)
        for tables in self.layouts():
            if all(Measurement.get(console, unbounded, t).maximum <= options.max_width for t in tables):
                break
        return tables

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        for i, t in enumerate(self.fitting(console, options)):
            if i:
                yield Text()
            yield t


def info_table(info: dict) -> Table:
    t = Table(title=f"dataset {info['path']}", show_header=False, title_justify="left")
    t.add_column("key", style="bold", overflow="fold")
    t.add_column("value", overflow="fold")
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


def pct(x, ci=None) -> Cell:
    """A rate as a percentage; with `ci`, (value, interval)."""
    if not _ok(x):
        return "-"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        return f"{100 * x:.1f}", f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f}"
    return f"{100 * x:.1f}"


def num(x, ci=None, digits: int = 2) -> Cell:
    """A number; with `ci`, (value, interval)."""
    if not _ok(x):
        return "-"
    if ci is not None and _ok(ci[0]) and _ok(ci[1]):
        return f"{x:.{digits}f}", f"{ci[0]:.2f}-{ci[1]:.2f}"
    return f"{x:.{digits}f}"


def results_table(result: dict) -> FittedTable:
    """`pixnav eval` (pixel goals): SR, SPL and DTG with intervals per level."""
    proto, levels = result["protocol"], result["levels"].items()
    outcome, walk = "success and path", "steps, bumps, stops"
    cols = [
        Column("level", "level", [f"{name} m" for name, _ in levels]),
        Column("n", "n", [str(s["episodes"]) for _, s in levels], outcome),
        Column("SR % (95% CI)", "SR %\n95% CI", [pct(s["sr"], s["sr_ci95"]) for _, s in levels], outcome),
        Column("SPL % (95% CI)", "SPL %\n95% CI", [pct(s["spl"], s["spl_ci95"]) for _, s in levels], outcome),
        Column("DTG m (95% CI)", "DTG m\n95% CI", [num(s["dtg_m"], s["dtg_ci95"]) for _, s in levels], outcome),
        Column("steps", "steps", [num(s["mean_steps"], digits=1) for _, s in levels], walk),
        Column("bumps", "bumps", [num(s["mean_collisions"], digits=1) for _, s in levels], walk),
        Column("stop %", "stop %", [pct(s["stop_rate"]) for _, s in levels], walk),
    ]
    return FittedTable(f"{result['policy']['name']}: {proto['name']} protocol, {proto['split']} split, seed {proto['seed']}", cols)


def sweep_table(result: dict) -> FittedTable:
    """The paper's Table 2 layout: one row per camera, SR/SPL/DTG per level, change vs the baseline."""
    proto, cams = result["protocol"], result["cameras"]
    cols = [Column("height m", "height\nm", [f"{c['height_m']:.2f}" for c in cams]),
            Column("HFOV deg", "HFOV\ndeg", [f"{c['hfov_deg']:g}" for c in cams])]
    for lv in cams[0]["levels"]:
        for key, name in (("sr", "SR %"), ("spl", "SPL %"), ("dtg_m", "DTG m")):
            cells = []
            for cam in cams:
                v, rel = cam["levels"][lv][key], cam["relative_to_baseline"][lv][key]
                text = "-" if not _ok(v) else (f"{v:.2f}" if key == "dtg_m" else f"{100 * v:.1f}")
                cells.append((text, f"{100 * rel:+.0f}%") if not cam["baseline"] and rel is not None else text)
            cols.append(Column(f"{lv} m {name}", f"{lv} m\n{name}", cells, f"{lv} m"))
    return FittedTable(f"camera sweep: {result['policy']['name']} ({proto['name']} protocol, {proto['split']} split, "
                       f"{proto['episodes_per_level']} episodes per level)", cols, keys=2,
                       row_styles=["bold" if c["baseline"] else None for c in cams])


def objectnav_table(result: dict) -> FittedTable:
    """`pixnav eval --task objectnav`: SR, SPL, DTG and the planner's cost, overall and per target."""
    a, proto = result["agent"], result["protocol"]
    rows = [(name, s) for name, s in [("all", result["summary"]), *result["per_category"].items()] if s.get("episodes")]

    def col(header: str, short: str, cell, group: str) -> Column:
        return Column(header, short, [cell(s) for _, s in rows], group)

    outcome, cost = "success and path", "planner cost"
    cols = [
        Column("target", "target", [name for name, _ in rows]),
        col("episodes", "n", lambda s: str(s["episodes"]), outcome),
        col("SR % (95% CI)", "SR %\n95% CI", lambda s: pct(s["sr"], s["sr_ci95"]), outcome),
        col("SPL % (95% CI)", "SPL %\n95% CI", lambda s: pct(s["spl"], s["spl_ci95"]), outcome),
        col("DTG m", "DTG\nm", lambda s: num(s["dtg_m"]), outcome),
        col("steps", "steps", lambda s: num(s["mean_steps"], digits=0), outcome),
        col("cycles", "cycles", lambda s: num(s["mean_plans"], digits=1), cost),
        col("plan calls", "plan\ncalls", lambda s: num(s.get("mean_planner_calls"), digits=1), cost),
        col("model calls", "model\ncalls", lambda s: num(s["mean_model_calls"], digits=1), cost),
        col("tokens", "tokens", lambda s: num(s["mean_prompt_tokens"] + s["mean_completion_tokens"], digits=0), cost),
        col("model s", "model\ns", lambda s: num(s["mean_model_latency_s"]), cost),
    ]
    caption = "\n".join(f"same rollouts under {p}: SR {cell_text(pct(b['overall']['sr'], b['overall']['sr_ci95']))} %, "
                         f"SPL {cell_text(pct(b['overall']['spl'], b['overall']['spl_ci95']))} %"
                         for p, b in result["protocols"].items() if p != proto["name"] and b["overall"].get("episodes"))
    return FittedTable(f"objectnav: planner {a['planner']}, perception {a['perception']}, policy {a['policy']['name']}; "
                       f"{proto['name']} protocol (Stop < {proto['success_distance_m']:g} m of a viewpoint), "
                       f"{proto['split']} split, seed {proto['seed']}", cols, caption=caption)


def planner_table(result: dict) -> FittedTable:
    """`pixnav eval --task planner`: each baseline's room localization and clustering scores."""
    p, summary = result["protocol"], result["summary"]
    rows = [
        ("room localization % (95% CI)", lambda s: pct(s["localization"]["rate"], s["localization"]["ci95"])),
        ("room clustering % (95% CI)", lambda s: pct(s["clustering"]["rate"], s["clustering"]["ci95"])),
        ("view-pair Rand index", lambda s: num(s["rand_index"], digits=3)),
        ("mean |room count error|", lambda s: num(s["mean_abs_room_count_error"])),
        ("model calls / panorama", lambda s: num(s["mean_calls"], digits=1)),
        ("tokens / panorama", lambda s: num(s["mean_tokens"], digits=0)),
        ("failed calls", lambda s: str(s["failed_calls"])),
    ]
    cols = [Column("metric", "metric", [label for label, _ in rows])]
    cols += [Column(name, name, [cell(s) for _, cell in rows], name) for name, s in summary.items()]
    return FittedTable(f"planner cluster stage: {p['panoramas']} panoramas, {p['split']} split, seed {p['seed']}, "
                       f"perception {p['perception']} (view room types {pct(result['view_type_accuracy'])} % right)", cols)


#: `pixnav runs show`'s columns: (header, short header, summary key, format, group)
RUN_COLUMNS = (("steps", "steps", "steps", "{}", "train"), ("train loss", "train\nloss", "train_loss", "{:.3f}", "train"),
               ("train acc", "train\nacc", "train_acc", "{:.3f}", "train"),
               ("train track px", "train\ntrack\npx", "train_track_px", "{:.1f}", "train"),
               ("val step", "val\nstep", "val_best_step", "{}", "val"), ("val loss", "val\nloss", "val_loss", "{:.3f}", "val"),
               ("val acc", "val\nacc", "val_acc", "{:.3f}", "val"), ("val track px", "val\ntrack\npx", "val_track_px", "{:.1f}", "val"),
               ("val t=0 px", "val\nt=0\npx", "val_track_px_t0", "{:.1f}", "val"),
               ("frames/s", "frames\n/s", "frames_per_s", "{:.0f}", "train"), ("data wait", "data\nwait", "data_wait_frac", "{:.2f}", "train"))


def runs_table(summaries: list[dict]) -> FittedTable:
    """`pixnav runs show`: one row per training run (val: the best validation by loss)."""
    cols = [Column("run", "run", [s["run"] for s in summaries])]
    cols += [Column(header, short, ["-" if not _ok(s[key]) else fmt.format(s[key]) for s in summaries], group)
             for header, short, key, fmt, group in RUN_COLUMNS]
    return FittedTable("training runs (val: the best validation by loss)", cols)
