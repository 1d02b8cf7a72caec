"""Stage timing with an optional progress callback (shared by the pipeline stages)."""

from __future__ import annotations

import time
from collections.abc import Callable


class StageTimer:
    """Records the seconds spent per stage and reports each to ``progress(stage, seconds)``.

    Attributes
    ----------
    timings : dict
        Stage name -> seconds, in the order the stages ended.
    """

    def __init__(self, progress: Callable[[str, float], None] | None = None) -> None:
        self.progress = progress
        self.timings: dict = {}
        self._t0 = time.perf_counter()

    def tick(self, stage: str) -> None:
        """End ``stage`` now; the next stage starts immediately."""
        t = time.perf_counter()
        self.timings[stage] = t - self._t0
        if self.progress:
            self.progress(stage, t - self._t0)
        self._t0 = t
