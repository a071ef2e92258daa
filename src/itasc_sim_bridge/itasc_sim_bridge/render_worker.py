"""A camera rendered in a process of its own, so that rendering does not stall the physics.

PyBullet's TinyRenderer holds the GIL and takes 20-60 ms per 320x240 frame on
this class of machine. Rendered in the sim thread, the two cameras' frames
stopped the physics loop about 28 times a second for 26 ms on average (an
experiment in real time on 2 cores: the loop spent 46 % of its time rendering),
so ``/clock`` and ``/joint_states`` came in bursts, the solver's timer fired
once per burst and its watchdog saw joint states several periods old.

:class:`RenderWorker` keeps a copy of the true cell (a :class:`Scene` built
from the same parameters, so the same calibration errors, workpiece, room and
people, whose motion is a function of time) in a child process. The sim hands
it the joint positions and the time of a frame; the child poses its copy and
renders. A frame that comes due while the previous one is still being rendered
is skipped, as a camera drops frames: :attr:`dropped` counts them. A frame
not rendered within ``frame_timeout`` (TinyRenderer loops for minutes with
the camera inside a body) is dropped too: :meth:`poll` then starts the child
afresh and raises :class:`FrameTimeout`. In
lockstep the sim instead waits for the child (:meth:`wait_ready`, a blocking
:meth:`poll`) at fixed sim times, so that every frame is rendered and published
at the same sim time in every run.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Mapping
from typing import Any

import numpy as np


def _serve(params: dict[str, Any], camera: str, conn: Any) -> None:
    """The child: build the scene, then render each (step_count, q) request until None or the parent goes."""
    from itasc_sim_bridge.scene import Scene

    try:
        scene = Scene(params)
        if camera not in scene.cameras:
            raise ValueError(f"no camera {camera!r} in the scene")
    except BaseException as e:  # noqa: BLE001 - the parent reports it
        conn.send(("error", repr(e)))
        return
    conn.send(("ready", None))
    try:
        while True:
            req = conn.recv()
            if req is None:
                break
            step_count, q = req
            scene.step_count = int(step_count)
            scene.set_joint_positions(np.asarray(q, dtype=float))
            conn.send((step_count, scene.render(camera)))
    except (EOFError, OSError, KeyboardInterrupt):
        pass  # the parent went away or stops us
    finally:
        scene.close()


class FrameTimeout(RuntimeError):
    """A frame not rendered within the worker's ``frame_timeout``: dropped, the render process restarted."""


class RenderWorker:
    """One camera's renderer in a child process (see the module docstring).

    :meth:`submit` a frame, :meth:`poll` for the finished one. The child is
    started with ``spawn``: a fork of a process with DDS threads is not safe.
    """

    def __init__(self, params: Mapping[str, Any], camera: str, start_timeout: float = 60.0,
                 frame_timeout: float = 5.0):
        """``start_timeout``, ``frame_timeout``: wall seconds for the child to build its scene, and for one
        frame (they take 15-60 ms)."""
        self.camera = camera
        self.dropped = 0
        self.frame_timeout = frame_timeout
        #: the step count of the frame being rendered (None: idle), asked for at the monotonic time
        self.pending: int | None = None
        self._submitted = 0.0
        self._params = dict(params)
        self._start_timeout = start_timeout
        self._start()

    def _start(self) -> None:
        """Start the child process; it builds its scene (:attr:`ready`)."""
        self._ready = False
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(self._params, self.camera, child), daemon=True,
                                 name=f"render-{self.camera}")
        self._proc.start()
        child.close()
        self._start_deadline = time.monotonic() + self._start_timeout

    @property
    def alive(self) -> bool:
        """True while the child process runs."""
        return self._proc.is_alive()

    @property
    def ready(self) -> bool:
        """True once the child has built its scene; raises if it failed or did not start in time."""
        if not self._ready:
            if self._conn.poll():
                kind, detail = self._conn.recv()
                if kind == "error":
                    raise RuntimeError(f"render process for {self.camera}: {detail}")
                self._ready = True
            elif not self._proc.is_alive():
                raise RuntimeError(f"render process for {self.camera} exited ({self._proc.exitcode})")
            elif time.monotonic() > self._start_deadline:
                raise RuntimeError(f"render process for {self.camera} not ready in time")
        return self._ready

    def wait_ready(self) -> None:
        """Block until the child has built its scene (raises as :attr:`ready` does)."""
        while not self.ready:
            time.sleep(0.01)

    def submit(self, step_count: int, q: np.ndarray) -> bool:
        """Ask for the frame of ``step_count`` with the joints at ``q``; False (frame dropped) while the last
        frame is still being rendered or the child is starting."""
        if self.pending is not None or not self.ready:
            self.dropped += 1
            return False
        self._conn.send((int(step_count), np.asarray(q, dtype=float)))
        self.pending = int(step_count)
        self._submitted = time.monotonic()
        return True

    def poll(self, timeout: float = 0.0) -> tuple[int, np.ndarray] | None:
        """The finished frame ``(step_count, rgb image)``, waiting up to ``timeout`` wall seconds (at most
        until the frame's ``frame_timeout``), or None if it is not there yet. :class:`FrameTimeout` once the
        frame has taken longer than ``frame_timeout``: it is dropped and the child started afresh."""
        if self.pending is None:
            return None
        left = self._submitted + self.frame_timeout - time.monotonic()
        if not self._conn.poll(max(0.0, min(timeout, left))):
            if not self._proc.is_alive():
                raise RuntimeError(f"render process for {self.camera} died ({self._proc.exitcode})")
            if time.monotonic() - self._submitted > self.frame_timeout:
                step_count, self.pending = self.pending, None
                self.dropped += 1
                self.close(timeout=0.0)
                self._start()
                raise FrameTimeout(f"{self.camera}: the frame of step {step_count} not rendered in "
                                   f"{self.frame_timeout:g} s: dropped, render process restarted")
            return None
        self.pending = None
        return self._conn.recv()

    def close(self, timeout: float = 5.0) -> None:
        """Stop the child (and wait for it, taking a frame it may still be sending: a 230 kB frame does not
        fit the pipe, and the child would block on it instead of reading the stop)."""
        try:
            self._conn.send(None)
            deadline = time.monotonic() + timeout
            while self._proc.is_alive() and time.monotonic() < deadline:
                if self._conn.poll(0.05):
                    self._conn.recv()
        except (OSError, EOFError, ValueError):
            pass  # the child is gone already
        except KeyboardInterrupt:
            pass  # Ctrl-C again while stopping (a launcher stopping every child): do not wait
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(1.0)
        if self._proc.is_alive():  # stuck where SIGTERM does not end it
            self._proc.kill()
            self._proc.join(1.0)
        self._conn.close()

    def __enter__(self) -> RenderWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["FrameTimeout", "RenderWorker"]
