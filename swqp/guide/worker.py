"""The guide's worker: a process that plans (:func:`swqp.guide.planning.plan`) while the
control loop ticks.

A process, not a thread: the planner's state checks are Python calls, and a thread
holding the GIL for them would delay the control tick by up to the interpreter's switch
interval (5 ms). One worker serves every guided controller of a process
(:func:`shared_worker`). It is a fresh interpreter (``python -m swqp.guide.worker``,
which does not import the caller's main script), started when the first guided
controller is made; it ends when its parent does (its input pipe closes).

Messages are pickles on the worker's pipes: ``(id, token, PlanRequest)`` in, ``(id, Plan
| str)`` out (a string: the error that stopped the plan); a robot model is sent once per
controller, when it is made, as ``(0, token, robot_bytes)`` (no answer). Two threads of the
caller do the pipe work, so that a tick never waits on the pipe: one pickles and writes the
requests (a full pipe, or a worker still starting, blocks it, not the tick), one reads
the answers, blocked in the pipe (without the GIL) until one comes.
"""

from __future__ import annotations

import atexit
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
from typing import Any

#: robot models a worker keeps (one per guided controller)
_ROBOTS_KEPT = 8
#: the answer to a request whose robot model the worker does not keep (any more)
UNKNOWN_ROBOT = "unknown_robot"
#: the worker's math libraries on one thread each (unless the caller's environment says
#: otherwise): their pools would take the cores the control loop runs on
_ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
#: the worker's niceness: the scheduler gives a core to the control loop first
WORKER_NICENESS = 10


def serve(requests: Any, answers: Any) -> None:
    """The worker's loop over its binary pipes (module docstring), until end of input."""
    from swqp.guide.planning import plan  # noqa: PLC0415

    robots: dict[str, Any] = {}
    while True:
        try:
            rid, token, body = pickle.load(requests)
        except EOFError:
            return
        if isinstance(body, bytes):  # a robot model, kept for the token's requests
            try:
                robots[token] = pickle.loads(body)
            except Exception:  # noqa: BLE001, S112 - its requests are answered UNKNOWN_ROBOT
                continue
            while len(robots) > _ROBOTS_KEPT:
                robots.pop(next(iter(robots)))
            continue
        try:
            answer: Any = plan(robots[token], body) if token in robots else UNKNOWN_ROBOT
        except Exception as exc:  # noqa: BLE001 - the controller reports it as a failed plan
            answer = f"{type(exc).__name__}: {exc}"
        pickle.dump((rid, answer), answers)
        answers.flush()


class PlannerWorker:
    """The worker process, its pipes and the thread reading its answers."""

    def __init__(self) -> None:
        self._process = subprocess.Popen(
            [sys.executable, "-m", "swqp.guide.worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env={**_ONE_THREAD, **os.environ},
        )
        self._lock = threading.Lock()
        self._next_id = 0
        self._answers: queue.Queue = queue.Queue()
        self._ready: dict[int, Any] = {}
        self._forgotten: set[int] = set()
        self._reader = threading.Thread(target=self._read, name="swqp-guide-reader", daemon=True)
        self._reader.start()
        self._outbox: queue.Queue = queue.Queue()
        self._writer = threading.Thread(target=self._write, name="swqp-guide-writer", daemon=True)
        self._writer.start()

    @property
    def alive(self) -> bool:
        return self._process.poll() is None and self._reader.is_alive() and self._writer.is_alive()

    @property
    def answering(self) -> bool:
        """Whether answers can still come (cheap enough for every tick): the reader
        thread ends once the worker's output closes, as it does when the worker dies."""
        return self._reader.is_alive()

    def send_robot(self, token: str, robot_bytes: bytes) -> None:
        """Queue the robot model (pickled) that the requests of ``token`` plan for."""
        self._outbox.put((0, token, robot_bytes))

    def submit(self, token: str, request: object) -> int:
        """Queue a plan request for the writer thread; its id (the request must not be
        changed after: it is pickled later)."""
        with self._lock:
            self._next_id += 1
            rid = self._next_id
        self._outbox.put((rid, token, request))
        return rid

    def take(self, rid: int) -> tuple[bool, Any]:
        """``(True, answer)`` once the answer of ``rid`` is in, else ``(False, None)``
        (non-blocking)."""
        self._pull(0.0)
        if rid in self._ready:
            return True, self._ready.pop(rid)
        return False, None

    def wait(self, rid: int, timeout: float | None = None) -> bool:
        """Block until the answer of ``rid`` is in (``timeout`` s at most; ``None``: while
        the worker lives); whether it is."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while rid not in self._ready:
            left = 0.5 if deadline is None else min(0.5, deadline - time.monotonic())
            if left <= 0.0 or (not self.alive and self._answers.empty()):
                return False
            self._pull(left)
        return True

    def forget(self, rid: int) -> None:
        """Drop the answer of ``rid`` when it comes (it is no longer wanted)."""
        if self._ready.pop(rid, None) is None:
            self._forgotten.add(rid)

    def close(self) -> None:
        self._outbox.put(None)
        self._writer.join(timeout=2.0)
        if self._process.poll() is None:
            try:
                self._process.stdin.close()
                self._process.wait(timeout=2.0)
            except (OSError, subprocess.TimeoutExpired):
                self._process.kill()

    def _write(self) -> None:
        """The writer thread: requests from the queue to the pipe, until it breaks."""
        while True:
            message = self._outbox.get()
            if message is None:
                return
            try:
                pickle.dump(message, self._process.stdin)
                self._process.stdin.flush()
            except (BrokenPipeError, OSError, ValueError):
                return  # a dead or closed worker: ``alive`` says so, the guide restarts it

    def _read(self) -> None:
        """The reader thread: answers from the pipe to the queue, until it closes."""
        while True:
            try:
                self._answers.put(pickle.load(self._process.stdout))
            except (EOFError, OSError, pickle.UnpicklingError):
                return

    def _pull(self, timeout: float) -> None:
        """Move the answers that are in (waiting up to ``timeout`` s for the first) to
        ``_ready``."""
        while True:
            try:
                rid, answer = (
                    self._answers.get(timeout=timeout)
                    if timeout > 0.0
                    else (self._answers.get_nowait())
                )
            except queue.Empty:
                return
            if rid in self._forgotten:
                self._forgotten.discard(rid)
            else:
                self._ready[rid] = answer
            timeout = 0.0


_WORKER: PlannerWorker | None = None
_WORKER_LOCK = threading.Lock()


def shared_worker() -> PlannerWorker:
    """The process's worker, started on first use (and again if it died)."""
    global _WORKER  # noqa: PLW0603
    with _WORKER_LOCK:
        if _WORKER is None or not _WORKER.alive:
            _WORKER = PlannerWorker()
            atexit.register(_WORKER.close)
        return _WORKER


def _main() -> None:
    """``python -m swqp.guide.worker``: answers go to a private copy of stdout, and
    whatever a library prints to stdout goes to stderr instead; the worker runs at
    :data:`WORKER_NICENESS` (planning yields the CPU to the control loop)."""
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    if hasattr(os, "nice"):
        os.nice(WORKER_NICENESS)
    serve(sys.stdin.buffer, answers)


if __name__ == "__main__":
    _main()
