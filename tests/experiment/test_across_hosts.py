"""The nodes talk across machines through DDS, as in a real cell.

Each node runs on a host of its own: the sim bridge (the cell: robots, F/T sensor, laser, scanner), the
people tracker (beside the scanner), the solver (the robots' PC) and a recorder (a logging PC), each in
a network namespace with one Ethernet port on a switch (a Linux bridge in a namespace of its own) and an
address in a private subnet; nothing has a route out and the machine's own network is left untouched.
Discovery runs across the subnet, by multicast or from static peers, as a deployment would configure it.
The guarded approach must make contact, checked from the logging host's bag, and the traffic must have
crossed the switch.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import CONFIG, NodeProcess, wait_for

from itasc_core.analysis.bag_reader import read_messages

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
BIN = Path(sys.executable).parent
PREFIX = "itasc-hosts-"
SUBNET = "10.213.0"  # a private test subnet, on the namespaces' veths only
HOSTS = {"cell": 11, "scanner": 12, "robot": 13, "logger": 14}  # host -> last octet of its address
CELL = ["-p", "lockstep:=true", "-p", "real_time_factor:=0.0", "-p", "wait_for_subscribers:=2",
        "-p", "people_scenario:=none", "-p", "rates.camera1:=0.0", "-p", "rates.camera2:=0.0"]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def _remove_stale_namespaces() -> None:
    """Namespaces a killed run of this test left behind (its pid is gone)."""
    for line in _ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        if name.startswith(PREFIX):
            pid = name[len(PREFIX):].split("-")[0]
            if pid.isdigit() and not Path(f"/proc/{pid}").exists():
                _ip("netns", "del", name, check=False)


class Network:
    """Four hosts on one switch; processes started on a host are stopped before the network goes."""

    def __init__(self, tag: str, env: dict[str, str], logs: Path):
        self.switch = f"{PREFIX}{tag}-switch"
        self.ns = {h: f"{PREFIX}{tag}-{h}" for h in HOSTS}
        self.addr = {h: f"{SUBNET}.{n}" for h, n in HOSTS.items()}
        self.env, self.logs = env, logs
        self.started: list[NodeProcess] = []

    def up(self) -> None:
        _ip("netns", "add", self.switch)
        _ip("-n", self.switch, "link", "set", "lo", "up")
        _ip("-n", self.switch, "link", "add", "switch", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "switch", "up")
        for host, ns in self.ns.items():
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            # the veth pair is made inside the switch's namespace, its host end moved straight into the host's:
            # no interface ever appears in the machine's own namespace
            _ip("-n", self.switch, "link", "add", host, "type", "veth", "peer", "name", "eth0", "netns", ns)
            _ip("-n", self.switch, "link", "set", host, "master", "switch", "up")
            _ip("-n", ns, "addr", "add", f"{self.addr[host]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")

    def down(self) -> None:
        for p in reversed(self.started):
            p.stop()
        for ns in [*self.ns.values(), self.switch]:  # a namespace's veths and bridge go with it
            _ip("netns", "del", ns, check=False)

    def run(self, host: str, cmd: list[str], env: dict[str, str]) -> NodeProcess:
        log = self.logs / f"{host}.{len(self.started)}.log"
        p = NodeProcess(["ip", "netns", "exec", self.ns[host], *cmd], env, log)
        self.started.append(p)
        return p

    def port_bytes(self, host: str) -> tuple[int, int]:
        """Bytes the switch received from and sent to ``host``'s port."""
        stats = json.loads(_ip("-n", self.switch, "-s", "-j", "link", "show", "dev", host).stdout)[0]["stats64"]
        return stats["rx"]["bytes"], stats["tx"]["bytes"]


