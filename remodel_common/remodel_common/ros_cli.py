"""ROS-shell helpers shared by the suite's nodes: typed parameters, ``--help``, ``main()``.

A node's parameters are the fields of a frozen dataclass, each made with
:func:`param` (default, description, range, choices). :func:`declare_config`
declares them and returns the typed config; the node reads ``self.config``,
never a dict. A parameter is read-only (rclpy refuses a set, saying so) unless
it is declared ``writable=True``; then the node must pass ``on_change``, which
gets the new config after every accepted set and rebuilds what depends on it,
so that a set does what it says.

An empty string array cannot be passed to rclpy as an override (it is
re-typed as a byte array); ``['']`` stands for it, and empty strings are
dropped from every string-array parameter.

Each node lists its parameters once as :class:`ParamSpec` values. From that
list come the ``ParameterDescriptor`` (description, range, read-only), the
start-up validation (an invalid value stops the node with a message naming
the parameter), and a command line where ``--help`` prints every parameter
and ``--name value`` is a shortcut for ``--ros-args -p name:=value``.
"""

from __future__ import annotations

import argparse
import array
import contextlib
import dataclasses
import gc
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from .errors import ConfigurationError, RealtimeError, RemodelError
from .realtime import set_niceness, set_realtime_priority


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter of a node."""

    name: str
    default: bool | int | float | str | list[str] | list[float] | list[int]
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        desc = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.min_value is not None or self.max_value is not None:
            lo = self.min_value if self.min_value is not None else -1e300
            hi = self.max_value if self.max_value is not None else 1e300
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        if self.choices:
            desc.additional_constraints = f"one of: {', '.join(self.choices)}"
        return desc

    def check(self, value: Any) -> str | None:
        """Why ``value`` is invalid, or None. (rclpy itself enforces type and range.)"""
        if self.choices and value not in self.choices:
            return f"'{value}' is not one of {', '.join(self.choices)}"
        return None

    def help_line(self) -> str:
        rng = ""
        if self.min_value is not None or self.max_value is not None:
            lo = "" if self.min_value is None else self.min_value
            hi = "" if self.max_value is None else self.max_value
            rng = f" [{lo}..{hi}]"
        choices = f" {{{'|'.join(self.choices)}}}" if self.choices else ""
        return f"  {self.name} (default {self.default!r}){rng}{choices}\n      {self.description}"


ConfigT = TypeVar("ConfigT")


def param(
    default: bool | int | float | str | tuple[str, ...] | tuple[float, ...] | tuple[int, ...],
    description: str,
    min_value: float | None = None,
    max_value: float | None = None,
    choices: Sequence[str] = (),
    *,
    writable: bool = False,
) -> Any:
    """A field of a node's config dataclass: a declared parameter named as the field (arrays as tuples)."""
    meta = {
        "description": description,
        "min_value": min_value,
        "max_value": max_value,
        "choices": tuple(choices),
        "read_only": not writable,
    }
    return dataclasses.field(default=default, metadata={"param": meta})


def param_specs(config_type: type) -> list[ParamSpec]:
    """The ParamSpecs of a config dataclass's :func:`param` fields, in their order."""
    specs = []
    for f in dataclasses.fields(config_type):
        meta = f.metadata.get("param")
        if meta is None:
            continue
        default: Any = list(f.default) if isinstance(f.default, tuple) else f.default
        specs.append(ParamSpec(f.name, default, **meta))
    return specs


def _frozen(value: Any) -> Any:
    """Arrays as tuples: rclpy gives lists, or array.array for numbers set at run time."""
    return tuple(value) if isinstance(value, list | tuple | array.array) else value


