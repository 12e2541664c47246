"""The terminal key reader on a real pseudo-terminal (no terminal needed: CI has none)."""

import io
import os
import queue
import termios

import pytest

from pixnav_cli.robot.keys import KeyReader, key_names


def test_key_names_decodes_letters_space_and_arrows():
    assert key_names(b"wQ \x1b[A\x1b[D\x1bOC\x1b[B1") == ["w", "q", "space", "up", "left", "right", "down"]


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    yield master, slave
    for fd in (master, slave):
        try:
            os.close(fd)
        except OSError:
            pass


def _collect(q, n, timeout=5.0):
    return [q.get(timeout=timeout) for _ in range(n)]


def test_reads_keys_in_cbreak_mode_and_restores_the_terminal(pty_pair):
    master, slave = pty_pair
    before = termios.tcgetattr(slave)
    assert before[3] & termios.ICANON and before[3] & termios.ECHO  # a fresh pty is in canonical mode
    reader = KeyReader(slave)
    got = queue.Queue()
    with reader.listen(got.put) as active:
        assert active and reader.active
        during = termios.tcgetattr(slave)
        assert not during[3] & termios.ICANON and not during[3] & termios.ECHO  # cbreak: key by key, no echo
        assert during[3] & termios.ISIG  # Ctrl-C still raises SIGINT
        os.write(master, b"w")  # no Enter: a key arrives on its own
        assert _collect(got, 1) == ["w"]
        os.write(master, b"\x1b[Ad q")
        assert _collect(got, 4) == ["up", "d", "space", "q"]
    assert termios.tcgetattr(slave) == before


def test_restores_the_terminal_when_the_body_raises(pty_pair):
    _, slave = pty_pair
    before = termios.tcgetattr(slave)
    with pytest.raises(KeyboardInterrupt), KeyReader(slave).listen(lambda _k: None):
        raise KeyboardInterrupt
    assert termios.tcgetattr(slave) == before


def test_terminal_hangup_is_reported_once(pty_pair):
    master, slave = pty_pair
    got = queue.Queue()
    with KeyReader(slave).listen(got.put):
        os.close(master)  # the terminal goes away (a closed ssh session)
        assert _collect(got, 1) == ["eof"]
        with pytest.raises(queue.Empty):
            got.get(timeout=0.3)


def test_not_a_terminal_does_nothing():
    r, w = os.pipe()
    try:
        for stream in (r, io.StringIO("q"), None):
            reader = KeyReader(stream)
            calls = []
            with reader.listen(calls.append) as active:
                os.write(w, b"q")
            assert not active and not reader.active and calls == []
    finally:
        os.close(r)
        os.close(w)


def test_restores_the_terminal_when_a_signal_cuts_the_wait_for_the_reader(pty_pair):
    """The reader thread may still be busy in a callback (the e-stop key sending Stop over a slow link)
    when listening ends; a second Ctrl-C during that wait must not leave the terminal in cbreak mode."""
    import signal
    import threading

    master, slave = pty_pair
    before = termios.tcgetattr(slave)
    busy, release = threading.Event(), threading.Event()

    def on_key(_key):
        busy.set()
        release.wait(5.0)

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    errors, hook = [], threading.excepthook
    threading.excepthook = errors.append
    earlier = set(threading.enumerate())  # readers of earlier tests may still be winding down
    try:
        with pytest.raises(KeyboardInterrupt):
            with KeyReader(slave).listen(on_key):
                os.write(master, b" ")
                assert busy.wait(5.0)
                signal.setitimer(signal.ITIMER_REAL, 0.2)  # arrives while the listener waits for the reader
        assert termios.tcgetattr(slave) == before
        reader = next(t for t in threading.enumerate() if t.name == "pixnav-keys" and t not in earlier)
        os.close(slave)  # the caller closes its terminal while the reader is still in its callback
        release.set()  # the reader leaves its callback and finds its descriptor closed: it ends quietly
        reader.join(5.0)
        assert not reader.is_alive() and errors == []
    finally:
        threading.excepthook = hook
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        release.set()
