"""The fault monitor's windows: the command window's running statistics equal a scan of what
it holds, the least-squares rates of exact lines, and the acceleration span's oldest estimate."""

import math
import random

import pytest

from mamr_cosim.model.monitor_windows import CommandWindow, PoseWindow, RateHistory


def _scan(entries):
    """The statistics by a plain scan: (lo, hi, small, patterns, mean)."""
    F = [e[1] for e in entries]
    total = 0.0
    for f in F:
        total += f
    return min(F), max(F), min(abs(f) for f in F), {e[2] for e in entries}, total / len(F)


H = 2.0 ** -6      # a step whose multiples are exact: the window edges fall on samples


def test_the_command_window_holds_the_newest_command_before_the_span_and_every_later_one():
    w = CommandWindow(0.5)
    for k in range(100):
        w.push(k * H, 1.0, 0)
    held = w.get_state()
    # t = 99 H: the span reaches back to 67 H; the one before it is the proof of cover
    assert [e[0] / H for e in (held[0], held[1], held[-1])] == [66, 67, 99]
    assert w.covers(99 * H)


def test_a_short_history_does_not_cover_the_span():
    w = CommandWindow(0.5)
    for k in range(32):
        w.push(k * H, 1.0, 0)
    assert not w.covers(31 * H)
    w.push(32 * H, 1.0, 0)
    assert w.covers(32 * H)


def test_the_running_statistics_equal_a_scan_at_every_step():
    rng = random.Random(3)
    w = CommandWindow(0.48)
    for k in range(3000):
        # runs of one pattern and force levels with repeats, signs and exact zeros (ties)
        F = rng.choice([0.0, -0.0, 2.0, -2.0, rng.uniform(-15, 15), rng.uniform(-3, 3)])
        w.push(k * 0.01, F, rng.choice([0, 1, 2, 3]) if k % 40 < 5 else (k // 40) % 4)
        held = [tuple(e) for e in w.get_state()]
        lo, hi, small, patterns, mean = _scan(held)
        assert (w.lo, w.hi, w.small, set(w.patterns), w.mean()) == (lo, hi, small, patterns, mean)
        assert math.copysign(1.0, w.lo) == math.copysign(1.0, lo)   # the oldest of tied zeros
        assert w.pattern == (held[-1][2] if len(patterns) == 1 else None)


def test_the_pattern_is_the_held_one_only_while_it_held_throughout():
    w = CommandWindow(0.1)
    for k in range(20):
        w.push(k * 0.01, 3.0, 1)
    assert w.pattern == 1 and w.patterns == {1}
    w.push(0.2, 3.0, 2)
    assert w.pattern is None and w.patterns == {1, 2}
    for k in range(21, 31):
        w.push(k * 0.01, 3.0, 2)
    assert w.pattern is None          # the newest command at or before t - span is still pattern 1
    w.push(0.31, 3.0, 2)
    assert w.pattern == 2 and w.patterns == {2}


def test_the_recent_least_force_along_a_sign():
    w = CommandWindow(0.5)
    for k, F in enumerate([9.0, 4.0, 6.0, 7.0, 5.0, -8.0]):
        w.push(k * 0.1, F, 1)
    assert w.recent_least(0.5, 1.0, 0.2) == -8.0          # F over 0.3..0.5: 7, 5, -8
    assert w.recent_least(0.5, 1.0, 0.45) == -8.0
    assert w.recent_least(0.5, -1.0, 0.3) == -7.0         # -F over 0.2..0.5: -6, -7, -5, 8
    assert w.recent_least(0.5, -1.0, 0.0) == 8.0          # the newest alone


def test_the_state_restores_the_statistics():
    w = CommandWindow(0.2)
    for k, F in enumerate([3.0, -1.0, 7.0, 2.0, 5.0]):
        w.push(k * 0.05, F, k % 2)
    copy = CommandWindow(0.2)
    copy.set_state(w.get_state())
    stats = [(c.lo, c.hi, c.small, c.patterns, c.pattern, c.mean()) for c in (copy, w)]
    assert stats[0] == stats[1] == (-1.0, 7.0, 1.0, {0, 1}, None, 3.2)
    assert copy.get_state() == w.get_state()


@pytest.mark.parametrize("theta0,omega", [(0.3, 0.0), (3.1, 0.7), (-3.1, -0.7)])
def test_the_least_squares_rates_of_a_uniform_motion(theta0, omega):
    """0.25 m/s along the heading, turning at omega: the yaw rate comes back to 1e-9 (the
    heading unwrapped across +-pi), the speed to the chord's (a 0.2 s arc at 0.7 rad/s: 0.1 %)."""
    w = PoseWindow(0.2)
    x = y = 0.0
    h = 0.01
    for k in range(40):
        th = theta0 + omega * k * h
        w.add(k * h, x, y, math.atan2(math.sin(th), math.cos(th)))
        mid = th + 0.5 * omega * h
        x += 0.25 * h * math.cos(mid)
        y += 0.25 * h * math.sin(mid)
    u, om = w.rates()
    assert om == pytest.approx(omega, abs=1e-9)
    assert u == pytest.approx(0.25, rel=1e-12 if omega == 0.0 else 1e-3)


def test_the_rates_wait_for_a_full_window():
    w = PoseWindow(0.2)
    for k in range(20):
        w.add(k * 0.01, 0.01 * k, 0.0, 0.0)
        assert w.rates() is None
    w.add(0.2, 0.2, 0.0, 0.0)
    assert w.rates()[0] == pytest.approx(1.0, abs=1e-12)


def test_the_rate_history_keeps_the_estimate_one_span_back():
    r = RateHistory(0.25)
    ready = [r.push(k * H, 0.5 * k, -0.5 * k) for k in range(30)]
    assert ready.index(True) == 16
    assert r.oldest == (12 * H, 6.0, -6.0)          # the one before 29 H - 0.25 s = 13 H
