"""The episode harness on a task without houses: grouping by house in chunks, rows back in report order,
progress per row, videos only where asked, and the worker state built once and closed at the end."""

from dataclasses import dataclass

from pixnav_cli.config import load_config
from pixnav_cli.evaluation import harness
from pixnav_cli.evaluation.harness import EpisodeTask, evaluate_task, house_groups


@dataclass(frozen=True)
class CountingTask(EpisodeTask):
    cfg_json: str
    chunk = 2

    def slots(self, cfg):
        return list(range(7))

    def house(self, cfg, k):
        return k % 3

    def open(self, cfg):
        return {"ran": [], "opened": object()}

    def run_slot(self, state, k, video_dir=None):
        state["ran"].append(k)
        return {"index": k, "success": k % 2 == 0, "video": video_dir is not None, "state": id(state["opened"])}

    def row_order(self, cfg):
        return lambda r: r["index"]

    def describe(self, cfg):
        return {"name": "counting"}

    def video_slots(self, cfg, max_videos):
        return set(range(max_videos or 0))

    def report(self, cfg, info, rows, *, elapsed_s, workers):
        return {"info": info, "rows": rows, "workers": workers}


def test_slots_are_grouped_by_house_in_chunks():
    cfg = load_config()
    assert house_groups(CountingTask(cfg.model_dump_json()), cfg) == [[0, 3], [6], [1, 4], [2, 5]]


def test_evaluate_task_runs_every_slot_once_and_sorts_the_rows(tmp_path):
    cfg = load_config()
    seen = []
    report = evaluate_task(CountingTask(cfg.model_dump_json()), cfg, video_dir=tmp_path / "videos", max_videos=2,
                           progress=seen.append)
    rows = report["rows"]
    assert [r["index"] for r in rows] == list(range(7))
    assert report["info"] == {"name": "counting"} and report["workers"] == 1
    assert [r["index"] for r in rows if r["video"]] == [0, 1] and (tmp_path / "videos").is_dir()
    assert len({r["state"] for r in rows}) == 1  # one worker state for the whole run
    assert [p.done for p in seen] == list(range(1, 8)) and all(p.total == 7 for p in seen)
    assert seen[-1].successes == 4
    assert harness._STATE == {}  # closed at the end


def test_a_report_named_gz_is_gzip_and_reads_back_like_a_plain_one(tmp_path):
    import gzip

    report = {"protocol": {"name": "strict"}, "episodes": [{"sr": float("nan"), "n": 1}]}
    plain = harness.write_report(report, tmp_path / "r.json")
    packed = harness.write_report(report, tmp_path / "r.json.gz")
    assert gzip.decompress(packed.read_bytes()).decode() == plain.read_text()  # NaN became null in both
    assert harness.read_report(packed) == harness.read_report(plain) == {"protocol": {"name": "strict"},
                                                                          "episodes": [{"sr": None, "n": 1}]}
    assert not list(tmp_path.glob(".*.tmp"))  # nothing half-written left behind
