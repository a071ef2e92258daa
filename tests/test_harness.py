"""The test harness's own promises (tests/conftest.py) that the node-graph tests rely on."""

from __future__ import annotations

import sys
import time
from pathlib import Path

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


def _hold(folder: str, exclusive: bool, after: float, hold: float, spans) -> None:
    from conftest import _MachineShare
    time.sleep(after)
    share = _MachineShare(folder)
    share.enter(exclusive)
    t0 = time.monotonic()
    time.sleep(hold)
    spans.put((exclusive, after, t0, time.monotonic()))
    share.leave()


def test_the_machine_share_is_a_readers_writer_lock_with_the_writer_first(tmp_path: Path) -> None:
    """A shared holder A; an exclusive B asks while A holds it and gets it once A leaves; a shared C asks
    while B waits and gets it only after B: no holder beside an exclusive one, and no exclusive one starved."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    spans = ctx.Queue()
    procs = [ctx.Process(target=_hold, args=(str(tmp_path), exclusive, after, 1.5, spans))
             for exclusive, after in [(False, 0.0), (True, 0.5), (False, 1.0)]]
    for p in procs:
        p.start()
    got = sorted((spans.get(timeout=30) for _ in procs), key=lambda s: s[2])
    for p in procs:
        p.join(timeout=30)
    assert [(exclusive, after) for exclusive, after, _, _ in got] == [(False, 0.0), (True, 0.5), (False, 1.0)], got
    (_, _, a0, a1), (_, _, b0, b1), (_, _, c0, c1) = got
    assert a1 <= b0 and b1 <= c0, got


def test_an_exclusive_file_runs_with_the_machine_to_itself_under_xdist(pytester: pytest.Pytester) -> None:
    """Two xdist workers, a file each at a time: no test of another file runs between an ``exclusive``
    file's first test starting and its last test ending (its module fixture's processes included), while
    the files that are not exclusive run side by side."""
    pytester.makeconftest((Path(__file__).parent / "conftest.py").read_text())
    log = pytester.path / "spans.txt"
    body = ("import time, pytest\n{mark}\n"
            "@pytest.mark.parametrize('k', range({n}))\n"
            "def test_span(k):\n"
            "    t0 = time.monotonic(); time.sleep({dt})\n"
            "    with open({log!r}, 'a') as f: f.write(f'{name} {{t0}} {{time.monotonic()}}\\n')\n")
    files = [(f"shared{k}", 3, 0.3, "") for k in range(6)]
    files.insert(3, ("alone", 3, 0.3, "pytestmark = pytest.mark.exclusive"))
    for k, (name, n, dt, mark) in enumerate(files):
        pytester.makepyfile(**{f"test_{k}_{name}": body.format(mark=mark, n=n, dt=dt, log=str(log), name=name)})
    result = pytester.runpytest_subprocess("-n", "2", "--dist", "loadfile", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=21)
    spans = [(name, float(a), float(b)) for name, a, b in (line.split() for line in log.read_text().splitlines())]
    alone = [s for s in spans if s[0] == "alone"]
    start, end = min(a for _, a, _ in alone), max(b for _, _, b in alone)
    others = [s for s in spans if s[0] != "alone"]
    assert not [s for s in others if s[1] < end and s[2] > start], spans
    overlap = [(x, y) for x in others for y in others if x[0] != y[0] and x[1] < y[2] and y[1] < x[2]]
    assert overlap, f"the files that are not exclusive never ran side by side: {spans}"
