"""Shared fixtures: DDS isolation, a private rclpy Context per test, spinning helpers, paths."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

# A DDS domain of this test run's own, limited to this machine, set before any
# rclpy import reads it (subprocesses inherit it).
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from remodel_common.ros_cli import spin_until as ros_spin_until

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture
def ros_context() -> Iterator[Context]:
    """A private Context: nothing a test creates leaks into another."""
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context: Context) -> Iterator[SingleThreadedExecutor]:
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    ex.shutdown(timeout_sec=1.0)


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin until ``condition`` holds or the timeout passes (no sleeps); return whether it held."""
    return ros_spin_until(executor, condition, timeout_s)


@pytest.fixture
def port_dir(tmp_path: Path) -> Path:
    """A folder for virtual serial ports (symlinks to ptys)."""
    path = tmp_path / "dev"
    path.mkdir()
    return path


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is absent: this test reads the project's shared data")
    return SHARED
