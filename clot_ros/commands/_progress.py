"""A minimal progress bar for long offline runs (written to stderr, never to stdout)."""

import sys
import time

BAR_WIDTH = 30


class ProgressBar:
    """``bar(done, total)`` redraws ``label [#####.....] done/total  elapsed`` on stderr."""

    def __init__(self, label: str, enabled: bool = True) -> None:
        self._label = label
        self._enabled = enabled
        self._start = time.monotonic()
        self._drawn = False

    def __call__(self, done: int, total: int) -> None:
        if not self._enabled:
            return
        filled = int(BAR_WIDTH * done / total) if total > 0 else BAR_WIDTH
        elapsed = time.monotonic() - self._start
        sys.stderr.write(f'\r{self._label} [{"#" * filled}{"." * (BAR_WIDTH - filled)}] '
                         f'{done}/{total}  {elapsed:.1f} s')
        sys.stderr.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            sys.stderr.write('\n')
            sys.stderr.flush()
