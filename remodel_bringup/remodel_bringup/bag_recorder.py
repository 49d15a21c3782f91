"""bag_recorder: every topic of the cell into one MCAP recording, as ``ros2 bag record -a -s mcap`` writes it.

rosbag2 is not on the pip route; this node writes the same file (remodel_common.bag): each topic's
messages as the CDR bytes DDS delivered, with the type's definition and the publishers' QoS, so
``ros2 bag info`` / ``ros2 bag play``, Foxglove and other MCAP readers open it. It looks for new
topics every ``discovery_period_s`` and subscribes to each once it has a publisher, with the QoS that
matches every publisher (reliable only if all are, transient-local only if all are: latched topics
then arrive even when published before the recorder started). Hidden topics (a name part starting
with ``_``: action feedback and status) are left out unless ``include_hidden_topics``, as rosbag2
does. ``max_image_rate_hz`` thins ``sensor_msgs/Image`` topics (each camera frame is about 1 MB); the
thinning is stated in the log and kept per topic. The file is finished when the node stops (Ctrl-C);
a recording that is cut off by a kill has no index and is not readable.
"""

from __future__ import annotations

import functools
import re
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from remodel_common.bag import BagWriter, QosOffer, message_type
from remodel_common.errors import BagError, ConfigurationError
from remodel_common.fast_lane import FastLane
from remodel_common.ros_cli import declare_config, param, param_specs, run_node

IMAGE_TYPE = "sensor_msgs/msg/Image"
SUBSCRIPTION_DEPTH = 100


@dataclass(frozen=True)
class BagRecorderConfig:
    """bag_recorder's parameters, typed (``bag_recorder --help`` lists them)."""

    output: str = param(
        "run.mcap", "The recording to write, an MCAP file (its folder is made; an old file is replaced)"
    )
    topics: tuple[str, ...] = param(("",), "Topics to record ([''] : every topic, as ros2 bag record -a)")
    exclude_regex: str = param("", "Topics whose name matches this regular expression are not recorded")
    include_hidden_topics: bool = param(False, "Record hidden topics too (a name part starting with _)")
    max_image_rate_hz: float = param(
        0.0, "At most this many sensor_msgs/Image messages a second on each topic (0: every one)", 0.0, 1000.0
    )
    discovery_period_s: float = param(0.5, "How often new topics are looked for, s", 0.05, 10.0)
    compression: str = param("zstd", "Compression of the file's chunks", choices=("zstd", "lz4", "none"))
    status_period_s: float = param(30.0, "How often what was recorded so far is logged, s (0: never)", 0.0, 3600.0)


PARAMS = param_specs(BagRecorderConfig)


def is_hidden(topic: str) -> bool:
    """A hidden topic (a name part starting with ``_``), as rclpy and rosbag2 define it."""
    return any(part.startswith("_") for part in topic.split("/") if part)


def _policy_name(policy: Any) -> str:
    return str(policy.name).lower()


