"""The sim bridge's parameter table, file resolution and command layout (no ROS)."""

from __future__ import annotations

from pathlib import Path

import pytest

from itasc_core.description.cell import joint_names, load_cell_config
from itasc_sim_bridge.config import DEFAULTS, Outage, config_file, flatten, load_sim_config, merge, parse_outages
from itasc_sim_bridge.node import command_layout, parse_own_args, period_steps, real_time_pace

CONFIG = Path(__file__).resolve().parents[2] / "config"
CONTRACT = joint_names(load_cell_config())


def test_sim_yaml_sets_only_known_parameters_and_all_rates_divide_the_physics_rate():
    cfg = load_sim_config(CONFIG / "sim.yaml")
    assert set(cfg) == set(DEFAULTS)
    for key in (k for k in cfg if k.startswith("rates.")):
        period_steps(cfg[key], cfg["physics_rate"], key)
    assert cfg["rates.joint_states"] == 250.0 and cfg["ft.stiffness"] == 5000.0


def test_merge_rejects_unknown_names_and_wrong_types():
    with pytest.raises(ValueError, match="unknown sim parameter"):
        merge({"rates.cameras": 10.0})
    with pytest.raises(ValueError, match="must be a number"):
        merge({"ft.stiffness": "stiff"})
    with pytest.raises(ValueError, match="true or false"):
        merge({"lockstep": 1})
    assert merge({"physics_rate": 500})["physics_rate"] == 500.0
    assert flatten({"a": {"b": 1, "c": {"d": 2}}}) == {"a.b": 1, "a.c.d": 2}


def test_config_files_resolve_by_name_default_or_none():
    assert config_file("", "workpiece.yaml") == CONFIG / "workpiece.yaml"
    assert config_file("experiment1", "", "people") == CONFIG / "people" / "experiment1.yaml"
    assert config_file("none", "environment.yaml") is None
    with pytest.raises(FileNotFoundError):
        config_file("no_such_scenario", "", "people")


def test_outages_parse_and_cover_their_window_in_sim_time():
    sensors = ["ft_sensor", "laser_distance", "scan", "camera2"]
    assert parse_outages([""], sensors) == [] and parse_outages([], sensors) == []
    out = parse_outages(["ft_sensor:12.5:1.0", "", " camera2 : 3 : 0.25 "], sensors)
    assert out == [Outage("ft_sensor", 12.5, 1.0), Outage("camera2", 3.0, 0.25)]
    ft = out[0]
    assert not ft.covers(12.499) and ft.covers(12.5) and ft.covers(13.499) and not ft.covers(13.5)


@pytest.mark.parametrize("entry,why", [
    ("ft_sensor:1.0", "expected"), ("ft_sensor:1:1:1", "expected"), (3, "expected"),
    ("ft:1:1", "no sensor 'ft'"), ("camera1:1:1", "no sensor 'camera1'"),
    ("ft_sensor:soon:1", "numbers"), ("ft_sensor:-1:1", "start must be"), ("ft_sensor:nan:1", "start must be"),
    ("ft_sensor:1:0", "duration must be"), ("ft_sensor:1:inf", "duration must be"),
])
def test_a_bad_outage_is_refused_naming_the_entry(entry, why):
    with pytest.raises(ValueError, match=why) as e:
        parse_outages(["laser_distance:1:1", entry], ["ft_sensor", "laser_distance"])
    assert repr(entry) in str(e.value)


def test_period_steps_must_divide():
    assert period_steps(250.0, 1000.0, "r") == 4
    assert period_steps(0.0, 1000.0, "r") == 0
    with pytest.raises(ValueError, match="does not divide"):
        period_steps(300.0, 1000.0, "rates.x")


def test_command_layout_by_name_renamed_and_per_robot():
    idx, topics = command_layout(CONTRACT, [""], ["/cmd"])
    assert idx == list(range(12)) and topics == [list(range(12))]
    # a permutation of the contract names is matched by name
    perm = CONTRACT[6:] + CONTRACT[:6]
    idx, topics = command_layout(CONTRACT, perm, ["/r2", "/r1"])
    assert idx == list(range(6, 12)) + list(range(6)) and topics == [list(range(6, 12)), list(range(6))]
    # foreign names rename the joints in order
    foreign = [f"joint_a{i}" for i in range(12)]
    assert command_layout(CONTRACT, foreign, ["/a", "/b"])[1] == [list(range(6)), list(range(6, 12))]
    with pytest.raises(ValueError, match="12 names"):
        command_layout(CONTRACT, ["a", "b"], ["/a"])
    with pytest.raises(ValueError, match="split evenly"):
        command_layout(CONTRACT, [""], ["/a", "/b", "/c", "/d", "/e"])
    with pytest.raises(ValueError, match="duplicates"):
        command_layout(CONTRACT, ["x"] * 12, ["/a"])


def test_cli_parses_duration():
    assert parse_own_args(["--duration=2.5"]) == {"help": False, "duration": 2.5}
    assert parse_own_args(["-h"])["help"]
    for bad in (["--duration", "x"], ["--duration", "-1"], ["--frobnicate"]):
        with pytest.raises(SystemExit):
            parse_own_args(bad)


def test_real_time_pace_sleeps_ahead_catches_up_a_little_and_gives_a_larger_lag_up():
    """real_time_pace: ahead of the pace the loop sleeps; behind by up to max_lag it runs on to catch up;
    further behind it runs on from now (slower than real time) instead of sprinting through control
    periods whose commands wait for the executor."""
    # 1 s of sim time at rtf 1 from (10, 0): due at wall 11
    assert real_time_pace(10.0, 0.0, 1.0, 1.0, 10.9, 0.02) == pytest.approx((0.1, 10.0, 0.0))
    assert real_time_pace(10.0, 0.0, 1.0, 0.5, 10.9, 0.02) == pytest.approx((1.1, 10.0, 0.0))  # half speed
    assert real_time_pace(10.0, 0.0, 1.0, 1.0, 11.015, 0.02) == (0.0, 10.0, 0.0)  # within the lag: catch up
    assert real_time_pace(10.0, 0.0, 1.0, 1.0, 11.3, 0.02) == (0.0, 11.3, 1.0)  # behind: a new reference
    assert real_time_pace(10.0, 0.0, 1.0, 1.0, 11.3, 0.5) == (0.0, 10.0, 0.0)  # the old 0.5 s sprint
    # a loop whose periods take 1.5 of their real time never gets more than max_lag behind
    wall0, sim0, wall, sim = 0.0, 0.0, 0.0, 0.0
    worst = 0.0
    for _ in range(1000):
        sim += 0.004
        wall += 0.006
        wait, wall0, sim0 = real_time_pace(wall0, sim0, sim, 1.0, wall, 0.02)
        wall += wait
        worst = max(worst, wall - (wall0 + (sim - sim0)))
    assert worst <= 0.02 + 0.006
