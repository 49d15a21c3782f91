"""plotter: the tactile map with the wire fit and centroids (deliverable, Section 3.4).

Finds the fingers that read_sensor_node is publishing; asks which one when
there are several (or takes ``--finger``). If Algorithm 1's fit of that finger is
published (by wire_params_node, or by read_sensor_node with ``fit_algorithm_1``) it
offers map / map + line / map + parabola (or takes ``--mode``), else it shows the map
alone. Live in a window, or headless with ``--output``: a .png is one frame, a .gif an
animation of ``--frames`` frames. With the simulator, ``--truth`` draws the true wire over
the estimate.

Examples::

    plotter                                   # ask, then plot live
    plotter --finger F001 --mode line --output map.png --truth
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.utilities import remove_ros_args
from remodel_common.errors import ConfigurationError, RemodelError
from remodel_common.ros_cli import BackgroundSpinner, wait_until
from remodel_common.topics import (
    centroids_topic,
    first_order_topic,
    parse_tactile_topic,
    second_order_topic,
    wire_estimate_topic,
)

from remodel_msgs.msg import (
    Centroids,
    FirstOrderParams,
    SecondOrderParams,
    TactileSensorData,
    WireContact,
    WireEstimate,
)

from .errors import FingerSelectionError, NoFingerFoundError
from .plotting import LINE, MAP, MODES, PARABOLA, ShapeOverlay, TrueWire, draw_tactile_map


@dataclass
class Latest:
    """The newest message of each kind for the chosen finger (written by the executor thread)."""

    tactile: TactileSensorData | None = None
    first: FirstOrderParams | None = None
    second: SecondOrderParams | None = None
    centroids: Centroids | None = None
    estimate: WireEstimate | None = None
    truth: WireContact | None = None
    frames: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


class PlotterNode(Node):
    """Discovery and subscriptions of the plotter; drawing happens in the caller's thread."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("tactile_plotter", **kwargs)  # type: ignore[arg-type]
        self.latest = Latest()

    def tactile_topics(self) -> dict[str, str]:
        """{finger label 'FXXX' or 'port:FXXX' -> offset-removed topic} of every publishing finger."""
        found: dict[str, str] = {}
        for name, types in self.get_topic_names_and_types():
            parsed = parse_tactile_topic(name)
            if parsed is None or parsed[2] or "remodel_msgs/msg/TactileSensorData" not in types:
                continue
            if self.count_publishers(name) > 0:
                found[f"{parsed[0]}:{parsed[1]}"] = name
        return found

    def has_wire_params(self, finger_id: str) -> bool:
        topic = "/" + first_order_topic(finger_id)
        return self.count_publishers(topic) > 0

    def follow(self, finger_id: str, topic: str, with_truth: bool) -> None:
        latest = self.latest

        def keep(attr: str):  # type: ignore[no-untyped-def]
            def callback(msg: object) -> None:
                with latest.lock:
                    setattr(latest, attr, msg)
                    if attr == "tactile":
                        latest.frames += 1

            return callback

        self.create_subscription(TactileSensorData, topic, keep("tactile"), qos_profile_sensor_data)
        self.create_subscription(FirstOrderParams, first_order_topic(finger_id), keep("first"), 10)
        self.create_subscription(SecondOrderParams, second_order_topic(finger_id), keep("second"), 10)
        self.create_subscription(Centroids, centroids_topic(finger_id), keep("centroids"), 10)
        self.create_subscription(WireEstimate, wire_estimate_topic(finger_id), keep("estimate"), 10)
        if with_truth:

            def on_truth(msg: WireContact) -> None:
                if msg.finger_id in ("", finger_id):
                    with latest.lock:
                        latest.truth = msg

            self.create_subscription(WireContact, "sim/tactile_truth", on_truth, 10)


