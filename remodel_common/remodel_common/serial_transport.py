"""A serial port as the suite's drivers use it: non-blocking reads with a timeout, errors as SerialLinkError.

The tactile link and the PG70 driver both talk through :class:`Transport`, so
that tests can give them any pyserial object (a real port, a pseudo-terminal,
``loop://``). No rclpy here.
"""

from __future__ import annotations

import contextlib
import select
from typing import Protocol

from .errors import SerialLinkError


class Transport(Protocol):
    """What the link needs of a serial port."""

    def write(self, data: bytes) -> None: ...

    def read(self, timeout_s: float) -> bytes:
        """Bytes available within ``timeout_s`` (possibly none). Raises SerialLinkError when the port is gone."""
        ...

    def discard_input(self) -> None: ...

    def close(self) -> None: ...


class PySerialTransport:
    """Transport over a pyserial ``Serial`` opened with ``timeout=0`` (non-blocking)."""

    def __init__(self, port: object) -> None:
        self._port = port
        try:
            self._fd: int | None = port.fileno()  # type: ignore[attr-defined]
        except (AttributeError, OSError, ValueError, NotImplementedError):
            self._fd = None  # loop:// and other URL ports: no descriptor to wait on

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)  # type: ignore[attr-defined]
        except Exception as exc:  # pyserial raises SerialException, OSError or termios errors
            raise SerialLinkError(f"serial write error ({exc})") from exc

    def read(self, timeout_s: float) -> bytes:
        try:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], max(timeout_s, 0.0))
                if not ready:
                    return b""
            return bytes(self._port.read(max(self._port.in_waiting, 1)))  # type: ignore[attr-defined]
        except Exception as exc:  # pyserial raises SerialException, OSError or termios errors
            raise SerialLinkError(f"read failed (device unplugged?): {exc}") from exc

    def discard_input(self) -> None:
        try:
            self._port.reset_input_buffer()  # type: ignore[attr-defined]
        except Exception as exc:
            raise SerialLinkError(f"flush failed: {exc}") from exc

    def close(self) -> None:
        # Closing a vanished port may fail; there is nothing left to do then.
        with contextlib.suppress(Exception):
            self._port.close()  # type: ignore[attr-defined]


def open_serial_port(path: str, baudrate: int) -> PySerialTransport:
    """Open ``path`` with pyserial, non-blocking, in low-latency mode where the driver allows it."""
    import serial  # local: keeps the pure modules importable without pyserial

    try:
        port = serial.serial_for_url(path, baudrate=baudrate, timeout=0, write_timeout=0.5, exclusive=True)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise SerialLinkError(f"cannot open {path}: {exc}") from exc
    with contextlib.suppress(AttributeError, OSError, ValueError, NotImplementedError):
        port.set_low_latency_mode(True)  # FTDI and similar; pseudo-terminals refuse it
    return PySerialTransport(port)
