"""Questions typed into the console view, read key by key so the view itself shows the line being typed.

Why not the terminal's own line editing: its echo and the Enter write into the screen the live view
is drawn on, so every question moved the view down a line and left a copy of its borders behind.
Here the terminal's echo and line buffering are off while the view runs (Ctrl-C still interrupts:
signals stay on), the line being typed is part of the view, and the settings are restored on exit.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
from typing import IO, Any

BACKSPACES = ("\x7f", "\b")
ENTER = ("\r", "\n")
MAX_LINE = 80


class TypedLines:
    """A context manager: while inside, keys typed on `stream` (a terminal) build lines put on `lines`."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = sys.stdin if stream is None else stream
        self.lines: queue.Queue[str] = queue.Queue()
        self.typing = ""
        """The line typed so far (shown by the view)."""
        self._saved: Any = None
        self._fd: int | None = None

    @property
    def active(self) -> bool:
        """True when the input is a terminal being read."""
        return self._fd is not None

    def __enter__(self) -> "TypedLines":
        try:
            import termios

            fd = self.stream.fileno()
            if not os.isatty(fd):
                return self
            self._saved = termios.tcgetattr(fd)
            mode = termios.tcgetattr(fd)
            mode[3] &= ~(termios.ECHO | termios.ICANON)  # lflags: no echo, key by key; ISIG kept for Ctrl-C
            mode[6][termios.VMIN], mode[6][termios.VTIME] = 1, 0
            termios.tcsetattr(fd, termios.TCSANOW, mode)
        except (ImportError, OSError, ValueError, AttributeError):  # no terminal (a pipe, /dev/null, Windows)
            self._saved = None
            return self
        self._fd = fd
        threading.Thread(target=self._read, name="console-keys", daemon=True).start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None and self._fd is not None:
            import termios

            try:
                termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            except OSError:
                pass
        self._fd = None

    def _read(self) -> None:
        while self._fd is not None:
            try:
                data = os.read(self._fd, 64)
            except OSError:
                return
            if not data:
                return
            for char in data.decode(errors="ignore"):
                self.key(char)

    def key(self, char: str) -> None:
        """Take one typed character: printable ones extend the line, Backspace shortens it, Enter ends it."""
        if char in ENTER:
            if self.typing.strip():
                self.lines.put(self.typing)
            self.typing = ""
        elif char in BACKSPACES:
            self.typing = self.typing[:-1]
        elif char == "\x15":  # Ctrl-U: the whole line
            self.typing = ""
        elif char.isprintable() and len(self.typing) < MAX_LINE:
            self.typing += char