def choose_finger(found: dict[str, str], wanted: str, interactive: bool) -> tuple[str, str]:
    """(finger_id, topic) from the discovered ones. Raises FingerSelectionError / NoFingerFoundError."""
    if not found:
        raise NoFingerFoundError("no tactile finger is publishing: start read_sensor_node (and check ROS_DOMAIN_ID)")
    labels = sorted(found)
    if wanted:
        matches = [label for label in labels if wanted in (label, label.split(":")[-1])]
        if len(matches) != 1:
            raise FingerSelectionError(f"--finger {wanted}: matches {matches or 'nothing'}", labels)
        label = matches[0]
    elif len(labels) == 1:
        label = labels[0]
    elif interactive:
        for k, label in enumerate(labels, start=1):
            print(f"  {k}. {label}")
        label = labels[_ask_number("Which finger? ", len(labels)) - 1]
    else:
        listing = "\n".join(f"  {label}" for label in labels)
        raise FingerSelectionError(f"several fingers are publishing:\n{listing}\nchoose one with --finger FXXX", labels)
    return label.split(":")[-1], found[label]


def choose_mode(wanted: str, wire_params: bool, interactive: bool) -> str:
    """The deliverable's three options when Algorithm 1's fit is published; the map alone otherwise."""
    if not wire_params:
        if wanted not in ("", MAP):
            print(
                f"nothing publishes Algorithm 1's fit of this finger (wire_params_node, or read_sensor_node with "
                f"fit_algorithm_1): showing the map, not '{wanted}'"
            )
        return MAP
    if wanted:
        return wanted
    if interactive:
        print("  1. tactile map\n  2. tactile map + straight line\n  3. tactile map + parabola")
        return (MAP, LINE, PARABOLA)[_ask_number("What to show? ", 3) - 1]
    return LINE


def _ask_number(prompt: str, count: int) -> int:
    while True:
        answer = input(prompt).strip()
        if answer.isdigit() and 1 <= int(answer) <= count:
            return int(answer)
        print(f"Please answer with a number from 1 to {count}.")


def overlay_of(latest: Latest, mode: str) -> ShapeOverlay | None:
    """The fit to draw for ``mode`` from the newest messages."""
    params = latest.first if mode == LINE else latest.second if mode == PARABOLA else None
    if params is None:
        return None
    cents = latest.centroids
    common = {
        "in_contact": params.in_contact,
        "main_direction": params.main_direction,
        "centroid_x_mm": tuple(cents.x_mm) if cents else (),
        "centroid_y_mm": tuple(cents.y_mm) if cents else (),
    }
    if mode == LINE:
        return ShapeOverlay(m=params.m, n=params.n, **common)
    return ShapeOverlay(a=params.a, b=params.b, c=params.c, **common)


def draw_latest(ax: object, latest: Latest, finger_id: str, mode: str, full_scale_v: float) -> bool:
    """Draw the newest frame; False when none has arrived yet."""
    with latest.lock:
        tactile, truth, estimate = latest.tactile, latest.truth, latest.estimate
        overlay = overlay_of(latest, mode)
    if tactile is None:
        return False
    true_wire = (
        TrueWire(truth.offset_mm, truth.angle_rad, truth.curvature_per_mm) if truth and truth.in_contact else None
    )
    refined = TrueWire(estimate.offset_mm, estimate.angle_rad) if estimate and estimate.in_contact else None
    title = f"{finger_id} on {tactile.port}: {mode}"
    if truth is not None and truth.in_contact:
        title += (
            f"\nwire {truth.diameter_mm:.1f} mm, true offset {truth.offset_mm:+.2f} mm, "
            f"angle {truth.angle_rad:+.3f} rad"
        )
    draw_tactile_map(
        ax,
        np.asarray(tactile.voltages),
        mode=mode,
        overlay=overlay,
        truth=true_wire,
        refined=refined if mode != MAP else None,
        full_scale_v=full_scale_v,
        title=title,
    )
    return True


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="plotter",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="ROS arguments go after --ros-args (e.g. --ros-args -r __ns:=/left).",
    )
    parser.add_argument("--finger", default="", help="finger ID (F001) or port:ID label; asked when several")
    parser.add_argument("--mode", default="", choices=("", *MODES), help="what to draw; asked when not given")
    parser.add_argument(
        "--output", default="", help="write a .png (one frame) or a .gif (animation) instead of a window"
    )
    parser.add_argument("--frames", type=int, default=40, help="frames of a .gif (default 40)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the window or .gif (default 10)")
    parser.add_argument("--truth", action="store_true", help="draw the simulator's true wire (sim/tactile_truth)")
    parser.add_argument(
        "--full-scale", type=float, default=1.0, help="voltage that gives the largest dot (default 1 V)"
    )
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for topics and data (default 10)")
    parser.add_argument("--no-input", action="store_true", help="never ask on the terminal")
    args = parser.parse_args(list(remove_ros_args(argv))[1:])
    if args.frames < 1 or args.fps <= 0 or args.timeout <= 0:
        parser.error("--frames, --fps and --timeout must be positive")
    if args.output and not args.output.lower().endswith((".png", ".gif")):
        parser.error("--output must end in .png or .gif")
    return args


