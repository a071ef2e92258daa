"""The solver node's parameters while it runs: what it reads every step changes it, what it reads once at
start-up is refused (ROS's read_only) instead of being accepted and doing nothing."""

from __future__ import annotations

from collections.abc import Iterator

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
                        ("joint_names", ["a"] * 12)):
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
