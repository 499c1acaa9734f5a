"""How far the robot came along its plan lately, from a stream of (stamp, remaining distance).

The local planner's patience reads it (a robot that came less than ``patience_progress`` m
closer in ``patience`` s is stuck: ``local_planner``), and so does the observation's
``progress`` part (``observation`` module docstring): the planner decides on this memory, so a
policy cloned from it must see it too, or it cannot tell waiting from having waited long
enough (the cloned policy stood still behind the EOA obstacle until the time limit).
"""

from __future__ import annotations

from collections import deque


class ProgressWindow:
    """The samples of the last ``window`` s of a stream of remaining distances along a plan."""

    def __init__(self, window: float) -> None:
        if not 0.0 < window <= 3600.0:
            raise ValueError(f'window: {window!r} s is outside the allowed range (0, 3600]')
        self.window = float(window)
        self._samples: deque[tuple[float, float]] = deque()  # (stamp s, remaining m)

    def reset(self) -> None:
        """Forget the stream (a new episode or a gap in the stream)."""
        self._samples.clear()

    def update(self, stamp_ns: int, remaining: float) -> tuple[float, float]:
        """Add a sample; (progress, covered): how much the remaining distance fell since the
        oldest sample kept (m; negative when it grew) and the share of ``window`` since that
        sample, 1 once the stream is ``window`` s long (the oldest kept is then the newest at
        least ``window`` s old). A stamp before the previous one starts a new stream."""
        t, samples = stamp_ns * 1e-9, self._samples
        if samples and t < samples[-1][0]:
            samples.clear()
        samples.append((t, float(remaining)))
        while len(samples) > 1 and samples[1][0] <= t - self.window:
            samples.popleft()
        old_t, old_remaining = samples[0]
        span = t - old_t
        covered = 1.0 if span >= self.window - 1e-9 else span / self.window
        return old_remaining - float(remaining), covered
