"""Progress of long builds for build(progress=True): a tqdm bar per stage, on stderr."""
from __future__ import annotations

import sys
from typing import Any, Callable

from ._core import HitscanError
from ._optional import require


def build_progress(where: str, progress: Any) -> Callable[[str, float], None] | None:
    """What build(progress=...) hands the core: None, the caller's callable, or a bar."""
    if progress is None or progress is False:
        return None
    if progress is True:
        return BuildBar()
    if callable(progress):
        return progress
    raise HitscanError(f"{where}: progress = {progress!r}; expected True, False, None or a "
                       "callable(stage, done)")


class BuildBar:
    """One tqdm bar per stage of a build ("bvh2.binned", "bvh2.optimized", ...), in percent,
    or counting seconds where a stage cannot tell its share (done = -1)."""

    SHARE = "{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]"
    ELAPSED = "{desc}: {elapsed}"

    def __init__(self, prefix: str = "build ", file=None):
        self._tqdm = require("tqdm", "build(progress=True)").tqdm
        self._prefix = prefix
        self._file = sys.stderr if file is None else file
        self._stage = None
        self._bar = None

    def __call__(self, stage: str, done: float) -> None:
        if stage != self._stage:
            self.close()
            self._stage = stage
            self._bar = self._tqdm(total=100 if done >= 0 else None, desc=self._prefix + stage,
                                   file=self._file, leave=False,
                                   bar_format=self.SHARE if done >= 0 else self.ELAPSED)
        if done >= 0 and self._bar.total is not None:
            self._bar.n = round(100 * done, 1)
        self._bar.refresh()
        if done == 1:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar = None
        self._stage = None
