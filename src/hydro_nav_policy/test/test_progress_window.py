"""hydro_nav_policy.progress_window: the progress along the plan over the last window s."""

from __future__ import annotations

import pytest

from hydro_nav_policy.progress_window import ProgressWindow

S = 1_000_000_000  # ns


def test_progress_is_measured_from_the_newest_sample_a_window_old():
    w = ProgressWindow(1.0)
    assert w.update(0, 10.0) == (0.0, 0.0)  # one sample: nothing to compare
    assert w.update(S // 2, 9.5) == pytest.approx((0.5, 0.5))
    assert w.update(S, 9.0) == pytest.approx((1.0, 1.0))  # the window is full
    # at 1.5 s the sample of 0.5 s is the newest at least 1 s old
    assert w.update(3 * S // 2, 9.0) == pytest.approx((0.5, 1.0))
    assert w.update(2 * S, 9.2) == pytest.approx((-0.2, 1.0))  # it went back: negative


def test_time_going_back_or_a_reset_starts_a_new_stream():
    w = ProgressWindow(1.0)
    for k in range(5):
        w.update(k * S, 10.0 - k)
    assert w.update(S // 2, 20.0) == (0.0, 0.0)  # a new simulator: earlier stamps
    w.reset()
    assert w.update(10 * S, 3.0) == (0.0, 0.0)


def test_the_share_of_the_window_covered_grows_to_one():
    w = ProgressWindow(4.0)
    assert w.update(0, 5.0) == (0.0, 0.0)
    assert w.update(S, 4.0) == pytest.approx((1.0, 0.25))
    for k in range(2, 10):
        progress, covered = w.update(k * S, 4.0)
    assert (progress, covered) == (0.0, 1.0)  # stood still for the whole window


@pytest.mark.parametrize('window', [0.0, -1.0, 1e5])
def test_a_window_out_of_range_is_refused(window):
    with pytest.raises(ValueError, match=r'window: .* outside the allowed range \(0, 3600\]'):
        ProgressWindow(window)
