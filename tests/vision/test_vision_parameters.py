"""The vision node's parameters: config/vision.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import subprocess

import pytest


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/vision.yaml lists every parameter the node declares (besides ROS's own), and nothing else."""
    import rclpy
    import rclpy.node
    import yaml
    from conftest import CONFIG

    from itasc_contour_vision import node as vision_node

    context = rclpy.Context()
    rclpy.init(context=context)
    init = rclpy.node.Node.__init__
    node = None
    try:
        rclpy.node.Node.__init__ = lambda self, name, **kw: init(self, name, context=context, **kw)
        node = vision_node._make_node()
        ros_own = {"use_sim_time", "start_type_description_service"}
        declared = {n for n in node._parameters if n not in ros_own and not n.startswith("qos_overrides.")}
        listed = set(yaml.safe_load((CONFIG / "vision.yaml").read_text())["contour_estimator"]["ros__parameters"])
        assert declared - listed == set(), "declared but not in config/vision.yaml"
        assert listed - declared == set(), "in config/vision.yaml but not declared"
        assert declared == set(vision_node.PARAMETERS), "declared but not in PARAMETERS (--help)"
    finally:
        rclpy.node.Node.__init__ = init
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    from conftest import VENV_BIN

    from itasc_contour_vision.node import PARAMETERS

    out = subprocess.run([str(VENV_BIN / "itasc-contour-estimator"), "--help"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    for name, (default, unit, _) in PARAMETERS.items():
        line = next((li for li in out.splitlines() if li.split()[:1] == [name]), None)
        assert line is not None, name
        assert f"[{unit}]" in line and str(default) in line, line
