"""bench_env.py's part timer: own times (children out) that sum to the outer call's time."""

from __future__ import annotations

import sys
import time

import pytest

from conftest import REPO

sys.path.insert(0, str(REPO / 'scripts'))
from bench_env import timed_parts


class Toy:
    def outer(self, fail: bool = False) -> int:
        time.sleep(0.002)
        return self.inner(fail) + 1

    def inner(self, fail: bool) -> int:
        time.sleep(0.02)
        if fail:
            raise ValueError('inner failed')
        return 1


PARTS = ((Toy, 'outer', 'outer'), (Toy, 'inner', 'inner'))


def test_own_times_sum_to_the_outer_call_and_wrappers_are_removed():
    originals = Toy.outer, Toy.inner
    with timed_parts(PARTS) as own:
        start = time.perf_counter()
        assert Toy().outer() == 2
        total = time.perf_counter() - start
    assert (Toy.outer, Toy.inner) == originals
    assert own['inner'] >= 0.02 and own['outer'] >= 0.002
    assert own['outer'] < 0.02  # inner's time is not in outer's
    assert own['outer'] + own['inner'] == pytest.approx(total, abs=1e-3)


def test_a_raising_part_still_counts_and_the_stack_stays_balanced():
    with timed_parts(PARTS) as own:
        with pytest.raises(ValueError, match='inner failed'):
            Toy().outer(fail=True)
        Toy().inner(False)
    assert own['inner'] >= 0.04
    assert 0.002 <= own['outer'] < 0.02  # neither inner call is in outer's own time
