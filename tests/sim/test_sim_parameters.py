"""The sim bridge's parameters: config/sim.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import subprocess

import pytest


def test_every_default_has_a_unit_and_a_meaning() -> None:
    from itasc_sim_bridge.config import DEFAULTS, DOCS

    assert set(DOCS) == set(DEFAULTS)


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/sim.yaml lists every parameter the node declares for the default cell, and nothing else."""
    import yaml
    from conftest import CONFIG, declared_parameters

    from itasc_sim_bridge.config import DEFAULTS, flatten
    from itasc_sim_bridge.node import SimBridge

    declared = declared_parameters(SimBridge)
    listed = set(flatten(yaml.safe_load((CONFIG / "sim.yaml").read_text())["sim_bridge"]["ros__parameters"]))
    assert declared - listed == set(), "declared but not in config/sim.yaml"
    assert listed - declared == set(), "in config/sim.yaml but not declared"
    assert declared == set(DEFAULTS), "declared but not in DEFAULTS (--help)"


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    from conftest import VENV_BIN, help_line_of

    from itasc_sim_bridge.config import parameter_table

    out = subprocess.run([str(VENV_BIN / "itasc-sim-bridge"), "--help"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    for name, (default, unit, _) in parameter_table().items():
        line = help_line_of(out, name)
        assert line is not None, name
        assert f"[{unit}]" in line and str(default) in line, line
    assert help_line_of(out, "rates.<camera>") is not None  # the further cameras of another cell