class BagRecorderNode(Node):
    """Subscribes to every topic it finds (raw) and writes what arrives to one MCAP file."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("bag_recorder", **kwargs)
        self.config = declare_config(self, BagRecorderConfig)
        try:
            self.exclude = re.compile(self.config.exclude_regex) if self.config.exclude_regex else None
        except re.error as exc:
            raise ConfigurationError("exclude_regex", f"not a regular expression: {exc}") from exc
        self.wanted = {t for t in self.config.topics if t}
        if not self.config.output:
            raise ConfigurationError("output", "is empty; give the file to write, e.g. out/run.mcap")
        try:
            self.writer = BagWriter(Path(self.config.output), compression=self.config.compression)
        except BagError as exc:
            raise ConfigurationError("output", str(exc)) from exc
        self.subscribed: set[str] = set()
        self.lane = FastLane(self)
        self._write_lock = threading.Lock()  # the lane writes; destroy_node closes
        self.skipped: set[str] = set()  # told once why
        self.thinned = 0
        self._last_image_ns: dict[str, int] = {}
        self._image_period_ns = int(1e9 / self.config.max_image_rate_hz) if self.config.max_image_rate_hz > 0 else 0
        self.create_timer(self.config.discovery_period_s, self.discover)
        if self.config.status_period_s > 0:
            self.create_timer(self.config.status_period_s, self._log_status)
        self.get_logger().info(
            f"recording {'every topic' if not self.wanted else ', '.join(sorted(self.wanted))} to "
            f"{self.config.output} ({self.config.compression}"
            + (f"; images at most {self.config.max_image_rate_hz:g} Hz a topic" if self._image_period_ns else "")
            + ")"
        )
        self.discover()

    def _recordable(self, topic: str) -> bool:
        if self.wanted:
            return topic in self.wanted
        if is_hidden(topic) and not self.config.include_hidden_topics:
            return False
        return not (self.exclude is not None and self.exclude.search(topic))

    def _skip(self, topic: str, why: str) -> None:
        if topic not in self.skipped:
            self.skipped.add(topic)
            self.get_logger().warning(f"not recording {topic}: {why}")

    def discover(self) -> None:
        """Subscribe to each recordable topic not yet recorded that has a publisher."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or topic in self.skipped or not self._recordable(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f"it carries several types ({', '.join(types)})")
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: the QoS to match is not known yet
            self._subscribe(topic, types[0], publishers)

    def _subscribe(self, topic: str, type_name: str, publishers: list[Any]) -> None:
        try:
            message_class = message_type(type_name)
        except BagError as exc:
            self._skip(topic, str(exc))
            return
        offers = [
            QosOffer(
                _policy_name(p.qos_profile.reliability),
                _policy_name(p.qos_profile.durability),
                _policy_name(p.qos_profile.history),
                int(p.qos_profile.depth),
            )
            for p in publishers
        ]
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
        latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        try:
            # Under the lock: a channel record goes into the chunk the lane thread is writing messages to,
            # and two writers interleaving there corrupt it (a reader then misses that chunk's messages).
            with self._write_lock:
                self.writer.add_topic(topic, type_name, offers)
        except BagError as exc:
            self._skip(topic, str(exc))
            return
        thin = self._image_period_ns if type_name == IMAGE_TYPE else 0
        # Served by a thread of its own, away from the executor's per-message overhead (hundreds of
        # messages a second: the 500 Hz tactile topics).
        self.lane.add(message_class, topic, qos, functools.partial(self._on_message, topic, thin), raw=True)
        self.subscribed.add(topic)
        self.get_logger().debug(f"recording {topic} ({type_name})")

    def _on_message(self, topic: str, period_ns: int, data: bytes) -> None:
        stamp_ns = self.get_clock().now().nanoseconds
        if period_ns:
            last = self._last_image_ns.get(topic)
            if last is not None and stamp_ns - last < period_ns:
                self.thinned += 1
                return
            self._last_image_ns[topic] = stamp_ns
        with self._write_lock:
            if not self.writer.closed:
                self.writer.write(topic, stamp_ns, data)

    def _log_status(self) -> None:
        self.get_logger().info(
            f"{self.writer.message_count} messages on {len(self.subscribed)} topics so far "
            f"({self.writer.byte_count / 1e6:.1f} MB before compression)"
        )

    def destroy_node(self) -> None:
        """Finish the recording (its index and summary), then the node."""
        self.lane.stop()
        with self._write_lock:
            self.writer.close()
        size_mb = self.writer.path.stat().st_size / 1e6 if self.writer.path.exists() else 0.0
        thinned = f"; {self.thinned} camera frames left out by max_image_rate_hz" if self.thinned else ""
        line = (
            f"wrote {self.writer.message_count} messages on {len(self.subscribed)} topics to {self.writer.path} "
            f"({size_mb:.1f} MB){thinned}"
        )
        if self.context.ok():
            self.get_logger().info(line)
        else:  # Ctrl-C has shut the context down: /rosout is gone, the terminal and the log file are not
            print(f"[bag_recorder] {line}", file=sys.stderr, flush=True)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(BagRecorderNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "bag_recorder", argv)


if __name__ == "__main__":
    sys.exit(main())
