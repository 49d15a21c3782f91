"""tactile_replay: play a recording's tactile topics back, so the estimators run again on yesterday's grasps.

    tactile_replay BAG [--rate 1.0] [--topics T ...] [--estimates OUT.csv --calibration-file CAL.json]

Reads an MCAP recording (``grasp_demo``'s ``run.mcap``, a ``bag_recorder`` file, or a rosbag2 MCAP
bag from a real cell) and publishes its tactile topics (``TactileData_*``, raw and offset-removed)
and the gripper's state (``gripper/state``, which gives the wire's diameter while the fingers hold
it) as they were recorded: the same bytes, at the recorded pace (``--rate`` scales it), header stamps
unchanged. What the estimators published in the recording (``first_order_params_*``,
``wire_estimate_*`` ...) is not replayed: a wire_params_node and a plotter running beside this
tool compute and draw it anew, from the replayed frames, with today's code and calibration::

    wire_params_node --calibration_file CAL.json &   # or ros2 run remodel_tactile wire_params_node ...
    plotter &
    tactile_replay out/run.mcap

With ``--estimates OUT.csv`` this tool runs a wire_params_node of its own (``--calibration-file``)
and writes one row per estimate it publishes, beside the estimate the recording holds for the same
frame (matched by header stamp), and prints how far apart they are.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from remodel_common.bag import BagMessage, TopicRecord, bag_topics, message_type, read_bag
from remodel_common.errors import BagError, RemodelError
from remodel_common.ros_cli import BackgroundSpinner, wait_until
from remodel_common.topics import parse_tactile_topic, wire_estimate_topic

from remodel_msgs.msg import WireEstimate

from .errors import ReplayError

GRIPPER_STATE_TOPIC = "/gripper/state"
ESTIMATE_COLUMNS = (
    "stamp_ns", "finger_id", "in_contact", "offset_mm", "angle_rad", "offset_std_mm", "angle_std_rad",
    "diameter_mm", "recorded_offset_mm", "recorded_angle_rad",
)  # fmt: skip


def replayed_topics(topics: dict[str, TopicRecord], wanted: Sequence[str] = ()) -> list[TopicRecord]:
    """The recording's topics to play: ``wanted`` (each must be there), else its tactile ones and the gripper's."""
    if wanted:
        names = ["/" + w.lstrip("/") for w in wanted]
        missing = [n for n in names if n not in topics]
        if missing:
            raise ReplayError(f"the recording has no topic {', '.join(missing)}; it has {', '.join(sorted(topics))}")
        return [topics[n] for n in names]
    chosen = [t for name, t in sorted(topics.items()) if parse_tactile_topic(name) is not None]
    if not chosen:
        raise ReplayError(f"the recording has no tactile topic (TactileData_*); it has {', '.join(sorted(topics))}")
    if GRIPPER_STATE_TOPIC in topics:
        chosen.append(topics[GRIPPER_STATE_TOPIC])
    return chosen


def due_s(stamp_ns: int, first_ns: int, rate: float) -> float:
    """Seconds after the replay's start at which a message recorded at ``stamp_ns`` is published."""
    return (stamp_ns - first_ns) * 1e-9 / rate


def _message_class(type_name: str) -> Any:
    try:
        return message_type(type_name)
    except BagError as exc:
        raise ReplayError(f"cannot replay: {exc}") from exc


@dataclass
class ReplayReport:
    """What a replay published, per topic."""

    published: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0


class ReplayNode(Node):
    """One publisher per replayed topic, with the recorded durability (reliable, so any subscriber matches)."""

    def __init__(self, topics: Sequence[TopicRecord], **kwargs: Any) -> None:
        super().__init__("tactile_replay", **kwargs)
        self.publishers_by_topic = {}
        for record in topics:
            qos = QoSProfile(
                depth=100,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if record.latched else DurabilityPolicy.VOLATILE,
            )
            self.publishers_by_topic[record.topic] = self.create_publisher(
                _message_class(record.type_name), record.topic, qos
            )

    def subscribers_matched(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in self.publishers_by_topic.values())

    def play(
        self, messages: Sequence[BagMessage] | Any, rate: float, stop: threading.Event | None = None
    ) -> ReplayReport:
        """Publish ``messages`` (in time order) at the recorded pace times ``rate``, from this thread."""
        report = ReplayReport({topic: 0 for topic in self.publishers_by_topic})
        start = time.monotonic()
        first_ns: int | None = None
        for message in messages:
            if stop is not None and stop.is_set():
                break
            first_ns = message.stamp_ns if first_ns is None else first_ns
            wait_s = start + due_s(message.stamp_ns, first_ns, rate) - time.monotonic()
            if wait_s > 0:
                time.sleep(wait_s)
            self.publishers_by_topic[message.topic].publish(message.data)
            report.published[message.topic] += 1
        report.seconds = time.monotonic() - start
        return report


@dataclass
class EstimateRow:
    stamp_ns: int
    finger_id: str
    in_contact: bool
    offset_mm: float
    angle_rad: float
    offset_std_mm: float
    angle_std_rad: float
    diameter_mm: float
    recorded_offset_mm: float = math.nan
    recorded_angle_rad: float = math.nan


def _stamp_ns(msg: WireEstimate) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _row(msg: WireEstimate) -> EstimateRow:
    return EstimateRow(
        _stamp_ns(msg), msg.finger_id, bool(msg.in_contact), float(msg.offset_mm), float(msg.angle_rad),
        float(msg.offset_std_mm), float(msg.angle_std_rad), float(msg.diameter_mm),
    )  # fmt: skip


