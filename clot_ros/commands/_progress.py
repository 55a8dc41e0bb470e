"""A minimal progress bar for long offline runs (written to stderr, never to stdout)."""

import sys
import time

BAR_WIDTH = 30
# Not a terminal (a log file, a pipe, CI): one line per step of the bar or per this many
# seconds, instead of a redraw per finished item (930 of them for a validate).
LINE_INTERVAL_S = 10.0


class ProgressBar:
    """``bar(done, total)`` shows ``label [#####.....] done/total  elapsed`` on stderr.

    On a terminal the line is redrawn in place; elsewhere a new line is written whenever the
    bar grows by a step, at least every :data:`LINE_INTERVAL_S`, and when the work is done.
    """

    def __init__(self, label: str, enabled: bool = True) -> None:
        self._label = label
        self._enabled = enabled
        self._start = time.monotonic()
        self._drawn = False
        self._redraw = sys.stderr.isatty()
        self._last_filled = -1
        self._last_line = self._start

    def __call__(self, done: int, total: int) -> None:
        if not self._enabled:
            return
        filled = int(BAR_WIDTH * done / total) if total > 0 else BAR_WIDTH
        now = time.monotonic()
        text = (f'{self._label} [{"#" * filled}{"." * (BAR_WIDTH - filled)}] '
                f'{done}/{total}  {now - self._start:.1f} s')
        if self._redraw:
            sys.stderr.write('\r' + text)
            self._drawn = True
        elif (filled != self._last_filled or done >= total
              or now - self._last_line >= LINE_INTERVAL_S):
            sys.stderr.write(text + '\n')
            self._last_filled, self._last_line = filled, now
        sys.stderr.flush()

    def close(self) -> None:
        if self._drawn:
            sys.stderr.write('\n')
            sys.stderr.flush()
