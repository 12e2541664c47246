"""`pixnav report compare` on two hand-made reports: paired counts, and nothing written when it refuses."""

import json

PROTOCOL = {"name": "strict", "split": "val", "seed": 0, "episodes_per_level": 2, "levels": ["1-3"], "houses": 10,
            "success_distance_m": 1.0, "stop_required": True, "max_steps": 500}


def _report(path, name: str, successes: list[bool], **protocol) -> str:
    rows = [{"level": "1-3", "index": i, "success": ok, "stopped": True, "geodesic_m": 2.0, "house_index": i}
            for i, ok in enumerate(successes)]
    path.write_text(json.dumps({"policy": {"name": name}, "protocol": {**PROTOCOL, **protocol}, "episodes": rows}))
    return str(path)


def test_compare_counts_pairs_and_writes_the_page(runner, cli, tmp_path):
    a, b = _report(tmp_path / "a.json", "expert", [True, True]), _report(tmp_path / "b.json", "random", [True, False])
    res = runner.invoke(cli, ["report", "compare", a, b, "--html", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    counts = dict(line.strip().split(": ") for line in res.stdout.splitlines())
    assert counts == {"both succeed": "1", "only expert": "1", "only random": "0", "both fail": "0"}
    page = (tmp_path / "cmp" / "index.html").read_text()
    assert "expert vs random" in page and page.count("<tr class=ep") == 1
    assert sorted(p.name for p in (tmp_path / "cmp").iterdir()) == ["index.html"]


def test_compare_that_fails_creates_no_folder(runner, cli, tmp_path):
    a = _report(tmp_path / "a.json", "expert", [True, True])
    b = _report(tmp_path / "b.json", "random", [True, False], seed=1)
    out = tmp_path / "new" / "cmp"
    res = runner.invoke(cli, ["report", "compare", a, b, "--html", str(out)])
    assert res.exit_code == 2 and "differ in seed" in res.output
    assert not (tmp_path / "new").exists()
    (tmp_path / "c.json").write_text("{}")  # not a report
    res = runner.invoke(cli, ["report", "compare", a, str(tmp_path / "c.json"), "--html", str(out)])
    assert res.exit_code == 2 and "is not a pixel-goal evaluation report" in res.output
    assert not (tmp_path / "new").exists()
