import pytest

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.errors import ConfigError
from pixnav_cli.planner.prompts import PLACEHOLDER, get_template, load_templates, parse_template
from pixnav_cli.planner.session import PromptSet

STAGES = {"perceive_room", "perceive_objects", "summarize", "cluster", "plan", "ground", "repair"}


def test_every_template_renders_with_no_variable_left_over():
    templates = load_templates()
    assert STAGES <= {t.name for t in templates.values()}
    for tpl in templates.values():
        values = {v: f"<{v.upper()}>" for v in tpl.variables}
        text = tpl.render(**values)
        assert not PLACEHOLDER.search(text), tpl.ref
        assert "{{" not in text and "}}" not in text, tpl.ref
        for v in tpl.variables:
            assert f"<{v.upper()}>" in text, (tpl.ref, v)


def test_render_rejects_missing_and_extra_values():
    tpl = get_template("plan")
    values = {v: "x" for v in tpl.variables}
    with pytest.raises(ConfigError, match="missing \\['target'\\]"):
        tpl.render(**{k: v for k, v in values.items() if k != "target"})
    with pytest.raises(ConfigError, match="unexpected \\['colour'\\]"):
        tpl.render(**values, colour="red")


def _write(path, header_vars, body):
    name, version = path.name.split(".")[:2]
    path.write_text(f"# prompt: {name}\n# version: {version[1:]}\n# variables: {header_vars}\n---\n{body}\n")
    return path


def test_unused_or_undeclared_variable_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="never uses"):
        parse_template(_write(tmp_path / "a.v1.txt", "x, y", "only {{x}}"))
    with pytest.raises(ConfigError, match="not named"):
        parse_template(_write(tmp_path / "b.v1.txt", "x", "{{x}} and {{z}}"))
    with pytest.raises(ConfigError, match="file name disagrees"):
        parse_template(_write(tmp_path / "c.v2.txt", "x", "{{x}}").rename(tmp_path / "c.v3.txt"))
    ok = parse_template(_write(tmp_path / "d.v1.txt", "x", 'json {"a": 1} and {{ x }}'))
    assert ok.render(x="X") == 'json {"a": 1} and X\n'


def test_highest_version_wins_unless_pinned(tmp_path):
    _write(tmp_path / "plan.v1.txt", "t", "one {{t}}")
    _write(tmp_path / "plan.v3.txt", "t", "three {{t}}")
    assert get_template("plan", str(tmp_path)).ref == "plan.v3"
    assert get_template("plan.v1", str(tmp_path)).ref == "plan.v1"
    prompts = PromptSet(PlannerConfig(prompts_dir=str(tmp_path), prompt_versions={"plan": 1}))
    assert prompts.get("plan").render(t="a") == "one a\n" and prompts.used == {"plan": "plan.v1"}
    with pytest.raises(ConfigError, match="no prompt named 'nope'"):
        get_template("nope", str(tmp_path))


def test_missing_prompts_dir_names_the_key(tmp_path):
    with pytest.raises(ConfigError, match="planner.prompts_dir"):
        load_templates(str(tmp_path / "absent"))
