"""``progress(stage, done, total)`` of :func:`orbit_builder.annotate.pipeline.annotate` drawn with a bar
factory (:func:`orbit_builder.progress.stage_bars`): one bar per stage, closed when the next starts."""

from __future__ import annotations


class StageProgress:
    def __init__(self, factory):
        self._factory, self._stage, self._bar = factory, None, None

    def __call__(self, stage: str, done: int, total) -> None:
        if stage != self._stage:
            self.close()
            self._stage = stage
            self._bar = self._factory(total=total, desc=stage, unit="step")
        if self._bar is not None and done is not None and done > self._bar.n:
            self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar = None
