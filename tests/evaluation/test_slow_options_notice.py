"""`eval --videos/--html` says when it starts how many episodes get a video and that videos are slow (#32)."""

import re

import pytest

from tests.objectnav.conftest import TINY_SETS

SETS = [arg for s in TINY_SETS for arg in ("--set", s)]
NOTICE = re.compile(r"note: (--html|--videos) records videos of (\d+) of (\d+) episodes only \(--max-videos, ([a-z_.]+)\), "
                    r"and drawing and VP9-encoding each takes several times as long as its episode")


def notice(stderr: str) -> re.Match | None:
    return NOTICE.search(" ".join(stderr.split()))  # rich wraps the line at the terminal's width


@pytest.mark.parametrize("flag", ["--html", "--videos"])
def test_pixelnav_names_its_videos_before_the_first_episode(runner, cli, tmp_path, flag):
    out = tmp_path / "out"
    res = runner.invoke(cli, ["eval", "--policy", "heuristic", "--episodes", "3", "--level", "1-3", "--houses", "1",
                              "--max-steps", "5", "--workers", "1", "--max-videos", "2", flag, str(out)])
    assert res.exit_code == 0, res.output
    found = notice(res.stderr)
    assert found and found.groups() == (flag, "2", "3", "eval.max_videos"), res.stderr
    videos = out / "videos" if flag == "--html" else out
    assert len(list(videos.glob("*.webm"))) == 2  # the notice's count is what was written
    assert res.stderr.index("note: --") < res.stderr.index("videos: ")  # said at the start, not after the run


def test_objectnav_names_its_setting(runner, cli, tmp_path):
    res = runner.invoke(cli, SETS + ["eval", "--task", "objectnav", "--planner", "prior", "--perception", "sim", "--policy",
                                     "heuristic", "-n", "2", "--max-steps", "10", "--workers", "1", "--max-videos", "1",
                                     "--videos", str(tmp_path / "v")])
    assert res.exit_code == 0, res.output
    found = notice(res.stderr)
    assert found and found.groups() == ("--videos", "1", "2", "objectnav.max_videos"), res.stderr
    assert len(list((tmp_path / "v").glob("*.webm"))) == 1


@pytest.mark.parametrize("extra", [[], ["--videos", "VIDEOS", "--max-videos", "0"]])
def test_no_notice_without_videos(runner, cli, tmp_path, extra):
    args = [str(tmp_path / "v") if a == "VIDEOS" else a for a in extra]
    res = runner.invoke(cli, ["eval", "--policy", "heuristic", "--episodes", "1", "--level", "1-3", "--houses", "1",
                              "--max-steps", "3", "--workers", "1", *args])
    assert res.exit_code == 0, res.output
    assert "records videos" not in res.stderr
