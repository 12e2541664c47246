import subprocess
import sys

import pytest
import yaml

from pixnav_cli.config import PixnavConfig, load_config, with_overrides
from pixnav_cli.errors import ConfigError


def test_defaults_match_paper_camera():
    cfg = PixnavConfig()
    assert (cfg.camera.height_m, cfg.camera.hfov_deg, cfg.camera.width, cfg.camera.height) == (0.88, 79.0, 160, 120)
    assert cfg.actions.forward_m == 0.25 and cfg.actions.turn_deg == 30 and cfg.agent.radius_m == 0.18


def test_every_field_is_described():
    def walk(model):
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no description"
            ann = info.annotation
            if isinstance(ann, type) and issubclass(ann, PixnavConfig.__mro__[1]):
                walk(ann)

    walk(PixnavConfig)


def test_precedence(tmp_path):
    f = tmp_path / "run.yaml"
    f.write_text(yaml.safe_dump({"camera": {"hfov_deg": 60, "height_m": 1.0}}))
    cfg = load_config(f, ["camera.hfov_deg=70"], {"camera.hfov_deg": None, "camera.height_m": 0.5})
    assert cfg.camera.hfov_deg == 70  # --set beats file
    assert cfg.camera.height_m == 0.5  # flag beats file
    cfg = load_config(f, ["camera.hfov_deg=70"], {"camera.hfov_deg": 90})
    assert cfg.camera.hfov_deg == 90  # flag beats --set


def test_bad_value_names_key_and_range():
    with pytest.raises(ConfigError) as exc:
        load_config(None, ["camera.hfov_deg=500"])
    assert "camera.hfov_deg" in str(exc.value) and "<= 150" in str(exc.value)


def test_unknown_key_lists_valid_keys():
    with pytest.raises(ConfigError) as exc:
        load_config(None, ["camera.hfvo_deg=5"])
    assert "hfov_deg" in str(exc.value)


def test_cross_field_validation():
    with pytest.raises(ConfigError):
        load_config(None, ["scene.min_rooms=8", "scene.max_rooms=4"])


def test_with_overrides_validates():
    cfg = with_overrides(PixnavConfig(), **{"camera.hfov_deg": 100})
    assert cfg.camera.hfov_deg == 100
    with pytest.raises(ConfigError):
        with_overrides(cfg, **{"camera.width": 0})


def test_cli_config_show_and_errors(runner, cli, tmp_path):
    res = runner.invoke(cli, ["--set", "camera.hfov_deg=90", "config", "show"])
    assert res.exit_code == 0
    assert yaml.safe_load(res.stdout)["camera"]["hfov_deg"] == 90
    res = runner.invoke(cli, ["--set", "camera.hfov_deg=900", "config", "show"])
    assert res.exit_code == 2
    assert "camera.hfov_deg" in res.output and "Traceback" not in res.output
    res = runner.invoke(cli, ["--config", str(tmp_path / "missing.yaml"), "config", "show"])
    assert res.exit_code == 2 and "not found" in res.output


def test_help_does_not_import_heavy_libraries():
    code = (
        "import sys; from typer.testing import CliRunner; from pixnav_cli.cli.main import app;"
        "r = CliRunner().invoke(app, ['--help']); assert r.exit_code == 0, r.output;"
        "heavy = [m for m in ('torch', 'pybullet', 'zarr', 'cv2') if m in sys.modules]; print(heavy)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]", res.stdout


def test_usage_lines_name_subcommands_only_where_there_are_some(runner, cli):
    """`pixnav gen --help` said "Usage: pixnav gen [OPTIONS] COMMAND [ARGS]..." though gen has no commands."""
    from pixnav_cli.cli.main import COMMANDS

    for _, name, _ in COMMANDS:
        res = runner.invoke(cli, [name, "--help"], terminal_width=200)
        assert res.exit_code == 0, (name, res.output)
        usage = next(line for line in res.output.splitlines() if "Usage:" in line)
        assert ("COMMAND" in usage) == ("Commands" in res.output), (name, usage)


def test_set_reaches_into_a_discriminated_union_section():
    cfg = load_config(None, ["planner.grounding.type=http", "planner.grounding.url=http://127.0.0.1:9/g"])
    assert cfg.planner.grounding.type == "http" and cfg.planner.grounding.url == "http://127.0.0.1:9/g"
