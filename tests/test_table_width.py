"""The tour's tables at 80 and 120 columns (issue #32): each fits the terminal and keeps every digit.

The commands run through CliRunner at small sizes, with COLUMNS set as a terminal sets it; the results
console reads the width when it prints, so each table picks its layout (one line per row, intervals
stacked, blank columns named in the caption, or one table per column group) from that width.
"""

from __future__ import annotations

import io
import json
import re

import pytest
from rich.console import Console
from typer.testing import CliRunner

from pixnav_cli.cli.common import out
from pixnav_cli.cli.main import app
from pixnav_cli.cli.tables import RUN_COLUMNS, objectnav_table, results_table, runs_table
from pixnav_cli.policy.curves import load_run
from tests.policy.synthetic import make_store

WIDTHS = (80, 120)
#: a number (or an interval's bracket, a percent sign) cut short by rich's ellipsis
CUT_NUMBER = re.compile(r"[\d.)%-]…")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A real four-step training run of the tiny preset on synthetic stores, with validation."""
    root = tmp_path_factory.mktemp("run")
    train = make_store(root / "train.zarr", 16, seed=0, min_len=3, max_len=8)
    val = make_store(root / "val.zarr", 6, seed=1, min_len=3, max_len=8)
    res = CliRunner().invoke(app, ["--set", "train.val_interval=2", "--set", "train.log_interval=1",
                                   "--set", "train.val_pictures=0", "train", "--data", str(train), "--val", str(val),
                                   "--preset", "tiny", "--steps", "4", "--batch-size", "4", "--logger", "none",
                                   "--out", str(root / "tiny")])
    assert res.exit_code == 0, res.output
    return root


@pytest.fixture(scope="module", params=WIDTHS, ids=[f"{w}-columns" for w in WIDTHS])
def tour(request, tiny_run, tmp_path_factory):
    """(width, {command: stdout}, dir of the reports) of the tour's table commands at one terminal width."""
    width, tmp = request.param, tmp_path_factory.mktemp(f"tour{request.param}")
    commands = {
        "data info": ["data", "info", str(tiny_run / "train.zarr")],
        "eval": ["eval", "--episodes", "2", "--workers", "1", "--report", str(tmp / "eval.json")],
        "eval objectnav": ["eval", "--task", "objectnav", "--planner", "prior", "--perception", "sim", "--policy",
                           "heuristic", "--episodes", "2", "--workers", "1", "--report", str(tmp / "objectnav.json")],
        "sweep-camera": ["sweep-camera", "--policy", "random", "--height", "0.48", "--episodes", "1", "--level", "1-3",
                         "--level", "3-5", "--houses", "1", "--max-steps", "12", "--workers", "1",
                         "--report", str(tmp / "sweep.json"), "--plot", str(tmp / "sweep.png")],
        "runs show": ["runs", "show", str(tiny_run / "tiny"), "--plot", str(tmp / "curves.png")],
    }
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COLUMNS", str(width))
        assert out.width == width, "the results console must read COLUMNS when it prints"
        stdout = {}
        for name, args in commands.items():
            res = CliRunner().invoke(app, args, env={"COLUMNS": str(width)})
            assert res.exit_code == 0, res.output
            stdout[name] = res.stdout
    return width, stdout, tmp


def assert_fits(text: str, width: int) -> None:
    assert text.strip(), "nothing printed"
    assert max(len(line) for line in text.splitlines()) <= width
    assert not CUT_NUMBER.search(text), text
    assert "…" not in text, text  # no header or title cut short either


@pytest.mark.parametrize("command", ["data info", "eval", "eval objectnav", "sweep-camera", "runs show"])
def test_tour_tables_fit_the_terminal_and_cut_no_number(tour, command):
    width, stdout, _ = tour
    assert_fits(stdout[command], width)


def test_eval_tables_print_every_value_and_interval_whole(tour):
    width, stdout, tmp = tour
    for name, report, rows in (("eval", "eval.json", "levels"), ("eval objectnav", "objectnav.json", "per_category")):
        data = json.loads((tmp / report).read_text())
        for s in [*data[rows].values(), *([data["summary"]] if "summary" in data else [])]:
            for key in ("sr", "spl"):
                lo, hi = s[f"{key}_ci95"]
                assert f"{100 * s[key]:.1f}" in stdout[name] and f"{100 * lo:.1f}-{100 * hi:.1f}" in stdout[name]
    words = " ".join(stdout["eval objectnav"].split())
    if width == 80:  # the prior planner calls no model: its blank columns go, and the caption says what they held
        assert "the same in every row: model calls 0.0, tokens 0, model s 0.00" in words
    else:
        assert "tokens" in words and "the same in every row" not in words


def test_runs_show_prints_every_summary_value_whole(tour, tiny_run):
    _, stdout, _ = tour
    summary = load_run(tiny_run / "tiny").summary()
    assert summary["val_best_step"] is not None  # the run validated, so every column holds a number
    for _, _, key, fmt, _ in RUN_COLUMNS:
        assert fmt.format(summary[key]) in stdout["runs show"], key


def test_a_narrow_console_folds_cells_and_never_cuts_them(tour, tiny_run):
    """Narrower than any layout: rich narrows the columns and folds what no longer fits, without an ellipsis."""
    _, _, tmp = tour
    tables = [objectnav_table(json.loads((tmp / "objectnav.json").read_text())),
              results_table(json.loads((tmp / "eval.json").read_text())),
              runs_table([load_run(tiny_run / "tiny").summary()])]
    for width in (30, 50, 70, 100, 160):
        console = Console(width=width, record=True, file=io.StringIO())
        for t in tables:
            console.print(t)
        assert_fits(console.export_text(), width)
