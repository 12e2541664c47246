"""interrupts.py: the full-disk error found wherever a library puts it, the note of what was kept, exit codes."""

import errno
import signal

import pytest

from pixnav_cli.interrupts import (
    DiskFullError,
    StopSignal,
    disk_full_error,
    exit_code,
    keeping,
    kept,
    replace_atomically,
    writing,
)
from tests.reliability.helpers import ctrl_c_as_a_terminal_delivers_it


def test_a_full_disk_is_found_in_causes_contexts_groups_and_words():
    full = OSError(errno.ENOSPC, "No space left on device", "/x/y")
    try:
        try:
            raise full
        except OSError as e:
            raise RuntimeError("zarr wrapped it") from e
    except RuntimeError as wrapped:
        assert disk_full_error(wrapped) is full
    assert disk_full_error(ExceptionGroup("writers", [ValueError("x"), full])) is full
    words = disk_full_error(RuntimeError("Error while serializing: I/O error: No space left on device (os error 28)"))
    assert words is not None and words.errno == errno.ENOSPC
    assert disk_full_error(OSError(errno.EACCES, "Permission denied")) is None
    assert disk_full_error(ValueError("nothing about disks")) is None


def test_writing_names_the_file_the_size_and_what_was_kept(tmp_path):
    with keeping(lambda: "rerun with --resume (3 episodes committed)"):
        with pytest.raises(DiskFullError) as e:
            with writing("the report r.json", 2_500_000, tmp_path):
                raise OSError(errno.EDQUOT, "Disk quota exceeded")
    msg = str(e.value)
    assert "quota" in msg and "the report r.json (2.5 MB)" in msg and "free there" in msg and "--resume" in msg
    with pytest.raises(KeyError):  # anything else passes through
        with writing("x"):
            raise KeyError("k")


def test_the_note_of_a_block_an_exception_left_is_kept_for_the_one_line():
    with pytest.raises(KeyboardInterrupt):
        with keeping(lambda: "12 episodes committed"):
            raise StopSignal(signal.SIGTERM)
    assert kept() == "12 episodes committed"


def test_exit_codes_are_128_plus_the_signal():
    assert exit_code(KeyboardInterrupt()) == 130
    assert exit_code(StopSignal(signal.SIGTERM)) == 143
    assert exit_code(StopSignal(signal.SIGHUP)) == 129


def test_replace_atomically_keeps_the_old_file_and_takes_the_temporary_one_away(tmp_path):
    path = tmp_path / "best.safetensors"
    path.write_bytes(b"old")

    def fill_up(tmp):
        tmp.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp))

    with pytest.raises(DiskFullError, match="the checkpoint"):
        replace_atomically(path, fill_up, "the checkpoint")
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["best.safetensors"]


def test_a_stop_signal_waits_for_the_end_of_a_deferred_block():
    import os

    from pixnav_cli.interrupts import deferred_signals, stop_signals

    done = []
    with stop_signals(), pytest.raises(StopSignal) as e:
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            done.append("the commit finished")  # not cut short by the signal
    assert done == ["the commit finished"] and e.value.signum == signal.SIGTERM
    with ctrl_c_as_a_terminal_delivers_it(), pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("again")
    assert done[-1] == "again"
