"""The test harness's own promises (tests/conftest.py) that the node-graph tests rely on."""

from __future__ import annotations

import sys
import time

import pytest
from conftest import wait_for


def test_waiting_on_a_process_that_exits_fails_at_once_with_its_log(launch) -> None:
    """``wait_for(..., needs=...)``: a lockstep sim whose solver died waits for a command that never
    comes; the wait fails as soon as a needed process has exited, with its log, not at the timeout."""
    dying = launch([sys.executable, "-c", "import sys; print('cannot go on'); sys.exit(3)"], name="dying")
    waiting = launch([sys.executable, "-c", "import time; time.sleep(60)"], name="waiting")
    start = time.monotonic()
    with pytest.raises(AssertionError, match=r"(?s)dying.*exited \(code 3\).*the impossible.*cannot go on"):
        wait_for(lambda: False, timeout=60, what="the impossible", needs=(waiting, dying))
    assert time.monotonic() - start < 10
    assert waiting.alive()
    # with the needed processes alive only the timeout ends the wait
    with pytest.raises(AssertionError, match="timed out after 0.3 s waiting for the impossible"):
        wait_for(lambda: False, timeout=0.3, what="the impossible", needs=(waiting,))
    wait_for(lambda: True, timeout=0.3, needs=(dying,))  # met at once: a dead process does not matter