def declare_config(
    node: Node, config_type: type[ConfigT], on_change: Callable[[ConfigT], None] | None = None
) -> ConfigT:
    """Declare the parameters of ``config_type`` on ``node`` and return their values as that config.

    After each accepted set of a writable parameter, ``on_change`` gets the new config. Raises
    ConfigurationError naming a bad value, and when a writable parameter has no ``on_change``.
    """
    specs = param_specs(config_type)
    values = declare_parameters(node, specs)
    config = config_type(**{name: _frozen(value) for name, value in values.items()})
    writable = {spec.name for spec in specs if not spec.read_only}
    if writable and on_change is None:
        raise ConfigurationError(sorted(writable)[0], "is writable but the node has no on_change to apply it")
    current = [config]

    def after_set(params: list[Parameter]) -> None:
        changed = {p.name: _frozen(_clean(p.value)) for p in params if p.name in writable}
        if changed and on_change is not None:
            current[0] = dataclasses.replace(current[0], **changed)  # type: ignore[type-var]
            on_change(current[0])

    node.add_post_set_parameters_callback(after_set)
    return config


def _clean(value: Any) -> Any:
    """Empty strings dropped from a string array: rclpy re-types an empty-list override as a byte
    array, so [''] stands for []."""
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return [v for v in value if v]
    return value


def realtime_priority_param() -> Any:
    """The ``realtime_priority`` field of the nodes that poll or fit at 500 Hz (read at start-up)."""
    return param(
        0,
        "SCHED_FIFO priority of this process's threads, 1 to 99 (needs rtprio rights); 0: the ordinary scheduler",
        0,
        99,
    )


def apply_realtime_priority(node: Node, priority: int) -> bool:
    """The ``realtime_priority`` parameter: SCHED_FIFO for every thread, or a warning saying how to allow it.

    A refusal does not stop the node: it runs as it would with 0, and says so.
    """
    return _apply_to_threads(
        node, lambda: set_realtime_priority(priority), f"realtime_priority {priority}", "using the ordinary scheduler",
        f"at SCHED_FIFO priority {priority}",
    )  # fmt: skip


def _apply_to_threads(node: Node, apply: Callable[[], int], what: str, fallback: str, done: str) -> bool:
    try:
        changed = apply()
    except RealtimeError as exc:
        node.get_logger().warning(f"{what} not applied, {fallback}: {exc}")
        return False
    if changed:
        node.get_logger().info(f"{changed} threads {done}")
    return True


def niceness_param() -> Any:
    """The ``niceness`` field of a node whose work can wait for the frame's path (read at start-up)."""
    return param(
        0,
        "nice value of this process's threads, 0 to 19 (needs no rights): a smaller share of the cores under "
        "the ordinary scheduler, so that the processes on the frame's path run first; 0: unchanged",
        0,
        19,
    )


