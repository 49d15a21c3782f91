"""Shared fixtures: DDS isolation, a private rclpy Context per test, spinning helpers, paths."""

from __future__ import annotations

import gc
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

# A DDS domain of this test run's own, limited to this machine, set before any
# rclpy import reads it (subprocesses inherit it).
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.ros_cli import spin_until as ros_spin_until

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture
def ros_context() -> Iterator[Context]:
    """A private Context: nothing a test creates leaks into another."""
    context = Context()
    rclpy.init(context=context)
    yield context
    # A node whose constructor raised (a test of a bad parameter) is never destroyed by the test: collect
    # it here, while its context is alive. Collected later, inside another test's allocation after this
    # context was shut down, its DDS participant's teardown once spun forever (Fast DDS set_listener).
    gc.collect()
    rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context: Context) -> Iterator[SingleThreadedExecutor]:
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    ex.shutdown(timeout_sec=1.0)


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin until ``condition`` holds or the timeout passes (no sleeps); return whether it held."""
    return ros_spin_until(executor, condition, timeout_s)


def set_parameters_through_service(
    executor: SingleThreadedExecutor, client_node: Node, node_name: str, **values: Any
) -> list[Any]:
    """Set parameters of ``node_name`` as `ros2 param set` does: a SetParameters request to its service.

    ``client_node`` (spun by ``executor``) sends it; returns the SetParametersResults, in order.
    """
    client = client_node.create_client(SetParameters, f"/{node_name}/set_parameters")
    try:
        assert spin_until(executor, client.service_is_ready, 10), f"/{node_name}/set_parameters never appeared"
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        future = client.call_async(request)
        assert spin_until(executor, future.done, 10)
        return list(future.result().results)
    finally:
        client_node.destroy_client(client)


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
