"""The vision node's parameters: config/vision.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import subprocess

import pytest


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/vision.yaml lists every parameter the node declares (besides ROS's own), and nothing else."""
    import yaml
    from conftest import CONFIG, declared_parameters

    from itasc_contour_vision import node as vision_node

    declared = declared_parameters(vision_node._make_node)
    listed = set(yaml.safe_load((CONFIG / "vision.yaml").read_text())["contour_estimator"]["ros__parameters"])
    assert declared - listed == set(), "declared but not in config/vision.yaml"
    assert listed - declared == set(), "in config/vision.yaml but not declared"
    assert declared == set(vision_node.PARAMETERS), "declared but not in PARAMETERS (--help)"


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    from conftest import VENV_BIN, help_line_of

    from itasc_contour_vision.node import PARAMETERS

    out = subprocess.run([str(VENV_BIN / "itasc-contour-estimator"), "--help"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    for name, (default, unit, _) in PARAMETERS.items():
        line = help_line_of(out, name)
        assert line is not None, name
        assert f"[{unit}]" in line and str(default) in line, line
