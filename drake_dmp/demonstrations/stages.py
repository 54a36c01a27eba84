"""Wall time per stage of the preprocessing, for ``drake-dmp bench learning``.

Inside ``with stage_times() as seconds:``, :meth:`~drake_dmp.demonstrations.recordings.
DemonstrationSet.preprocess` adds the wall time of its stages to ``seconds`` (a dict over
:data:`STAGES`, in seconds); outside, :func:`add` does nothing. The state is a
``ContextVar``, so concurrent threads or tasks do not mix their times.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

#: The stages: smoothing and segmenting each fixed-point round, the GCV window choice,
#: the boundary refinement (clean) or rest trimming (noisy) after the iteration, and the
#: Hermite/spline resampling of the segments.
STAGES = ("smooth_segment", "window_choice", "boundaries", "resample")

_SECONDS: ContextVar[dict[str, float] | None] = ContextVar("stage_seconds", default=None)


@contextmanager
def stage_times() -> Iterator[dict[str, float]]:
    """Collect the preprocessing's stage times (seconds per stage of :data:`STAGES`)."""
    seconds = dict.fromkeys(STAGES, 0.0)
    token = _SECONDS.set(seconds)
    try:
        yield seconds
    finally:
        _SECONDS.reset(token)


def add(stage: str, seconds: float) -> None:
    """Add ``seconds`` to ``stage`` when inside :func:`stage_times`."""
    current = _SECONDS.get()
    if current is not None:
        current[stage] += seconds
