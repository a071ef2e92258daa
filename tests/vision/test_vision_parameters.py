"""The vision node's parameters: config/vision.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import pytest
from conftest import assert_config_lists_declared, assert_help_lists, parameters_changeable

from itasc_contour_vision import node as vision_node


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/vision.yaml lists every parameter the node declares (besides ROS's own), and nothing else."""
    assert_config_lists_declared(vision_node._make_node, "vision.yaml", "contour_estimator", vision_node.PARAMETERS)


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    assert_help_lists("itasc-contour-estimator", vision_node.PARAMETERS)


@pytest.mark.ros
def test_a_change_of_any_parameter_while_running_is_refused() -> None:
    """The node reads every parameter at start-up: ``ros2 param set`` is refused, not taken and ignored."""
    changeable = parameters_changeable(vision_node._make_node)
    assert changeable and not any(changeable.values()), [n for n, ok in changeable.items() if ok]
