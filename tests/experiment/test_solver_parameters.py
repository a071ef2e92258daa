"""The solver node's parameters while it runs: what it reads every step changes it, what it reads once at
start-up is refused (ROS's read_only) instead of being accepted and doing nothing."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest


@pytest.fixture
def context() -> Iterator[object]:
    """An rclpy context of the test's own, shut down afterwards."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def solver(context) -> Iterator[object]:
    """A solver node (the default task) in :func:`context`."""
    from itasc_core.nodes.solver_node import SolverNode

    node = SolverNode(context=context)
    yield node
    node.destroy_node()


@pytest.mark.ros
def test_start_up_parameters_are_refused_while_running_and_task_values_taken(solver) -> None:
    from rclpy.parameter import Parameter

    node = solver
    for name, value in (("rate", 100.0), ("acceleration_share", 0.5), ("lower_level_reach", 0.3),
                        ("solve_from", "present"), ("joint_names", ["a"] * 12)):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, name
        assert node.get_parameter(name).value != value
    ok = node.set_parameters([Parameter("weights.y8", value=0.5), Parameter("retreat_speed", value=0.01)])
    assert all(r.successful for r in ok)
    assert node.weights["y8"] == 0.5 and node.runtime.params["retreat_speed"] == 0.01
    bad = node.set_parameters([Parameter("weights.y8", value=-1.0)])[0]
    assert not bad.successful and "y8" in bad.reason


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file(solver) -> None:
    """config/solver.yaml lists every parameter the node declares for its default task (besides the
    per-constraint weights.*, gains.*, desired.* and ROS's own), and nothing it does not declare; --help
    lists each with its default."""
    import yaml
    from conftest import CONFIG

    from itasc_core.nodes.solver_node import help_text

    ros_own = {"use_sim_time", "start_type_description_service"}
    declared = {n for n in solver._parameters if n not in ros_own
                and not n.startswith(("weights.", "gains.", "desired.", "qos_overrides."))}
    listed = set(yaml.safe_load((CONFIG / "solver.yaml").read_text())["solver"]["ros__parameters"])
    assert declared - listed == set(), "declared but not in config/solver.yaml"
    assert listed - declared == set(), "in config/solver.yaml but not declared"
    shown = {line.split(" = ")[0].strip() for line in help_text().splitlines() if " = " in line}
    assert declared - shown == set(), "declared but not in --help"


@pytest.mark.ros
def test_every_listed_task_runs_in_the_node(context) -> None:
    """Each task ``itasc-task-info --list`` shows is one the node builds, with its inputs subscribed and its
    publications and services offered; the node names an unknown one and exits."""
    from rclpy.parameter import Parameter

    from itasc_core import tasks
    from itasc_core.nodes.solver_node import SolverNode

    names = sorted(tasks.registered())
    assert {"contour_following", "camera_pointing", "laser_standoff"} <= set(names)
    for name in names:
        node = SolverNode(context=context, parameter_overrides=[Parameter("task", value=name)])
        try:
            rt = node.runtime
            assert rt.name == name and node.ctl is rt.controller
            subscribed = {s.topic_name for s in node.subscriptions}
            assert {i.topic for i in rt.inputs} | {"/joint_states"} <= subscribed, name
            assert {p.topic for p in rt.publications} <= {p.topic_name for p in node.publishers}, name
            assert node.n == rt.task.scene.n
        finally:
            node.destroy_node()
    with pytest.raises(SystemExit, match="unknown task 'no_such_task'.*contour_following"):
        SolverNode(context=context, parameter_overrides=[Parameter("task", value="no_such_task")])


