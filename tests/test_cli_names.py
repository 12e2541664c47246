"""Issue #32, items 4-6: a misspelled name is answered with every name and the nearest one; the root's options
work after the subcommand and a --set without '=' is answered with the form that works; help shows no value
beside a switch and the config's value as the default of a flag that takes it from there; config show --explain."""

from __future__ import annotations

import pytest
import yaml

from pixnav_cli.config import PixnavConfig, load_config
from pixnav_cli.config.loader import config_to_yaml
from pixnav_cli.errors import ConfigError, unknown_name
from tests.reliability.test_bad_input import one_line


def test_unknown_name_lists_every_name_and_the_nearest():
    assert unknown_name("--planner", "prir", ["llm", "prior", "random"]) == (
        "unknown --planner 'prir': did you mean 'prior'? use one of llm, prior, random")
    assert unknown_name("--planner", "zzz", ["llm", "prior"]) == "unknown --planner 'zzz': use one of llm, prior"


# -- item 4: misspelled names, through the CLI ----------------------------------------------------------
@pytest.mark.parametrize(("args", "line"), [
    (["eval", "--task", "objectnav", "--planner", "prir", "--policy", "expert"],
     "unknown --planner 'prir': did you mean 'prior'? use one of llm, prior, random"),
    (["eval", "--task", "planner", "--planner", "geometrc"],
     "unknown --planner 'geometrc': did you mean 'geometric'? use one of geometric, llm"),
    (["plan", "--sim-seed", "1", "--target", "bed", "--planner", "prir"],
     "unknown --planner 'prir': did you mean 'prior'? use one of llm, prior"),
    (["eval", "--task", "objectnav", "--perception", "vml", "--policy", "expert"],
     "unknown --perception 'vml': did you mean 'vlm'? use one of auto, vlm, sim"),
    (["plan", "--sim-seed", "1", "--target", "bed", "--planner", "prior", "--grounding", "vml"],
     "unknown --grounding 'vml': did you mean 'vlm'? use one of vlm, http, sim, learned, auto"),
    (["train", "--data", "nowhere.zarr", "--preset", "tiy"],
     "unknown --preset 'tiy': did you mean 'tiny'? use one of paper, small, tiny"),
    (["--set", "robot.backend.type=creat3", "config", "show"],
     "unknown robot.backend.type 'creat3': did you mean 'create3'? use one of sim, create3, ros2"),
    (["--set", "robot.backend.type=ros2", "--set", "robot.backend.mode=cmdvel", "config", "show"],  # not ros2.mode
     "unknown robot.backend.mode 'cmdvel': did you mean 'cmd_vel'? use one of cmd_vel, actions"),
    (["--set", "model.preset=smal", "config", "show"],
     "unknown model.preset 'smal': did you mean 'small'? use one of paper, small, tiny"),
    (["--set", "camera.hfov_dg=90", "config", "show"],
     "unknown camera key 'hfov_dg': did you mean 'hfov_deg'? use one of height_m, hfov_deg, width, height, pitch_deg, "
     "near_m, far_m"),
    (["--set", "camra.hfov_deg=90", "config", "show"],
     "unknown config key 'camra' (in camra.hfov_deg): did you mean 'camera'? use one of camera, actions, agent,"),
])
def test_a_misspelled_name_gets_every_name_and_the_nearest(cli, runner, args, line):
    assert one_line(runner.invoke(cli, args)).startswith(f"error: {line}")


def test_drive_robot_names_every_robot_and_the_nearest(cli, runner):
    """drive checks --robot with robot.base.check_robot_type: the command's line suggests the nearest too."""
    from pixnav_cli.robot.base import check_robot_type

    with pytest.raises(ConfigError, match=r"^unknown --robot 'creat3': did you mean 'create3'\? use one of create3, ros2, sim$"):
        check_robot_type("creat3")
    one_line(runner.invoke(cli, ["drive", "--robot", "creat3", "--dry-run"]), "unknown --robot 'creat3'", "did you mean 'create3'",
             "create3, ros2, sim")