@pytest.fixture
def network(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Network]:
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None or _ip("netns", "list", check=False).returncode != 0:
        pytest.skip("`ip netns` (iproute2) is not available")
    _remove_stale_namespaces()
    net = Network(f"{os.getpid()}-{time.monotonic_ns() % 100000}", ros_env, tmp_path)
    try:
        try:
            net.up()
        except subprocess.CalledProcessError as e:
            if not net.started and "Operation not permitted" in (e.stderr or ""):
                pytest.skip(f"cannot create network namespaces here: {e.stderr.strip()}")
            raise
        yield net
    finally:
        net.down()


def _discovery(net: Network, host: str, mode: str) -> dict[str, str]:
    env = dict(net.env)
    if mode == "multicast":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        env.pop("ROS_STATIC_PEERS", None)
    else:  # multicast off the network: each host lists the others, its own discovery stays on the machine
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = ";".join(a for h, a in net.addr.items() if h != host)
    return env


@pytest.mark.parametrize("mode", ["multicast", "static_peers"])
def test_guarded_approach_makes_contact_across_hosts(network: Network, tmp_path: Path, mode: str) -> None:
    net = network
    bag = tmp_path / "across"

    def on(host: str, cmd: list[str]) -> NodeProcess:
        return net.run(host, cmd, _discovery(net, host, mode))

    rec = on("logger", [str(BIN / "itasc-record"), "-o", str(bag), "/joint_states",
                        "/joint_velocity_controller/commands", "/itasc/contact", "/people/poses",
                        # with the solver, two subscribers on each controller input: the sim's wait is met
                        "/ft_sensor/wrench", "/laser_distance/range",
                        "--progress-interval", "0"])
    tracker = on("scanner", [str(BIN / "itasc-people-tracker"), "--ros-args", "--params-file",
                             str(CONFIG / "tracker.yaml"), "-p", "use_sim_time:=true"])
    solver = on("robot", [str(BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml"),
                          "-p", "use_sim_time:=true"])
    wait_for(lambda: "solver ready" in solver.log(), timeout=120, what="the solver to start", needs=(solver,))
    # the sim's wait counts the subscribers of its own topics; the solver's commands the logger must take
    # from the first one on, so the logger subscribes to them before the sim starts
    wait_for(lambda: "recording /joint_velocity_controller/commands " in rec.log(), timeout=60,
             what="the logger to subscribe to the commands", needs=(solver, rec))
    time.sleep(0.5)  # the readers' side of the match
    sim = on("cell", [str(BIN / "itasc-sim-bridge"), "--duration", "12", "--ros-args", "--params-file",
                      str(CONFIG / "sim.yaml"), *CELL])
    wait_for(lambda: not sim.alive(), timeout=600, what="the sim to finish its 12 s", needs=(solver, tracker, rec))
    assert sim.proc.returncode == 0, sim.log()[-2000:]
    time.sleep(1.0)  # the last messages reach the recorder
    assert rec.stop() == 0, rec.log()[-2000:]
    assert solver.alive() and tracker.alive(), solver.log()[-2000:] + tracker.log()[-2000:]

    n_states, n_commands, n_people, contact = 0, 0, 0, []
    for m in read_messages(bag, ["/joint_states", "/joint_velocity_controller/commands", "/itasc/contact",
                                 "/people/poses"]):
        if m.topic == "/joint_states":
            n_states += 1
        elif m.topic == "/itasc/contact":
            contact.append(bool(m.msg.data))
        elif m.topic == "/people/poses":
            n_people += 1
        else:
            n_commands += 1
    assert n_states >= 0.95 * 12 * 250, n_states  # the cell's joint states reached the logging host
    assert n_commands >= 0.95 * n_states, (n_commands, n_states)  # lockstep: one command per joint state
    assert n_people >= 0.5 * 12 * 25, n_people  # the tracker followed the scans from the scanner's host
    assert any(contact), f"no contact in 12 s of the guarded approach\n{solver.log()[-2000:]}"
    # the traffic went over the switch: the robot's PC received the cell's and the tracker's streams
    from_robot, to_robot = net.port_bytes("robot")
    assert to_robot > 1_000_000 and from_robot > 300_000, (to_robot, from_robot)
