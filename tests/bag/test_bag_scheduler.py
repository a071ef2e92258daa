"""PlaybackClock: bag time -> monotonic deadlines, rate, pause and resume (a fake clock)."""

from __future__ import annotations

import threading

import pytest

from itasc_core.bag.scheduler import PlaybackClock


class FakeClock:
    def __init__(self) -> None:
        self.t = 1_000_000_000

    def __call__(self) -> int:
        return self.t


def test_deadlines_are_absolute_and_scaled_by_rate():
    now = FakeClock()
    c = PlaybackClock(rate=2.0, now_ns=now)
    c.anchor(5_000_000_000)
    assert c.deadline(5_000_000_000) == now.t
    assert c.deadline(7_000_000_000) == now.t + 1_000_000_000  # 2 s of bag at rate 2
    now.t += 250_000_000
    assert c.bag_now() == 5_500_000_000
    # a late wake-up does not shift later deadlines: no drift
    assert c.deadline(7_000_000_000) == 1_000_000_000 + 1_000_000_000


def test_pause_freezes_bag_time_and_resume_continues_from_there():
    now = FakeClock()
    c = PlaybackClock(rate=1.0, now_ns=now)
    c.anchor(0)
    now.t += 300_000_000
    assert c.pause() and not c.pause()
    assert c.paused and c.deadline(400_000_000) is None
    now.t += 5_000_000_000
    assert c.bag_now() == 300_000_000
    assert c.resume() and not c.resume()
    assert c.deadline(400_000_000) == now.t + 100_000_000


def test_wait_until_returns_when_due_and_stops_on_request():
    c = PlaybackClock(rate=1.0)
    c.anchor(0)
    stop = threading.Event()
    assert c.wait_until(-1, stop)  # already due
    assert c.wait_until(20_000_000, stop)  # 20 ms ahead
    assert c.bag_now() >= 20_000_000
    c.pause()
    threading.Timer(0.05, lambda: (stop.set(), c.wake())).start()
    assert not c.wait_until(c.bag_now() + 1, stop)  # paused: only the stop ends the wait


def test_bad_rate_is_refused():
    with pytest.raises(ValueError):
        PlaybackClock(rate=0.0)
