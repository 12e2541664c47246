"""`pixnav report compare` on two hand-made reports: paired counts, and nothing written when it refuses."""

import json

import pytest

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
    assert counts == {"both succeed": "1", "only expert": "1", "only random": "0", "both fail": "0",
                      "exact McNemar p (two-sided)": "1"}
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
    assert res.exit_code == 2 and "is not an evaluation report" in res.output
    assert not (tmp_path / "new").exists()


def test_exact_mcnemar_on_known_tables():
    from pixnav_cli.evaluation.metrics import mcnemar_exact

    assert mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(1, 0) == 1.0
    assert mcnemar_exact(6, 0) == pytest.approx(2 / 64)  # six discordant pairs, all one way
    assert mcnemar_exact(21, 8) == pytest.approx(0.02412, abs=1e-5)  # scipy.stats.binomtest(8, 29).pvalue
    assert mcnemar_exact(8, 21) == mcnemar_exact(21, 8)