def apply_niceness(node: Node, niceness: int) -> bool:
    """The ``niceness`` parameter, or a warning when the system refuses it (the node runs on unchanged)."""
    return _apply_to_threads(
        node, lambda: set_niceness(niceness), f"niceness {niceness}", "running unchanged", f"at nice value {niceness}"
    )


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter; return their values. Raises ConfigurationError naming a bad one."""
    values: dict[str, Any] = {}
    for spec in specs:
        # An empty list cannot tell rclpy its element type: declare string arrays by type.
        default: Any = Parameter.Type.STRING_ARRAY if spec.default == [] else spec.default
        try:
            param = node.declare_parameter(spec.name, default, spec.descriptor())
        except (InvalidParameterValueException, InvalidParameterTypeException, ParameterException) as exc:
            raise ConfigurationError(spec.name, str(exc)) from exc
        value = _clean([] if param.value is None and spec.default == [] else param.value)
        problem = spec.check(value)
        if problem:
            raise ConfigurationError(spec.name, problem)
        values[spec.name] = value
    by_name = {spec.name: spec for spec in specs}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            problem = spec.check(p.value) if spec else None
            if problem:
                return SetParametersResult(successful=False, reason=f"{p.name}: {problem}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def parse_command_line(argv: Sequence[str], specs: Sequence[ParamSpec], prog: str, description: str) -> list[Parameter]:
    """Parse ``--name value`` options (and ``--help``) into parameter overrides; ROS arguments are left to rclpy."""
    epilog = "parameters (also settable as --ros-args -p name:=value):\n" + "\n".join(s.help_line() for s in specs)
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        usage=f"{prog} [--help] [--PARAMETER VALUE ...] [--ros-args ...]",
    )
    for spec in specs:
        flag = "--" + spec.name.replace("_", "-")
        kwargs: dict[str, Any] = {"dest": spec.name, "default": None, "help": argparse.SUPPRESS}
        if isinstance(spec.default, bool):
            kwargs["type"] = parse_bool
        elif isinstance(spec.default, list):
            kwargs["nargs"] = "*"
            kwargs["type"] = type(spec.default[0]) if spec.default else str
        else:
            kwargs["type"] = type(spec.default)
        parser.add_argument(flag, **kwargs)
    args = parser.parse_args(list(remove_ros_args(list(argv)))[1:])
    overrides = []
    for spec in specs:
        value = getattr(args, spec.name)
        if value is None:
            continue
        if isinstance(spec.default, list):
            # Name the array type: rclpy would type an empty list as a byte array.
            element = type(spec.default[0]) if spec.default else str
            if not value and element is str:
                value = [""]  # an empty override must still be typed: see declare_parameters
            array_type = {
                str: Parameter.Type.STRING_ARRAY,
                float: Parameter.Type.DOUBLE_ARRAY,
                int: Parameter.Type.INTEGER_ARRAY,
                bool: Parameter.Type.BOOL_ARRAY,
            }[element]
            overrides.append(Parameter(spec.name, array_type, list(value)))
        else:
            overrides.append(Parameter(spec.name, value=value))
    return overrides


def parse_bool(text: str) -> bool:
    """A command-line or launch-argument boolean: true/false, yes/no, on/off, 1/0."""
    lowered = str(text).lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"'{text}' is not true or false")


class BackgroundSpinner:
    """Spin an executor in a thread (for tools whose main thread draws or waits); join before destroying nodes."""

    def __init__(self, executor: rclpy.executors.Executor) -> None:
        self.executor = executor
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="ros spinner", daemon=True)

    def _spin(self) -> None:
        with contextlib.suppress(ExternalShutdownException, KeyboardInterrupt):
            while not self._stop.is_set() and self.executor.context.ok():
                self.executor.spin_once(timeout_sec=0.05)

    def __enter__(self) -> BackgroundSpinner:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)  # a node must not be destroyed under a spinning executor
        self.executor.shutdown(timeout_sec=1.0)


def spin_until(executor: rclpy.executors.Executor, condition: Callable[[], bool], timeout_s: float) -> bool:
    """Spin ``executor`` in this thread until ``condition`` holds or ``timeout_s`` passes; return whether it held.

    Use this rather than a spinner thread where this thread also sends requests: rclpy's action client
    drops a goal response that its executor thread takes before the sending thread has filed the request.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.02)
    return bool(condition())


def wait_until(condition: Callable[[], bool], timeout_s: float, period_s: float = 0.02) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` passes; return its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period_s)
    return bool(condition())


def run_node(
    factory: Callable[..., Node],
    specs: Sequence[ParamSpec],
    description: str,
    argv: Sequence[str] | None = None,
    errors: tuple[type[BaseException], ...] = (RemodelError,),
) -> int:
    """The Jazzy ``main()``: parse, init, spin until Ctrl-C or shutdown.

    An error of the suite (any RemodelError, or what ``errors`` names) is printed and gives exit code 1.
    """
    argv = list(sys.argv if argv is None else argv)
    prog = argv[0].rsplit("/", 1)[-1] if argv else "node"
    overrides = parse_command_line(argv, specs, prog, description)
    rclpy.init(args=argv)
    node: Node | None = None
    code = 0
    try:
        node = factory(parameter_overrides=overrides)
        # Everything built so far lives as long as the process: keep it out of the
        # collector, whose full passes over it took 10 to 20 ms (a 500 Hz frame is 2 ms).
        gc.freeze()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # A callback that was publishing when SIGINT/SIGTERM shut the context down.
        if node is None or node.context.ok():
            raise
    except errors as exc:
        print(f"[{prog}] error: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
