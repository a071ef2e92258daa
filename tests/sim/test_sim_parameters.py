"""The sim bridge's parameters: config/sim.yaml and ``--help`` list every one it declares."""

from __future__ import annotations

import pytest
from conftest import assert_config_lists_declared, assert_help_lists, help_line_of, parameters_changeable

from itasc_sim_bridge.config import DEFAULTS, DOCS, parameter_table


def test_every_default_has_a_unit_and_a_meaning() -> None:
    assert set(DOCS) == set(DEFAULTS)


@pytest.mark.ros
def test_every_declared_parameter_is_in_the_config_file() -> None:
    """config/sim.yaml lists every parameter the node declares for the default cell, and nothing else."""
    from itasc_sim_bridge.node import SimBridge

    assert_config_lists_declared(SimBridge, "sim.yaml", "sim_bridge", DEFAULTS)


def test_help_lists_every_parameter_with_unit_and_default() -> None:
    out = assert_help_lists("itasc-sim-bridge", parameter_table())
    assert help_line_of(out, "rates.<camera>") is not None  # the further cameras of another cell


@pytest.mark.ros
def test_a_change_of_any_parameter_while_running_is_refused() -> None:
    """The sim reads every parameter at start-up: ``ros2 param set`` is refused, not taken and ignored."""
    from itasc_sim_bridge.node import SimBridge

    changeable = parameters_changeable(SimBridge)
    assert set(changeable) >= set(DEFAULTS) and not any(changeable.values()), [n for n, ok in changeable.items() if ok]