def test_an_unknown_key_in_a_config_file_is_named_without_the_union_tag(tmp_path):
    f = tmp_path / "run.yaml"
    f.write_text("robot:\n  camera: {type: oakd, fsp: 3}\n")
    with pytest.raises(ConfigError) as exc:
        load_config(f)
    assert str(exc.value).startswith(f"unknown robot.camera key 'fsp' (from {f}): did you mean 'fps'? use one of type,")


def test_a_bad_number_still_names_its_range_and_fix(cli, runner):
    one_line(runner.invoke(cli, ["--set", "camera.hfov_deg=900", "config", "show"]),
             "camera.hfov_deg=900", "allowed: >= 20.0 and <= 150.0", "fix with --set camera.hfov_deg=")


# -- item 5: the root's options --------------------------------------------------------------------------
@pytest.mark.parametrize(("args", "line"), [
    (["--set", "camera.hfov_deg", "90", "config", "show"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=90"),
    (["-s", "camera.hfov_deg", "90", "config", "show"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=90"),
    (["--set=camera.hfov_deg", "90", "config", "show"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=90"),
    (["--set", "camera.hfov_deg", "config", "show"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=VALUE"),
    (["--set", "camera.hfov_deg 90", "config", "show"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=90"),
    (["config", "show", "--set", "camera.hfov_deg", "90"], "error: --set takes KEY=VALUE: --set camera.hfov_deg=90"),
])
def test_a_set_without_equals_is_answered_with_the_form_that_works(cli, runner, args, line):
    assert one_line(runner.invoke(cli, args)) == line


@pytest.mark.parametrize("args", [
    ["config", "show", "--set", "camera.hfov_deg=91"],
    ["config", "show", "--set=camera.hfov_deg=91", "--json"],
    ["config", "show", "-s", "camera.hfov_deg=91"],
    ["--set", "camera.hfov_deg=60", "config", "show", "--set", "camera.hfov_deg=91"],  # the later one wins
    ["config", "--set", "camera.hfov_deg=91", "show"],
])
def test_set_after_the_subcommand(cli, runner, args):
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert yaml.safe_load(res.stdout)["camera"]["hfov_deg"] == 91


def test_config_and_verbose_after_the_subcommand(cli, runner, tmp_path):
    f = tmp_path / "run.yaml"
    f.write_text("camera: {hfov_deg: 70}\n")
    res = runner.invoke(cli, ["config", "show", "-v", "--config", str(f)])
    assert res.exit_code == 0, res.output
    assert yaml.safe_load(res.stdout)["camera"]["hfov_deg"] == 70
    one_line(runner.invoke(cli, ["config", "show", "--config", str(tmp_path / "missing.yaml")]), "not found")


def test_hoisting_leaves_option_values_and_what_follows_double_dash_alone():
    from typer.main import get_command

    from pixnav_cli.cli.common import hoist_root_options
    from pixnav_cli.cli.main import app

    root = get_command(app)
    # a value of the command's own option that looks like --set stays its value; after `--` nothing moves
    assert hoist_root_options(root, ["plan", "--target", "--set", "--set", "a=1"]) == ["--set", "a=1", "plan", "--target", "--set"]
    assert hoist_root_options(root, ["config", "show", "--", "--set", "a=1"]) == ["config", "show", "--", "--set", "a=1"]
    assert hoist_root_options(root, ["-v", "gen", "-n", "3", "-c", "x.yaml"]) == ["-v", "-c", "x.yaml", "gen", "-n", "3"]


# -- item 6: help ------------------------------------------------------------------------------------------
def test_switches_show_no_value_in_help(cli, runner):
    for args in (["config", "show", "--help"], ["gen", "--help"], ["--help"], ["config", "--help"]):
        res = runner.invoke(cli, args, terminal_width=200)
        assert res.exit_code == 0, res.output
        assert "<bool>" not in res.output, (args, res.output)
        assert "--json" in res.output or "--version" in res.output or "show" in res.output
    assert "<int>" in runner.invoke(cli, ["gen", "--help"], terminal_width=200).output  # a value still shows its type


def _help_row(output: str, flag: str) -> str:
    """The help row of `flag` with its continuation lines (a wide terminal: one option's text, joined)."""
    rows, inside = [], False
    for line in output.splitlines():
        cells = line.strip("│ ").split()
        if cells and cells[0].startswith("--"):
            inside = cells[0] == flag
        if inside:
            rows.append(" ".join(cells))
    return " ".join(rows)


def test_help_shows_the_config_default_of_a_flag(cli, runner, tmp_path):
    res = runner.invoke(cli, ["gen", "--help"], terminal_width=200)
    assert "[default: 1000 (gen.episodes)]" in _help_row(res.output, "--episodes"), res.output
    assert "[default: 200 (gen.houses)]" in _help_row(res.output, "--houses")
    assert "[default:" not in _help_row(res.output, "--relabel-with")  # null in the config: nothing to show
    res = runner.invoke(cli, ["eval", "--help"], terminal_width=200)
    assert "[default: 1-3, 3-5 (eval.levels)]" in _help_row(res.output, "--level")
    # the config a run would use: --config and --set, before or after the command
    f = tmp_path / "run.yaml"
    f.write_text("gen: {episodes: 40}\n")
    assert "[default: 40 (gen.episodes)]" in _help_row(runner.invoke(cli, ["--config", str(f), "gen", "-h"], terminal_width=200).output, "--episodes")
    assert "[default: 7 (gen.episodes)]" in _help_row(runner.invoke(cli, ["gen", "-h", "--set", "gen.episodes=7"], terminal_width=200).output, "--episodes")


def test_config_show_explain_is_yaml_with_each_description(cli, runner):
    res = runner.invoke(cli, ["--set", "camera.hfov_deg=90", "config", "show", "--explain"], terminal_width=60)
    assert res.exit_code == 0, res.output
    assert yaml.safe_load(res.stdout) == load_config(None, ["camera.hfov_deg=90"]).model_dump(mode="json")
    assert "  hfov_deg: 90.0  # Horizontal field of view, degrees\n" in res.stdout
    assert "# The agent's RGB camera\ncamera:\n" in res.stdout
    described = [ln for ln in res.stdout.splitlines() if ":" in ln and not ln.lstrip().startswith("#") and not ln.endswith(":")]
    assert described and all("  # " in ln for ln in described)  # every value has its description
    one_line(runner.invoke(cli, ["config", "show", "--explain", "--json"]), "drop --json or --explain")


@pytest.mark.parametrize("text", ["a # b", "x: y", "line1\nline2", "'quoted'", "", "é", "- dash"])
def test_explained_yaml_loads_to_the_same_tree_whatever_the_values(text):
    cfg = PixnavConfig().model_copy(deep=True)
    cfg.planner.prompts_dir = text
    cfg.planner.prompt_versions = {"plan": 1, "a b": 2}
    assert yaml.safe_load(config_to_yaml(cfg, explain=True)) == cfg.model_dump(mode="json")


def test_config_show_is_never_rewrapped(cli, runner):
    """rich wrapped long lines at the terminal width, and a wrapped value or comment is no longer YAML."""
    long = "/a/path/" + "x" * 120 + " y"
    for extra in ([], ["--explain"]):
        res = runner.invoke(cli, ["--set", f"planner.prompts_dir={long}", "config", "show", *extra], terminal_width=60)
        assert yaml.safe_load(res.stdout)["planner"]["prompts_dir"] == long


def test_eval_task_names_every_task_and_the_nearest(cli, runner):
    one_line(runner.invoke(cli, ["eval", "--task", "objnav", "--episodes", "1"]), "unknown --task 'objnav'",
             "did you mean 'objectnav'", "pixelnav, objectnav, planner")
