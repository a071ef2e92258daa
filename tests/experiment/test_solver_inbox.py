"""A flood of person estimates stamped ahead of the joint states reaches a real solver process over DDS
(``step_on_joint_states``): the solver's queue of inputs stays bounded, the drops are counted on
``/diagnostics`` and logged throttled, and the estimate due now is still taken.

Stepping on joint states, the solver holds its inputs' messages until a joint state stamped after them
comes; a publisher on another clock (here 1000 s ahead) would otherwise make that queue grow without end
(``benchmarks/load.py`` shows the memory and the latency).
"""

from __future__ import annotations

import threading
import time

import pytest
from conftest import CONFIG, VENV_BIN, wait_for
from test_solver_faults import CellPlayer

from itasc_core.nodes.solver_node import INBOX_DEPTH

pytestmark = [pytest.mark.ros, pytest.mark.slow]
FLOOD = 2 * INBOX_DEPTH  # person estimates stamped ahead
AHEAD = 1000.0  # s


def _person(player: CellPlayer, ahead: float):
    msg = player.types["person"]()
    msg.header.stamp = player.stamp(ahead)
    msg.header.frame_id = "world"
    msg.child_frame_id = "person_1"
    msg.pose.pose.position.x, msg.pose.pose.position.y = 1.0, -1.5
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance[0] = msg.pose.covariance[7] = 0.01
    return msg


def test_a_flood_stamped_ahead_is_bounded_counted_and_the_estimate_due_now_taken(launch) -> None:
    solver = launch([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                     "-p", "step_on_joint_states:=true"], name="solver")
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    player = CellPlayer()
    stop = threading.Event()

    def stream() -> None:  # the cell's joint states, one step each
        while not stop.is_set():
            player.send("js", player.joint_state())
            time.sleep(0.01)

    thread = threading.Thread(target=stream, daemon=True)
    thread.start()
    try:
        wait_for(lambda: len(player.commands) > 10, timeout=30, what="the solver's first commands", needs=(solver,))
        flood = _person(player, AHEAD)
        for i in range(FLOOD):
            player.send("person", flood)
            if i % 5 == 4:
                time.sleep(0.01)  # the solver's reader keeps 10: let it take them
        player.send("person", _person(player, 0.0))  # due now: the next joint state's step takes it
        n = len(player.commands)
        # the next /diagnostics after person_predict (1 s) without another estimate
        time.sleep(2.5)
        counts = dict(player.diagnostics)
        dropped = int(counts.get("warnings.person_dropped", 0))
        # every flood message past the queue's depth is dropped (a tenth may be lost before the queue, in DDS)
        assert 0.9 * (FLOOD - INBOX_DEPTH) <= dropped <= FLOOD - INBOX_DEPTH + 1, counts
        assert 1 <= solver.log().count("already wait for their step") < 10  # logged at most once a second
        # the estimate stamped now was taken, and none of the flood's: the tracker counts as silent since it
        assert "people tracker silent" in counts.get("faults", ""), counts
        assert len(player.commands) > n and solver.alive()  # it kept stepping
    finally:
        stop.set()
        thread.join(timeout=2)
        player.close()
