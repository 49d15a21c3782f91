"""The I/O half shared by every virtual device: a pty served from a thread, with faults.

A device subclass supplies the logic as two pure methods: ``handle_bytes``
(bytes from the host -> reply messages) and ``tick`` (time passed ->
unsolicited messages, e.g. the PG70's "position reached"). This class moves
the bytes between them and a :class:`~sim_serial.pty_port.PtyPort` and applies
the configured faults to what goes out, as a noisy cable would.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Self

import numpy as np

from .errors import DeviceConfigError
from .pty_port import PtyPort


@dataclass
class FaultConfig:
    """Faults applied to each outgoing message (probabilities per message, or per byte where named)."""

    drop_byte_prob: float = 0.0
    flip_bit_prob: float = 0.0
    garbage_prob: float = 0.0
    corrupt_byte_prob: float = 0.0  # per byte: flip one bit of each byte with this probability
    fake_sync_prob: float = 0.0  # a burst that starts like a frame (the sync and a header) before the message
    fake_sync: bytes = b""  # the sync bytes of that burst (the device's protocol)
    stalled: bool = False  # the device answers nothing

    def validate(self) -> FaultConfig:
        for name in ("drop_byte_prob", "flip_bit_prob", "garbage_prob", "corrupt_byte_prob", "fake_sync_prob"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise DeviceConfigError(name, f"{value} is not a probability")
        return self


class PtyDevice:
    """Base of the virtual devices: owns the pty, the serving thread and the fault injection."""

    tick_period_s = 0.05  # how often ``tick`` runs when the host is silent

    def __init__(self, port_path: str, fault_seed: int = 13) -> None:
        self.port = PtyPort(port_path)
        self.faults = FaultConfig()
        self.faults_injected = 0
        self.messages_corrupted = 0  # outgoing messages changed by at least one fault
        self.bytes_dropped_full_buffer = 0
        self._fault_rng = np.random.default_rng(fault_seed)
        self._lock = threading.Lock()  # held by subclasses around their state changes
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # The device's clock, s: wall time, or a simulated world's time (a physical cell that runs
        # slower than real time must not let the device's motions run ahead of it).
        self.clock: Callable[[], float] = time.monotonic

    # -- the device logic, supplied by subclasses ------------------------------
    def handle_bytes(self, data: bytes, now_s: float) -> list[bytes]:
        raise NotImplementedError

    def tick(self, now_s: float) -> list[bytes]:
        """Messages the device sends on its own at ``now_s`` (none by default)."""
        return []

    # -- faults ------------------------------------------------------------------
    def apply_faults(self, message: bytes) -> bytes:
        """The message as it leaves the device, after the configured faults."""
        faults, rng = self.faults, self._fault_rng
        out = bytearray(message)
        if faults.garbage_prob and rng.random() < faults.garbage_prob:
            out[0:0] = rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8).tobytes()
            self.faults_injected += 1
        if faults.fake_sync_prob and rng.random() < faults.fake_sync_prob:
            # A sync and a random header, then the message: a decoder must not lose the real frame to it.
            out[0:0] = faults.fake_sync + rng.integers(0, 256, int(rng.integers(1, 7)), dtype=np.uint8).tobytes()
            self.faults_injected += 1
        if faults.drop_byte_prob and out and rng.random() < faults.drop_byte_prob:
            del out[int(rng.integers(len(out)))]
            self.faults_injected += 1
        if faults.flip_bit_prob and out and rng.random() < faults.flip_bit_prob:
            out[int(rng.integers(len(out)))] ^= 1 << int(rng.integers(8))
            self.faults_injected += 1
        if faults.corrupt_byte_prob and out:
            hit = np.flatnonzero(rng.random(len(out)) < faults.corrupt_byte_prob)
            for i in hit:
                out[int(i)] ^= 1 << int(rng.integers(8))
            self.faults_injected += len(hit)
        if out != message:
            self.messages_corrupted += 1
        return bytes(out)

    # -- I/O -----------------------------------------------------------------------
    @property
    def port_path(self) -> str:
        return str(self.port.link_path)

    def start(self) -> None:
        """Open the pty and serve it from a background thread."""
        self.port.open()
        self._stop.clear()
        name = f"{type(self).__name__} {self.port.link_path}"
        self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.port.close()

    def unplug(self) -> None:
        """As pulling the USB cable: the port and its path vanish."""
        self.stop()

    def replug(self) -> None:
        """As plugging it back: a new pty at the same path."""
        self.start()

    def _serve(self) -> None:
        fd = self.port.master_fd
        assert fd is not None
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([fd], [], [], self.tick_period_s)
                data = os.read(fd, 4096) if ready else b""
            except OSError:
                # EIO: no process holds the slave open right now; wait for one.
                self._stop.wait(0.01)
                continue
            if self.faults.stalled:
                continue  # a hung device: it neither hears nor speaks
            now_s = self.clock()  # the I/O shell reads the clock; the logic gets it passed in
            messages = self.handle_bytes(data, now_s) if data else []
            messages += self.tick(now_s)
            if messages:
                self._write(fd, b"".join(self.apply_faults(m) for m in messages))

    def _write(self, fd: int, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                written = os.write(fd, view)
            except BlockingIOError:
                # Nobody reads: a real UART would overrun and lose bytes too.
                self.bytes_dropped_full_buffer += len(view)
                return
            except OSError:
                return
            view = view[written:]

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        with contextlib.suppress(Exception):
            self.stop()