def run_plotter(args: argparse.Namespace, context: Context) -> str:
    """Discover, choose, then draw. Returns what was written (or 'window'). Raises TactileError."""
    interactive = not args.no_input and sys.stdin.isatty()
    node = PlotterNode(context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        with BackgroundSpinner(executor):
            return _choose_and_draw(args, node, interactive)
    finally:
        node.destroy_node()


def _choose_and_draw(args: argparse.Namespace, node: PlotterNode, interactive: bool) -> str:
    wait_until(lambda: bool(node.tactile_topics()), args.timeout)
    finger_id, topic = choose_finger(node.tactile_topics(), args.finger, interactive)
    wait_until(lambda: node.has_wire_params(finger_id), min(args.timeout, 2.0))
    mode = choose_mode(args.mode, node.has_wire_params(finger_id), interactive)
    node.follow(finger_id, topic, args.truth)
    latest = node.latest

    def has_data() -> bool:
        fit_ready = mode == MAP or (latest.first is not None and latest.second is not None)
        return latest.tactile is not None and fit_ready and (not args.truth or latest.truth is not None)

    if not wait_until(has_data, args.timeout):
        raise NoFingerFoundError(f"no data on {topic} (and its fit) within {args.timeout} s")
    return _draw(args, node.latest, finger_id, mode)


def _draw(args: argparse.Namespace, latest: Latest, finger_id: str, mode: str) -> str:
    import matplotlib

    if args.output:
        matplotlib.use("Agg")
    elif not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ConfigurationError("--output", "no display to open a window on: write to a file with --output FILE.png")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    if args.output.lower().endswith(".png"):
        draw_latest(ax, latest, finger_id, mode, args.full_scale)
        fig.savefig(args.output, dpi=110, bbox_inches="tight")
        plt.close(fig)
        return str(args.output)
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.artist import Artist

    period = 1.0 / args.fps
    last = [time.monotonic()]

    def update(_frame: int) -> list[Artist]:
        # Follow real time: a saved animation is otherwise drawn as fast as matplotlib can.
        wait = last[0] + period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        last[0] = time.monotonic()
        draw_latest(ax, latest, finger_id, mode, args.full_scale)
        return []

    if args.output:
        anim = FuncAnimation(fig, update, frames=args.frames, interval=1000 / args.fps, blit=False)
        anim.save(args.output, writer=PillowWriter(fps=args.fps))
        plt.close(fig)
        return str(args.output)
    anim = FuncAnimation(fig, update, interval=1000 / args.fps, blit=False, cache_frame_data=False)
    plt.show()
    return "window"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    args = parse_args(argv)
    context = Context()
    rclpy.init(args=argv, context=context)
    try:
        written = run_plotter(args, context)
        if written != "window":
            print(f"wrote {written}")
        return 0
    except KeyboardInterrupt:
        return 0
    except RemodelError as exc:
        print(f"[plotter] error: {exc}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    sys.exit(main())
