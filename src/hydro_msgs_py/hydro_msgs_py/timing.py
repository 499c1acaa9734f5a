"""Timing helpers of the benchmarks (``scripts/bench_*.py``): rates, latency summaries and the
own time of nested calls.

Each takes its ``clock`` (default ``time.perf_counter``), so what it computes from the
clock's readings can be checked with a clock that a test advances.
"""

from __future__ import annotations

import collections
import functools
import statistics
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

Clock = Callable[[], float]


def median_rate(fn: Callable[[Any], object], items: Sequence[Any], rounds: int,
                clock: Clock = time.perf_counter) -> float:
    """Median calls per second of ``fn(item)`` over ``rounds`` passes through ``items``."""
    if rounds < 1 or not items:
        raise ValueError(f'rounds: must be >= 1 with items to call, got {rounds} rounds and '
                         f'{len(items)} items')
    times = []
    for _ in range(rounds):
        start = clock()
        for item in items:
            fn(item)
        times.append(clock() - start)
    return len(items) / statistics.median(times)


def rate_within(step: Callable[[], object], budget_s: float, max_steps: int,
                clock: Clock = time.perf_counter) -> float:
    """Calls per second of ``step()``, called until ``budget_s`` seconds have passed (at least
    twice) or ``max_steps`` calls."""
    if max_steps < 2:
        raise ValueError(f'max_steps: must be >= 2, got {max_steps}')
    n, start = 0, clock()
    while n < max_steps and (n < 2 or clock() - start < budget_s):
        step()
        n += 1
    return n / (clock() - start)


def summary_ms(seconds: Sequence[float]) -> dict[str, float]:
    """Median, p99, mean and max in milliseconds of durations given in seconds, and their
    number (``samples``)."""
    if not len(seconds):
        raise ValueError('seconds: no durations to summarise')
    arr = np.asarray(seconds, float) * 1e3
    return {'median_ms': float(np.median(arr)), 'p99_ms': float(np.percentile(arr, 99)),
            'mean_ms': float(arr.mean()), 'max_ms': float(arr.max()), 'samples': len(arr)}


@contextmanager
def timed_parts(parts: Iterable[tuple[object, str, str]],
                clock: Clock = time.perf_counter) -> Iterator[collections.Counter]:
    """Wrap each ``(owner, attribute, label)`` callable for the block; yields the own time (s)
    of each label, the time of the wrapped calls made inside it taken out, so the labels'
    times sum to the outermost calls' time. A call that raises still counts; the originals
    are put back on leaving."""
    parts = tuple(parts)
    own: collections.Counter = collections.Counter()
    stack: list[float] = []  # children's time of each open call

    def wrap(fn: Callable, label: str) -> Callable:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            stack.append(0.0)
            start = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = clock() - start
                own[label] += spent - stack.pop()
                if stack:
                    stack[-1] += spent
        return timed

    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
    for (owner, name, fn), (_, _, label) in zip(saved, parts, strict=True):
        setattr(owner, name, wrap(fn, label))
    try:
        yield own
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)


def amortization_bound(parts_ms: dict[str, float], fixed: Iterable[str], factor: float
                       ) -> dict[str, float]:
    """Amdahl's bound on doing the parts not in ``fixed`` once every ``factor`` times: with
    s the ``fixed`` share of the total, the speed-up is 1 / (s + (1 - s) / factor) at most,
    and 1 / s for any factor (e.g. a control period of ``factor`` simulator steps, the
    simulator's parts fixed per simulated second)."""
    total = sum(parts_ms.values())
    if not total > 0.0 or not factor >= 1.0:
        raise ValueError(f'amortization_bound: needs parts that take time and factor >= 1, '
                         f'got a total of {total} ms and factor {factor}')
    share = sum(parts_ms.get(k, 0.0) for k in fixed) / total
    return {'fixed_share': round(share, 3),
            'at_factor': round(1.0 / (share + (1.0 - share) / factor), 2),
            'any_factor': round(1.0 / share, 2) if share > 0.0 else float('inf')}
