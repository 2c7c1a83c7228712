"""A small progress bar on stderr (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import Optional, TextIO


class Progress:
    """`done/total` episodes with a bar, the running SR and the step rate; redrawn in place on a
    terminal, one line per episode otherwise."""

    def __init__(self, total: int, label: str, enabled: bool = True, stream: Optional[TextIO] = None):
        self.total = max(0, int(total))
        self.label = label
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.successes = 0
        self.steps = 0
        self.start = time.monotonic()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_draw = 0.0
        if self.enabled and self._tty:
            self._draw()

    def step(self, n: int = 1) -> None:
        self.steps += n
        if self.enabled and self._tty and time.monotonic() - self._last_draw > 0.2:
            self._draw()

    def episode(self, success: bool) -> None:
        self.done += 1
        self.successes += int(bool(success))
        if self.enabled:
            self._draw(newline=not self._tty)

    def close(self) -> None:
        if self.enabled and self._tty:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()

    def line(self) -> str:
        width = 24
        frac = self.done / self.total if self.total else 0.0
        filled = int(round(frac * width))
        bar = "#" * filled + "." * (width - filled)
        elapsed = max(time.monotonic() - self.start, 1e-9)
        sr = 100.0 * self.successes / self.done if self.done else 0.0
        return (
            f"{self.label} [{bar}] {self.done}/{self.total} episodes, SR {sr:.1f}%, "
            f"{self.steps / elapsed:.1f} steps/s, {elapsed:.0f}s"
        )

    def _draw(self, newline: bool = False) -> None:
        self._last_draw = time.monotonic()
        text = self.line()
        if newline:
            self.stream.write(text + "\n")
        else:
            self.stream.write("\r" + text + "\x1b[K")
        self.stream.flush()
