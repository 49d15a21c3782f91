"""Start the suite's nodes as separate OS processes, each with its own log; stop them cleanly.

Plain Python (no launch / launch_ros, which the pip route lacks). Nodes are
started as ``python -m package.module`` with the current interpreter, so the
same code runs on the pip route and in a colcon install.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from .errors import NodeExitedError


@dataclass
class NodeProcess:
    name: str
    process: subprocess.Popen[bytes]
    log_path: Path
    _log: IO[bytes] = field(repr=False)

    def alive(self) -> bool:
        return self.process.poll() is None

    def tail(self, lines: int = 15) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


class ProcessGroup:
    """A set of node processes; a context manager that stops them all on exit."""

    def __init__(self, log_dir: str | os.PathLike[str], env: dict[str, str] | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, **(env or {}), "PYTHONUNBUFFERED": "1"}
        self.nodes: list[NodeProcess] = []
        self._previous_handlers: dict[signal.Signals, Any] = {}  # while entered (see __enter__)

    def start(self, name: str, module: str, args: Sequence[str] = ()) -> NodeProcess:
        """Run ``python -m module args`` with its output in ``log_dir/name.log``."""
        log_path = self.log_dir / f"{name}.log"
        log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()
        process = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env,
            stdin=subprocess.DEVNULL,
        )
        node = NodeProcess(name, process, log_path, log)
        self.nodes.append(node)
        return node

    def check_alive(self) -> None:
        """Raise RuntimeError with the log's tail if a node has exited."""
        for node in self.nodes:
            if not node.alive():
                raise NodeExitedError(f"{node.name} exited with code {node.process.returncode}:\n{node.tail()}")

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGINT (as Ctrl-C), then SIGTERM, then SIGKILL, newest first."""
        for node in reversed(self.nodes):
            if node.alive():
                with contextlib.suppress(ProcessLookupError):
                    node.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for node in reversed(self.nodes):
            self._finish(node, deadline)

    def stop_node(self, name: str, timeout_s: float = 5.0) -> None:
        """Stop one node (as :meth:`stop` does) and forget it, e.g. to start it again with other arguments."""
        for node in [n for n in self.nodes if n.name == name]:
            if node.alive():
                with contextlib.suppress(ProcessLookupError):
                    node.process.send_signal(signal.SIGINT)
            self._finish(node, time.monotonic() + timeout_s)
            self.nodes.remove(node)

    @staticmethod
    def _finish(node: NodeProcess, deadline: float) -> None:
        for sig in (None, signal.SIGTERM, signal.SIGKILL):
            if sig is not None and node.alive():
                with contextlib.suppress(ProcessLookupError):
                    node.process.send_signal(sig)
            try:
                node.process.wait(timeout=max(deadline - time.monotonic(), 0.5))
                break
            except subprocess.TimeoutExpired:
                continue
        node._log.close()

    def __enter__(self) -> ProcessGroup:
        # A SIGTERM or SIGHUP (timeout, kill, a closed terminal) would end this process without
        # running __exit__, and the orphaned nodes would go on serving: the next run's arm then
        # had two trajectory servers and every motion failed. Turned into SystemExit, __exit__ runs.
        self._previous_handlers = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                self._previous_handlers[sig] = signal.signal(sig, _exit_on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            for sig, handler in self._previous_handlers.items():
                signal.signal(sig, handler)


def _exit_on_signal(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)