@pytest.mark.ros
def test_a_cell_restart_rebuilds_the_task_and_keeps_what_was_set_while_running(context, tmp_path) -> None:
    """The joint states and the node's clock go back (the sim started again): the task is built anew, as at
    start (a new runtime, the start phase, a fresh watchdog, nothing queued), on the parameters as they were
    set while running; the commands are zero from the moment the clock went back to the new cell's first
    joint state. A single stale joint state resets nothing."""
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from sensor_msgs.msg import JointState

    from itasc_core.description import cell
    from itasc_core.nodes.shell import to_stamp
    from itasc_core.nodes.solver_node import SolverNode

    node = SolverNode(context=context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("ft_bias_file", value=str(tmp_path / "bias.yaml")),
        Parameter("desired.y5", value=0.01)])
    try:
        clock = node.get_clock()
        sent: list[np.ndarray] = []
        node._publish_commands = lambda qdot: sent.append(np.array(qdot))

        def at(t: float) -> None:
            clock.set_ros_time_override(Time(nanoseconds=int(t * 1e9), clock_type=clock.clock_type))

        def joint_state(t: float) -> None:
            msg = JointState(name=node.joint_names, position=[float(v) for v in cell.nominal_posture()])
            msg.header.stamp = to_stamp(t)
            node._on_joint_states(msg)

        set_ = node.set_parameters([Parameter("weights.y8", value=0.5), Parameter("gains.y4", value=3.0),
                                    Parameter("desired.y4", value=0.02), Parameter("retreat_speed", value=0.01)])
        assert all(r.successful for r in set_)
        assert node.task.constraint("y5").desired == 0.01  # as given at start
        subscriptions, publishers = list(node.subscriptions), list(node.publishers)
        at(6.6)
        joint_state(6.6)
        node._step(6.6)
        old = node.runtime
        node.ctl.set_phase("contour")
        old.contact = True

        at(6.604)
        joint_state(2.0)  # one stale message: refused, nothing reset
        assert node.runtime is old and node.throttle.counts.get("js_stamp_old") == 1
        at(0.004)  # the new cell's /clock, before its first joint state
        node._step(0.004)
        assert not np.any(sent[-1]) and "clock 6.596 s behind the last joint state" in node.faults[0]
        node._inbox.append((6.65, 0, "range", None))  # an input queued before the reset: not the new cell's
        joint_state(0.004)

        rt = node.runtime
        assert rt is not old and node.ctl is rt.controller and node.task is rt.task
        assert node.ctl.phase == "approach" and not rt.contact and node._inbox == []
        assert node.q_stamp == 0.004 and node.watchdog.last == 0.004 and node.last_result is None
        assert node.throttle.counts["cell_restart"] == 1
        assert node.weights["y8"] == 0.5 and rt.params["retreat_speed"] == 0.01
        assert node.task.constraint("y4").gain == 3.0 and node.task.constraint("y4").desired == 0.02
        assert node.task.constraint("y5").desired == 0.01
        assert list(node.subscriptions) == subscriptions and list(node.publishers) == publishers
        node._step(0.008)
        assert node.last_result is not None and not any("joint state" in f for f in node.faults), node.faults
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_a_runtimes_plain_values_become_their_messages() -> None:
    import math

    from itasc_core.nodes.solver_node import publication_message
    from itasc_core.runtime import StampedPath, StampedPoint

    assert publication_message(True).data is True
    point = publication_message(StampedPoint(1.5, (1.0, 2.0, 3.0), "workpiece"))
    assert (point.point.x, point.point.z, point.header.frame_id, point.header.stamp.nanosec) == \
        (1.0, 3.0, "workpiece", 500_000_000)
    path = publication_message(StampedPath(2.0, "workpiece", ((0.1, 0.2, math.pi / 2),)))
    pose = path.poses[0].pose
    assert (pose.position.y, path.header.frame_id) == (0.2, "workpiece")
    assert math.isclose(2 * math.atan2(pose.orientation.z, pose.orientation.w), math.pi / 2)
    other = object()
    assert publication_message(other) is other


@pytest.mark.ros
def test_a_growing_paths_unchanged_poses_are_reused_with_their_stamps() -> None:
    """``PathMessages``: the next message of a topic's path keeps the poses whose point is as it was (the
    same objects, stamped when they last changed), updates the changed ones and adds the new ones; the
    message is the one built afresh but for those stamps. Another topic, or another frame, starts anew."""
    from itasc_core.nodes.solver_node import PathMessages, publication_message
    from itasc_core.runtime import StampedPath

    def rows(msg):
        return [(p.header.frame_id, p.pose.position.x, p.pose.position.y, p.pose.orientation.z, p.pose.orientation.w)
                for p in msg.poses]

    cache = PathMessages()
    first = cache.message("/a", StampedPath(1.0, "workpiece", ((0.0, 0.0, 0.0), (0.1, 0.0, 0.2), (0.2, 0.0, 0.4))))
    kept = list(first.poses)
    value = StampedPath(2.0, "workpiece", ((0.0, 0.0, 0.0), (0.1, 0.01, 0.2), (0.2, 0.0, 0.4), (0.3, 0.0, 0.6)))
    second = cache.message("/a", value)
    assert rows(second) == rows(publication_message(value))
    assert second.poses[0] is kept[0] and second.poses[2] is kept[2] and second.header.stamp.sec == 2
    assert [p.header.stamp.sec for p in second.poses] == [1, 2, 1, 2]
    assert len(cache.message("/a", StampedPath(3.0, "workpiece", value.poses[:2])).poses) == 2
    other = cache.message("/b", StampedPath(4.0, "workpiece", value.poses))
    assert all(p.header.stamp.sec == 4 for p in other.poses)
    moved = cache.message("/a", StampedPath(5.0, "world", value.poses))
    assert {p.header.frame_id for p in moved.poses} == {"world"} and all(p.header.stamp.sec == 5 for p in moved.poses)
