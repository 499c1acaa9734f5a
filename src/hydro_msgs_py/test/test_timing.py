"""hydro_msgs_py.timing on a clock the test advances: rates, summaries and own times that sum
to the outer call's time (no wall-clock reading, so load on the machine cannot move them)."""

from __future__ import annotations

import pytest

from hydro_msgs_py.timing import (
    amortization_bound,
    median_rate,
    rate_within,
    summary_ms,
    timed_parts,
)


class Clock:
    """A clock that moves only when told to."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


class Toy:
    clock = Clock()

    def outer(self, fail: bool = False) -> int:
        self.clock.advance(2.0)
        return self.inner(fail) + 1

    def inner(self, fail: bool) -> int:
        self.clock.advance(20.0)
        if fail:
            raise ValueError('inner failed')
        return 1


PARTS = ((Toy, 'outer', 'outer'), (Toy, 'inner', 'inner'))


def test_own_times_sum_to_the_outer_call_and_wrappers_are_removed():
    originals = Toy.outer, Toy.inner
    start = Toy.clock()
    with timed_parts(PARTS, Toy.clock) as own:
        assert Toy().outer() == 2
    assert (Toy.outer, Toy.inner) == originals
    assert own == {'outer': 2.0, 'inner': 20.0}  # inner's time is not in outer's
    assert sum(own.values()) == Toy.clock() - start


def test_a_raising_part_still_counts_and_the_stack_stays_balanced():
    with timed_parts(PARTS, Toy.clock) as own:
        with pytest.raises(ValueError, match='inner failed'):
            Toy().outer(fail=True)
        Toy().inner(False)
    assert own == {'outer': 2.0, 'inner': 40.0}  # neither inner call is in outer's own time


def test_parts_with_one_label_add_up():
    parts = ((Toy, 'outer', 'toy'), (Toy, 'inner', 'toy'))
    with timed_parts(parts, Toy.clock) as own:
        Toy().outer()
    assert own == {'toy': 22.0}


def test_median_rate_is_calls_per_second_of_the_median_round():
    clock = Clock()
    costs = iter([1.0, 1.0, 4.0, 4.0, 2.0, 2.0])  # seconds of each call: rounds of 2, 8, 4 s

    def fn(item: int) -> None:
        clock.advance(next(costs))

    assert median_rate(fn, [1, 2], 3, clock) == 0.5  # two calls in the median round's 4 s
    with pytest.raises(ValueError, match='rounds: must be >= 1'):
        median_rate(fn, [1, 2], 0, clock)


def test_rate_within_stops_at_the_budget_or_the_step_limit():
    clock = Clock()

    def step() -> None:
        clock.advance(0.5)

    assert rate_within(step, 2.0, 100, clock) == 2.0  # 4 steps in 2 s
    assert rate_within(step, 100.0, 3, clock) == 2.0  # 3 steps in 1.5 s
    assert rate_within(step, 0.0, 100, clock) == 2.0  # at least two steps
    with pytest.raises(ValueError, match='max_steps: must be >= 2, got 1'):
        rate_within(step, 1.0, 1, clock)


def test_summary_ms_of_durations_in_seconds():
    stats = summary_ms([0.001, 0.002, 0.003, 0.010])
    assert stats == pytest.approx({'median_ms': 2.5, 'p99_ms': 9.79, 'mean_ms': 4.0,
                                   'max_ms': 10.0, 'samples': 4})
    with pytest.raises(ValueError, match='no durations'):
        summary_ms([])


def test_the_amortization_bound_is_amdahls():
    parts = {'physics': 3.0, 'sensors': 1.0}  # a quarter amortizable
    bound = amortization_bound(parts, ['physics'], 3.0)
    assert bound['fixed_share'] == 0.75
    assert bound['at_factor'] == pytest.approx(1.0 / (0.75 + 0.25 / 3.0), abs=0.005)
    assert bound['any_factor'] == pytest.approx(4.0 / 3.0, abs=0.005)
    assert amortization_bound({'a': 1.0}, [], 2.0)['at_factor'] == 2.0  # nothing fixed
    with pytest.raises(ValueError, match='factor >= 1'):
        amortization_bound(parts, ['physics'], 0.5)
