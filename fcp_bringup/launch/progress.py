"""A one-line progress bar on stderr (fcp-walk).

On a terminal the line is redrawn in place (carriage return) at most `period` seconds apart; on anything else
(a pipe, a log file, CI) a plain line is written every `log_period` seconds, so logs stay readable.
"""
import sys
import time
from typing import Optional, TextIO


class ProgressBar:
    """bar.update(fraction, text) redraws (rate-limited); bar.finish(text) ends the line."""

    def __init__(self, stream: Optional[TextIO] = None, width: int = 24, period: float = 0.2,
                 log_period: float = 5.0, enabled: bool = True):
        self.stream = stream if stream is not None else sys.stderr
        self.width = int(width)
        self.enabled = bool(enabled)
        try:
            self.interactive = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.interactive = False
        self.period = period if self.interactive else log_period
        self._last = 0.0
        self._drawn = False
        self._len = 0

    def render(self, fraction: float, text: str) -> str:
        f = min(1.0, max(0.0, float(fraction)))
        n = int(round(f * self.width))
        return f"[{'#' * n}{'-' * (self.width - n)}] {100 * f:5.1f} % {text}"

    def update(self, fraction: float, text: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self.period:
            return
        self._last = now
        line = self.render(fraction, text)
        if self.interactive:
            pad = max(0, self._len - len(line))
            self.stream.write("\r" + line + " " * pad)
            self._len = len(line)
            self._drawn = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def clear(self) -> None:
        """End the in-place line (before printing something else)."""
        if self.enabled and self.interactive and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
            self._len = 0

    def finish(self, fraction: float, text: str) -> None:
        if not self.enabled:
            return
        self.update(fraction, text, force=True)
        self.clear()
