"""Child-process management for the experiment launcher (in place of a launch file).

Each node runs in its own process group with its output in a log file, so the
launcher can forward Ctrl-C to every node, stop them in reverse start order,
report the log tail of one that died, and leave no process behind: SIGINT,
then SIGTERM, then SIGKILL to the whole group after a grace period.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class ChildSpec:
    """One node to start: ``cmd`` is argv, ``required`` children stop the run when they die."""

    name: str
    cmd: list[str]
    env: Mapping[str, str] = field(default_factory=dict)
    required: bool = True


@dataclass
class Child:
    spec: ChildSpec
    proc: subprocess.Popen
    log_path: Path
    started: float

    @property
    def name(self) -> str:
        return self.spec.name

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log_tail(self, lines: int = 30) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])


def executable_path(name: str, path: str) -> str:
    """Where the executable ``name`` is: beside this Python's own (the environment the launcher runs in,
    activated or not), else on ``path`` (a PATH string). SystemExit saying what to do if neither has it."""
    found = shutil.which(name, path=os.pathsep.join([str(Path(sys.executable).parent), path]))
    if found is None:
        raise SystemExit(f"{name}: no such executable beside {sys.executable} or on PATH (run the set-up, "
                         "or give the executable's path in the experiment's YAML)")
    return found


class ProcessGroup:
    """Starts children, watches them, and stops all of them, always."""

    def __init__(self, log_dir: Path, base_env: Mapping[str, str] | None = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.base_env = dict(os.environ if base_env is None else base_env)
        self.children: list[Child] = []

    def start(self, spec: ChildSpec) -> Child:
        """Start ``spec``'s process; SystemExit naming the executable if it is found nowhere."""
        env = dict(self.base_env)
        env.update(spec.env)
        cmd = [executable_path(spec.cmd[0], env.get("PATH", "")), *spec.cmd[1:]]
        env.setdefault("PYTHONUNBUFFERED", "1")
        log_path = self.log_dir / f"{spec.name}.log"
        log = open(log_path, "wb")  # noqa: SIM115 - the child owns it for its lifetime
        try:
            proc = subprocess.Popen(
                cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True,  # own process group: our SIGINT reaches it only through stop()
            )
        finally:
            log.close()  # the child holds its own descriptor
        child = Child(spec, proc, log_path, time.monotonic())
        self.children.append(child)
        return child

    def dead(self) -> list[Child]:
        """Required children that have exited."""
        return [c for c in self.children if c.spec.required and not c.alive()]

    def stop_all(self, grace: float = 8.0) -> dict[str, int | None]:
        """Stop every child (reverse start order) and return their exit codes."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0)):
            running = [c for c in reversed(self.children) if c.alive()]
            if not running:
                break
            for c in running:
                _signal_group(c.proc.pid, sig)
            deadline = time.monotonic() + wait
            for c in running:
                try:
                    c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for c in self.children:
            # grandchildren that outlived their parent still belong to its group
            _signal_group(c.proc.pid, signal.SIGKILL)
        return {c.name: c.proc.poll() for c in self.children}


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def ros_args(params_files: Sequence[Path], overrides: Mapping[str, object] | None = None) -> list[str]:
    """``--ros-args`` for a node: parameter files, then ``-p name:=value`` overrides."""
    args = ["--ros-args"]
    for p in params_files:
        args += ["--params-file", str(p)]
    for name, value in (overrides or {}).items():
        args += ["-p", f"{name}:={_param_literal(value)}"]
    return args


def _param_literal(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_literal(v) for v in value) + "]"
    return str(value)
