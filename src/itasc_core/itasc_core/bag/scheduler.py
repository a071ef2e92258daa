"""Playback timing: bag time mapped onto monotonic-clock deadlines.

The player computes, for every message, the absolute monotonic time at which
it is due (``deadline = t0_mono + (t_bag - t0_bag) / rate``) and waits for
that instant, instead of sleeping the gap between messages: a late wake-up or
a slow publish never accumulates into drift, and pausing simply re-anchors
the mapping. Pure Python (no rclpy), so it is tested on its own.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class PlaybackClock:
    """Maps bag time (ns) to monotonic time (ns) at a rate factor, with pause/resume.

    ``anchor(bag_ns)`` makes ``bag_ns`` "now". While paused, :meth:`bag_now`
    stays where it stopped and :meth:`deadline` is None.
    """

    def __init__(self, rate: float = 1.0, now_ns: Callable[[], int] = time.monotonic_ns):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.rate = float(rate)
        self._now = now_ns
        self._lock = threading.Condition()
        self._mono0 = now_ns()
        self._bag0 = 0
        self._paused_at: int | None = None
        self._generation = 0  # bumps on every pause/resume/anchor: wakes waiters to recompute

    @property
    def condition(self) -> threading.Condition:
        return self._lock

    def anchor(self, bag_ns: int, mono_ns: int | None = None) -> None:
        with self._lock:
            self._mono0 = self._now() if mono_ns is None else mono_ns
            self._bag0 = int(bag_ns)
            if self._paused_at is not None:
                self._paused_at = int(bag_ns)
            self._generation += 1
            self._lock.notify_all()

    def bag_now(self) -> int:
        """The bag time that corresponds to this instant."""
        with self._lock:
            if self._paused_at is not None:
                return self._paused_at
            return self._bag0 + int((self._now() - self._mono0) * self.rate)

    def deadline(self, bag_ns: int) -> int | None:
        """Monotonic ns at which ``bag_ns`` is due; None while paused."""
        with self._lock:
            if self._paused_at is not None:
                return None
            return self._mono0 + int((bag_ns - self._bag0) / self.rate)

    @property
    def paused(self) -> bool:
        with self._lock:
            return self._paused_at is not None

    def pause(self) -> bool:
        """Stop the bag clock where it is; False if it was already paused."""
        with self._lock:
            if self._paused_at is not None:
                return False
            self._paused_at = self._bag0 + int((self._now() - self._mono0) * self.rate)
            self._generation += 1
            self._lock.notify_all()
            return True

    def resume(self) -> bool:
        """Continue from the paused bag time; False if it was not paused."""
        with self._lock:
            if self._paused_at is None:
                return False
            self._bag0 = self._paused_at
            self._mono0 = self._now()
            self._paused_at = None
            self._generation += 1
            self._lock.notify_all()
            return True

    def wait_until(self, bag_ns: int, stop: threading.Event, max_wait_s: float = 0.5) -> bool:
        """Block until ``bag_ns`` is due (True) or ``stop`` is set (False); honours pauses.

        Waits on the condition with the remaining time to the absolute
        deadline, re-evaluated on every wake-up (pause, resume, stop or
        timeout), so the message goes out at its deadline within the OS's
        wake-up latency.
        """
        with self._lock:
            while not stop.is_set():
                if self._paused_at is not None:
                    self._lock.wait(max_wait_s)
                    continue
                due = self._mono0 + int((bag_ns - self._bag0) / self.rate)
                remaining = due - self._now()
                if remaining <= 0:
                    return True
                self._lock.wait(min(remaining / 1e9, max_wait_s))
            return False

    def wake(self) -> None:
        with self._lock:
            self._lock.notify_all()
