"""A one-line progress bar on stderr (``evaluate``'s)."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``label [####....] done/total episodes  elapsed s`` on stderr, redrawn on :meth:`update`."""

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled, self.done = total, label, enabled, 0
        self.start = time.monotonic()
        self._draw()

    def update(self, n: int) -> None:
        """``n`` more episodes done."""
        self.done += n
        self._draw()
        if self.enabled and self.done >= self.total:
            sys.stderr.write("\n")
            sys.stderr.flush()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 24
        fill = int(width * self.done / max(self.total, 1))
        elapsed = time.monotonic() - self.start
        sys.stderr.write(
            f"\r{self.label:<18} [{'#' * fill}{'.' * (width - fill)}] "
            f"{self.done}/{self.total} episodes  {elapsed:5.1f} s"
        )
        sys.stderr.flush()
