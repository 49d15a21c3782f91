"""A real pseudo-terminal reachable at a stable, USB-like path (a symlink to /dev/pts/N).

The host opens the symlink with pyserial exactly as it would open
/dev/ttyUSB0. :meth:`PtyPort.close` removes the link and closes both ends, so
the host's next read fails as with an unplugged USB device; :meth:`open`
again makes a new pty and re-points the link (the replug).
"""

from __future__ import annotations

import contextlib
import os
import tty
from pathlib import Path

from .errors import PortSetupError


class PtyPort:
    """Owner of the master side of a pty and of the symlink that names its slave."""

    def __init__(self, link_path: str | os.PathLike[str]) -> None:
        self.link_path = Path(link_path)
        self.master_fd: int | None = None
        self._slave_fd: int | None = None
        self.slave_name: str | None = None

    @property
    def is_open(self) -> bool:
        return self.master_fd is not None

    def open(self) -> None:
        """Create the pty and point the link at it. Raises PortSetupError."""
        if self.is_open:
            return
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise PortSetupError(f"cannot create a pseudo-terminal: {exc}") from exc
        tty.setraw(slave)  # no echo, no line editing: bytes pass as on a USB serial port
        os.set_blocking(master, False)
        self.master_fd, self._slave_fd = master, slave
        self.slave_name = os.ttyname(slave)
        try:
            self.link_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.link_path.with_name(f".{self.link_path.name}.{os.getpid()}.tmp")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            tmp.symlink_to(self.slave_name)
            os.replace(tmp, self.link_path)  # atomic: a reader never sees a missing or half-made link
        except OSError as exc:
            self.close()
            raise PortSetupError(f"cannot create the port link {self.link_path}: {exc}") from exc

    def close(self) -> None:
        """Remove the link (if still ours) and close both ends."""
        if self.slave_name is not None:
            with contextlib.suppress(OSError):
                if os.readlink(self.link_path) == self.slave_name:
                    self.link_path.unlink()
        for fd in (self.master_fd, self._slave_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master_fd = self._slave_fd = None
        self.slave_name = None
