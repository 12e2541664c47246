"""Single key presses from the terminal, for the e-stop key and teleoperation.

`KeyReader(stream)` puts a terminal in cbreak mode (keys arrive one by one, without Enter and without echo;
Ctrl-C still raises SIGINT) and reads it in a daemon thread, handing each key's name to a callback: a
letter as itself ('q', 'w'), 'space', the arrows as 'up' / 'down' / 'left' / 'right', and 'eof' once
when the terminal goes away. The terminal's settings are put back when listening ends, whatever ends it.
On a stream that is not a terminal (a pipe, a file, a test runner's stdin) it does nothing.
"""

from __future__ import annotations

import contextlib
import os
import select
import termios
import threading
import tty
from collections.abc import Callable, Iterator
from typing import IO

#: keys that stop the robot at once (the e-stop; in teleoperation, Stop and end)
STOP_KEYS = frozenset({"space", "q", "eof"})

_ARROWS = {b"A": "up", b"B": "down", b"C": "right", b"D": "left"}


def key_names(data: bytes) -> list[str]:
    """The keys in one read from a cbreak terminal: ANSI arrow sequences (ESC [ A, or ESC O A in application
    mode) become arrow names, a space 'space', a printable character itself (lower case)."""
    names: list[str] = []
    i = 0
    while i < len(data):
        if data[i : i + 1] == b"\x1b" and data[i + 1 : i + 2] in (b"[", b"O") and data[i + 2 : i + 3] in _ARROWS:
            names.append(_ARROWS[data[i + 2 : i + 3]])
            i += 3
            continue
        ch = data[i : i + 1]
        if ch == b" ":
            names.append("space")
        elif ch.isalpha():
            names.append(ch.decode().lower())
        i += 1
    return names


def _fileno(stream: int | IO | None) -> int | None:
    if stream is None:
        return None
    if isinstance(stream, int):
        return stream
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):  # io.StringIO, a test runner's stdin
        return None


class KeyReader:
    """Reads key presses from `stream` (a file object or a file descriptor) while `listen()` is active."""

    def __init__(self, stream: int | IO | None) -> None:
        fd = _fileno(stream)
        self.fd = fd if fd is not None and os.isatty(fd) else None

    @property
    def active(self) -> bool:
        """True when the stream is a terminal (else listening does nothing)."""
        return self.fd is not None

    @contextlib.contextmanager
    def listen(self, on_key: Callable[[str], None]) -> Iterator[bool]:
        """Call `on_key(name)` from a reader thread for every key pressed; yields `active`."""
        if self.fd is None:
            yield False
            return
        saved = termios.tcgetattr(self.fd)
        wake_r, wake_w = os.pipe()  # closing the listener wakes the reader's select() at once
        closing = threading.Event()
        thread = threading.Thread(target=self._read_loop, args=(on_key, wake_r, closing), name="pixnav-keys", daemon=True)
        try:
            tty.setcbreak(self.fd, termios.TCSANOW)
            thread.start()
            yield True
        finally:
            closing.set()
            os.write(wake_w, b"x")
            with contextlib.suppress(termios.error):  # EIO: the terminal is gone, nothing to put back
                termios.tcsetattr(self.fd, termios.TCSADRAIN, saved)  # before the join: a second Ctrl-C may cut it short
            thread.join(2.0)
            os.close(wake_r)
            os.close(wake_w)

    def _read_loop(self, on_key: Callable[[str], None], wake_r: int, closing: threading.Event) -> None:
        while True:
            try:
                ready, _, _ = select.select([self.fd, wake_r], [], [])
            except (OSError, ValueError):  # a descriptor was closed under the reader (EBADF)
                if not closing.is_set():  # the terminal's, while listening: as if it hung up
                    on_key("eof")
                return
            if wake_r in ready:
                return
            try:
                data = os.read(self.fd, 64)
            except OSError:  # EIO: the terminal hung up
                data = b""
            if not data:
                on_key("eof")
                return
            for name in key_names(data):
                on_key(name)
