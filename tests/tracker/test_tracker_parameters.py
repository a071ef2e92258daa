"""The tracker node's parameters: config/tracker.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import pytest
from conftest import assert_config_lists_declared, assert_help_lists, parameters_changeable

from itasc_people_tracker import node as tracker_node


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/tracker.yaml lists every parameter the node declares (besides ROS's own), and nothing else."""
    assert_config_lists_declared(tracker_node._make_node, "tracker.yaml", "people_tracker", tracker_node.PARAMETERS)


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    assert "/people/closest" in assert_help_lists("itasc-people-tracker", tracker_node.PARAMETERS)


@pytest.mark.ros
def test_only_the_parameters_it_acts_on_change_while_running() -> None:
    """A change of one of :data:`RUNTIME` is taken; one of a parameter read at start-up is refused."""
    changeable = parameters_changeable(tracker_node._make_node)
    assert {n for n, ok in changeable.items() if ok} == set(tracker_node.RUNTIME)
    assert set(changeable) == set(tracker_node.PARAMETERS)