def recorded_estimates(bag: Path, topics: dict[str, TopicRecord]) -> dict[tuple[str, int], WireEstimate]:
    """The recording's own wire estimates, by (finger, header stamp in ns)."""
    names = [name for name, t in topics.items() if t.type_name == "remodel_msgs/msg/WireEstimate"]
    found: dict[tuple[str, int], WireEstimate] = {}
    for message in read_bag(bag, names):
        msg = deserialize_message(message.data, WireEstimate)
        found[(msg.finger_id, _stamp_ns(msg))] = msg
    return found


def write_estimates(path: Path, rows: Sequence[EstimateRow]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(ESTIMATE_COLUMNS)
        for r in rows:
            writer.writerow([
                r.stamp_ns, r.finger_id, int(r.in_contact), r.offset_mm, r.angle_rad, r.offset_std_mm,
                r.angle_std_rad, r.diameter_mm, r.recorded_offset_mm, r.recorded_angle_rad,
            ])  # fmt: skip


def replay(
    bag: Path,
    rate: float = 1.0,
    topics: Sequence[str] = (),
    estimates: Path | None = None,
    calibration_file: str = "",
    wait_for_subscribers_s: float = 2.0,
) -> tuple[ReplayReport, list[EstimateRow]]:
    """Play ``bag``'s tactile topics; with ``estimates``, through an own wire_params_node, whose rows it returns."""
    if not rate > 0:
        raise ReplayError(f"--rate must be above 0 (got {rate})")
    contents = bag_topics(bag)
    chosen = replayed_topics(contents, topics)
    names = [t.topic for t in chosen]
    total = sum(t.count for t in chosen)
    print(f"[tactile_replay] {bag}: {total} messages on {', '.join(names)} at {rate:g}x", flush=True)
    context = Context()
    rclpy.init(context=context)
    rows: list[EstimateRow] = []
    nodes: list[Node] = []
    try:
        player = ReplayNode(chosen, context=context)
        nodes.append(player)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(player)
        if estimates is not None:
            # The estimator of the live cell, in this process (imported here: it is the heavy part).
            from .wire_params_node import WireParamsNode

            estimator = WireParamsNode(
                context=context,
                parameter_overrides=[Parameter("calibration_file", value=calibration_file),
                                     Parameter("discovery_period_s", value=0.1)],
            )  # fmt: skip
            nodes.append(estimator)
            listener = Node("tactile_replay_estimates", context=context)
            nodes.append(listener)
            lock = threading.Lock()

            def keep(msg: WireEstimate) -> None:
                with lock:
                    rows.append(_row(msg))

            fingers = {parsed[1] for n in names if (parsed := parse_tactile_topic(n)) is not None}
            for finger_id in sorted(fingers):
                listener.create_subscription(WireEstimate, wire_estimate_topic(finger_id), keep, 1000)
            executor.add_node(estimator)
            executor.add_node(listener)
        with BackgroundSpinner(executor):
            if not wait_until(player.subscribers_matched, wait_for_subscribers_s):
                print(f"[tactile_replay] not every topic has a subscriber after {wait_for_subscribers_s:g} s; "
                      "playing anyway", flush=True)  # fmt: skip
            if estimates is not None:
                time.sleep(0.3)  # the estimator's own subscriptions (its fast lane) match after discovery
            report = player.play(read_bag(bag, names), rate)
            time.sleep(0.5)  # the last frames' estimates
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    print(
        f"[tactile_replay] published {sum(report.published.values())} messages in {report.seconds:.1f} s",
        flush=True,
    )
    if estimates is not None:
        with_recorded = recorded_estimates(bag, contents)
        rows.sort(key=lambda r: r.stamp_ns)
        differences = []
        for row in rows:
            old = with_recorded.get((row.finger_id, row.stamp_ns))
            if old is not None:
                row.recorded_offset_mm, row.recorded_angle_rad = float(old.offset_mm), float(old.angle_rad)
                if row.in_contact and old.in_contact:
                    differences.append(abs(row.offset_mm - old.offset_mm))
        write_estimates(estimates, rows)
        matched = sum(1 for r in rows if math.isfinite(r.recorded_offset_mm))
        tail = (f"; largest offset difference {max(differences):.4f} mm over {len(differences)} frames in contact"
                if differences else "")  # fmt: skip
        print(f"[tactile_replay] wrote {len(rows)} estimates to {estimates} ({matched} beside the recorded "
              f"one{tail})", flush=True)  # fmt: skip
    return report, rows


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tactile_replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="the MCAP recording (run.mcap)")
    parser.add_argument("--rate", type=float, default=1.0, help="replay speed, times the recorded pace (default 1)")
    parser.add_argument(
        "--topics", nargs="+", default=(), help="topics to play (default: the tactile ones and gripper/state)"
    )
    parser.add_argument("--estimates", type=Path, help="run a wire_params_node here and write its estimates (CSV)")
    parser.add_argument("--calibration-file", default="", help="the calibration for --estimates (tactile_calibrate)")
    parser.add_argument(
        "--wait-for-subscribers-s", type=float, default=2.0, help="wait this long for subscribers first (default 2)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.estimates is None and args.calibration_file:
        print("[tactile_replay] error: --calibration-file goes with --estimates", file=sys.stderr)
        return 2
    try:
        replay(args.bag, args.rate, args.topics, args.estimates, args.calibration_file, args.wait_for_subscribers_s)
    except (RemodelError, KeyboardInterrupt) as exc:
        print(f"[tactile_replay] error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
