"""read_sensor_node: find tactile fingers on serial ports, poll them, publish their voltages.

Publishes, for every chosen finger on port /dev/ttyUSBX with ID FXXX
(deliverable, Section 3.2):

* ``TactileData_dev_ttyUSBX_FXXX_raw``: raw cell voltages (volts);
* ``TactileData_dev_ttyUSBX_FXXX``: the same minus the per-cell offset, the
  mean of the first ``offset_samples`` samples (published once it is known);
* ``/diagnostics``: per port (hardware_id the port) its link's counters: bad frames,
  stale and error replies, reconnects; per finger (hardware_id port:ID) its rate, lost
  replies and gaps in its sample index;
* with ``fit_algorithm_1``, also Algorithm 1's ``first_order_params_FXXX``,
  ``second_order_params_FXXX`` and ``centroids_FXXX``, fitted in the polling thread
  (the "fused" mode: one DDS hop fewer to the line; wire_params_node then runs with
  ``publish_algorithm_1: false``);
* with ``fit_wire_estimate``, also the calibrated ``wire_estimate_FXXX`` (the parameters of
  wire_params_node's estimate: ``estimator``, ``calibration_file``, ``gripper_state_topic`` ...), fitted
  in the polling thread after every finger's line is out, so the 500 Hz frames never leave this
  process; wire_params_node is then not needed (or runs with ``refined: false``).

Service ``~/zero_offset`` (std_srvs/Trigger) re-computes every offset.
Each port is polled from its own thread, so the executor stays free for
parameters, services and timers.

A lifecycle node (remodel_common.lifecycle): ``configure`` scans the ports and identifies the
fingers (the topics appear), ``activate`` starts polling, ``deactivate`` stops it, ``cleanup``
closes the ports and removes the topics. With ``managed:=true`` it waits for a lifecycle manager
(``ros2 lifecycle set /read_sensor_node configure``); by default it does both steps itself at
start-up.
"""

from __future__ import annotations

import array
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy._rclpy_pybind11 import RCLError
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from remodel_common.errors import ConfigurationError, RemodelError, SerialLinkError
from remodel_common.lifecycle import ManagedDriver, managed_param
from remodel_common.ros_cli import (
    apply_realtime_priority,
    declare_config,
    param,
    param_specs,
    realtime_priority_param,
    run_node,
)
from remodel_common.serial_transport import open_serial_port
from remodel_common.topics import tactile_topic
from std_srvs.srv import Trigger

from remodel_msgs.msg import TactileSensorData

from . import protocol as proto
from .algorithm1_topics import Algorithm1Topics
from .errors import LinkError, NoFingerFoundError, TactileError
from .layout import PadLayout
from .link import FRAMED, FoundFinger, TactileLink, candidate_ports, link_capacity_hz, scan_ports, select_fingers
from .offset import OffsetEstimator
from .wire_estimate_topic import WireEstimateConfig, WireEstimates, WireEstimateTopic
from .wire_fit import SeedWireEstimator, WireFit

GIL_SWITCH_INTERVAL_S = 0.0005


@dataclass(frozen=True)
class _ReadSensorOwnConfig:
    """read_sensor_node's own parameters (see ReadSensorConfig)."""

    port_patterns: tuple[str, ...] = param(
        ("/dev/ttyUSB*", "/dev/ttyACM*"), "Glob patterns of the serial ports to scan for tactile fingers"
    )
    ports: tuple[str, ...] = param(
        (), "Ports to probe before the patterns, e.g. ['/dev/ttyUSB0'] or a simulator's port"
    )
    fingers: tuple[str, ...] = param(
        (),
        "Fingers to poll: IDs (F001), port:ID labels, or ['all']; empty: the only one found, else ask",
    )
    baudrate: int = param(1000000, "Serial baud rate of the fingers", 9600, 4000000)
    rate_hz: float = param(500.0, "Polling rate of every finger, Hz", 1.0, 2000.0)
    offset_samples: int = param(50, "Samples averaged into the per-cell offset", 1, 1000000)
    reply_timeout_ms: float = param(20.0, "Wait for a finger's reply before counting it lost, ms", 0.2, 1000.0)
    identify_timeout_ms: float = param(
        100.0, "Wait for an answer to the identify request on each port, ms", 5.0, 10000.0
    )
    reconnect_period_s: float = param(0.5, "Retry period while a port is unplugged, s", 0.05, 60.0)
    legacy_finger_id: str = param("F000", "ID given to a legacy finger, which reports none (4 characters)")
    protocol: str = param(
        "auto",
        "Link protocol: auto (framed if the board answers IDENTIFY, legacy only after 3 clean legacy replies "
        "with no framed byte seen), framed, or legacy (trust a legacy finger at once)",
        choices=("auto", "framed", "legacy"),
    )
    legacy_max_step_counts: int = param(
        200,
        "Legacy mode: a frame in which a cell jumps more than this from the last one is held one poll and "
        "dropped unless the next frame confirms it (a flipped high bit), counts",
        16,
        4095,
    )
    startup_scans: int = param(
        3, "Scans of the ports at start-up before giving up on a wanted finger (reconnect_period_s apart)", 1, 100
    )
    frame_id_prefix: str = param("finger_", "header.frame_id is this prefix plus the finger ID")
    diagnostics_period_s: float = param(1.0, "Period of the /diagnostics report, s", 0.05, 60.0)
    fit_algorithm_1: bool = param(
        False,
        "Also fit Algorithm 1 here and publish first_order_params, second_order_params and centroids of each "
        "finger, one DDS hop sooner (run wire_params_node with publish_algorithm_1 false beside it)",
    )
    fit_wire_estimate: bool = param(
        False,
        "Also publish the calibrated wire_estimate_FXXX of each finger, fitted here (the estimator and "
        "calibration_file parameters say how); run wire_params_node with refined false beside it, or not at all",
    )
    contact_threshold_v: float = param(
        0.05,
        "With fit_algorithm_1 or fit_wire_estimate: no contact when every offset-removed voltage is below this, V",
        0.0001,
        3.3,
    )
    interactive: bool = param(
        True,
        "Ask on the terminal which fingers to use when several are found (only when stdin is a terminal)",
    )
    realtime_priority: int = realtime_priority_param()
    managed: bool = managed_param()


# The bases in this order put this node's own parameters first (a dataclass takes its fields from the
# bases in reverse MRO), the calibrated estimate's after them: --help and docs/parameters.md read so.
@dataclass(frozen=True)
class ReadSensorConfig(WireEstimateConfig, _ReadSensorOwnConfig):
    """read_sensor_node's parameters, typed (``read_sensor_node --help`` lists them): its own, then the calibrated
    estimate's (WireEstimateConfig: estimator, calibration_file, the gripper's topic ...)."""


PARAMS = param_specs(ReadSensorConfig)

MAX_BACKLOG = 25  # polling periods the loop may catch up after a late reply

# No QoS-event handlers on the 500 Hz publishers: rclpy re-adds each one to the wait set
# on every wait of the executor, a cost paid per frame.
QUIET = PublisherEventCallbacks(use_default_callbacks=False)
TACTILE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def ask_on_terminal(found: Sequence[FoundFinger]) -> list[FoundFinger]:
    """The deliverable's 'asks the user to choose': a numbered list on stdin/stdout."""
    print("Tactile fingers found:")
    for k, finger in enumerate(found, start=1):
        print(f"  {k}. {finger.label} ({finger.mode}, {finger.info.rows}x{finger.info.cols})")
    while True:
        answer = input("Choose fingers (numbers separated by commas, or 'a' for all): ").strip().lower()
        if answer in ("a", "all"):
            return list(found)
        try:
            picks = [int(tok) for tok in answer.replace(" ", "").split(",") if tok]
        except ValueError:
            picks = []
        if picks and all(1 <= k <= len(found) for k in picks):
            return [found[k - 1] for k in dict.fromkeys(picks)]
        print(f"Please answer with numbers from 1 to {len(found)}, or 'a'.")


class _FingerChannel:
    """Publishers, offset and counters of one finger."""

    def __init__(
        self,
        node: Node,
        finger: FoundFinger,
        offset_samples: int,
        frame_id: str,
        fit_threshold_v: float | None = None,
        wire_estimates: WireEstimates | None = None,
    ) -> None:
        """``fit_threshold_v``: fit Algorithm 1 on every offset-removed frame with this contact threshold
        and publish its topics (None: leave that to wire_params_node). ``wire_estimates``: publish the
        calibrated estimate too (Algorithm 1 is then fitted for its seed, and published only with a
        ``fit_threshold_v``)."""
        self.finger = finger
        self.frame_id = frame_id
        self.fit: SeedWireEstimator | None = None
        self.algorithm1: Algorithm1Topics | None = None
        self.wire_estimate: WireEstimateTopic | None = None
        layout = PadLayout(finger.info.rows, finger.info.cols)
        if fit_threshold_v is not None:
            self.algorithm1 = Algorithm1Topics(node, finger.finger_id)
        if wire_estimates is not None:
            self.wire_estimate = wire_estimates.add_finger(finger.finger_id, layout)
            fit_threshold_v = wire_estimates.contact_threshold_v
        if fit_threshold_v is not None:
            self.fit = SeedWireEstimator(layout, contact_threshold_v=fit_threshold_v)
        self.raw_pub = node.create_publisher(
            TactileSensorData, tactile_topic(finger.port, finger.finger_id, True), TACTILE_QOS, event_callbacks=QUIET
        )
        self.pub = node.create_publisher(
            TactileSensorData, tactile_topic(finger.port, finger.finger_id, False), TACTILE_QOS, event_callbacks=QUIET
        )
        self.offset = OffsetEstimator(offset_samples, finger.info.cell_count)
        self.published = 0
        self.zero_requested = False
        # One message per topic, refilled for every frame (publishing serialises it at once):
        # constructing two messages with their headers at 500 Hz per finger is measurable here.
        self._messages = {flag: self._new_message(flag) for flag in (False, True)}

    def destroy(self, node: Node) -> None:
        """Remove this finger's topics (cleanup)."""
        publishers = [self.raw_pub, self.pub]
        if self.algorithm1 is not None:
            publishers += [self.algorithm1.first_pub, self.algorithm1.second_pub, self.algorithm1.centroids_pub]
        for publisher in publishers:
            node.destroy_publisher(publisher)
        if self.wire_estimate is not None:
            self.wire_estimate.destroy(node)

    def _new_message(self, offset_removed: bool) -> TactileSensorData:
        msg = TactileSensorData()
        msg.header.frame_id = self.frame_id
        msg.port = self.finger.port
        msg.finger_id = self.finger.finger_id
        msg.offset_removed = offset_removed
        msg.rows = self.finger.info.rows
        msg.cols = self.finger.info.cols
        return msg

    def message(self, stamp: object, volts: np.ndarray, offset_removed: bool) -> TactileSensorData:
        """The topic's message filled with this frame (valid until the next call for the same topic)."""
        msg = self._messages[offset_removed]
        msg.header.stamp = stamp
        values = array.array("f")
        values.frombytes(volts.astype(np.float32).tobytes())
        msg.voltages = values
        return msg


class _PortWorker:
    """Polls the chosen fingers of one port from a thread; reopens the port when it comes back."""

    def __init__(
        self,
        node: ReadSensorNode,
        port: str,
        channels: list[_FingerChannel],
        config: ReadSensorConfig,
        first_seq: int = 0,
    ) -> None:
        self.node = node
        self.port = port
        self.channels = channels
        self.config = config
        self.link: TactileLink | None = None
        self.connected = False
        self.reconnects = 0
        self.last_error = ""
        # What discovery found stays: a framed port is never re-identified as legacy after a replug.
        self.protocol = channels[0].finger.mode
        self.next_seq = first_seq
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Poll from a new thread (again after a stop: activate after deactivate)."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"tactile {self.port}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.link is not None:
            self.next_seq = self.link.next_seq
            self.link.close()
        self.connected = False

    def _connect(self) -> TactileLink:
        config = self.config
        transport = open_serial_port(self.port, config.baudrate)
        link = TactileLink(
            transport,
            self.port,
            time.monotonic,
            reply_timeout_s=config.reply_timeout_ms / 1000.0,
            legacy_finger_id=config.legacy_finger_id,
            first_seq=self.next_seq,
            legacy_max_step_counts=config.legacy_max_step_counts,
        )
        try:
            present = {
                f.finger_id: f for f in link.identify(config.identify_timeout_ms / 1000.0, protocol=self.protocol)
            }
        except (TactileError, SerialLinkError):
            self.next_seq = link.next_seq
            link.close()
            raise
        for channel in self.channels:
            if channel.finger.finger_id not in present:
                link.close()
                raise LinkError(f"{self.port}: finger {channel.finger.finger_id} no longer on this port")
            channel.finger = present[channel.finger.finger_id]
        if self.link is not None:  # keep cumulative counters across reconnects
            link.stats = self.link.stats
        return link

    def _run(self) -> None:
        period = 1.0 / self.config.rate_hz
        log = self.node.get_logger()
        while not self._stop.is_set():
            if self.link is None or not self.connected:
                try:
                    self.link = self._connect()
                except (TactileError, SerialLinkError) as exc:
                    if self.connected or not self.last_error:
                        log.error(f"{self.port}: {exc}; retrying every {self.config.reconnect_period_s} s")
                    self.last_error = str(exc)
                    self._stop.wait(self.config.reconnect_period_s)
                    continue
                if self.last_error:
                    self.reconnects += 1
                    log.info(
                        f"{self.port}: reconnected, polling {', '.join(c.finger.finger_id for c in self.channels)}"
                    )
                self.connected = True
                self.last_error = ""
            try:
                self._poll_forever(period)
            except RCLError:
                if not self.node.context.ok():
                    return  # shut down (Ctrl-C, SIGTERM) while publishing: nothing left to do
                raise
            except SerialLinkError as exc:
                self.connected = False
                self.last_error = str(exc)
                log.error(
                    f"{self.port}: {exc}; device unplugged? reconnecting every {self.config.reconnect_period_s} s"
                )
                assert self.link is not None
                self.next_seq = self.link.next_seq
                self.link.close()

    def _poll_forever(self, period: float) -> None:
        link = self.link
        assert link is not None
        by_index = {c.finger.index: c for c in self.channels}
        fingers = [c.finger for c in self.channels]
        clock = self.node.get_clock()
        next_poll = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if next_poll > now:
                time.sleep(next_poll - now)
            next_poll += period
            # A late reply delays the next polls: catch up (poll without sleeping) for up to
            # MAX_BACKLOG periods, so the rate holds; after a longer stall resume without a burst.
            if time.monotonic() - next_poll > MAX_BACKLOG * period:
                next_poll = time.monotonic()
            samples = link.poll(fingers)
            now_ns, read_s = clock.now().nanoseconds, time.monotonic()
            # The calibrated estimates wait until every finger's line of this poll is out: they take
            # longer than the line, whose latency is the one that counts.
            deferred: dict[int, tuple[WireEstimateTopic, object, np.ndarray, WireFit]] = {}
            for sample in samples:
                # A legacy frame held back one poll keeps the time it was read. (On simulated time the
                # clock starts at 0 before /clock speaks: a stamp is never before it.)
                stamp = Time(nanoseconds=max(0, now_ns - max(0, int((read_s - sample.read_s) * 1e9)))).to_msg()
                channel = by_index[sample.finger.index]
                if sample.finger.index in deferred:  # a second frame of a finger (legacy): its header is reused
                    topic, header, removed_v, seed = deferred.pop(sample.finger.index)
                    topic.publish(header, removed_v, seed)
                volts = proto.counts_to_volts(sample.counts)
                if channel.zero_requested:
                    channel.offset.reset()
                    channel.zero_requested = False
                removed = channel.offset.update(volts)
                # The offset-removed frame first: it is what wire_params_node waits for; in the fused
                # mode the line before it, since that is the one whose latency counts.
                if removed is not None:
                    message = channel.message(stamp, removed, True)
                    if channel.fit is not None:
                        fit = channel.fit.estimate(removed)
                        if channel.algorithm1 is not None:
                            channel.algorithm1.publish(message.header, fit)
                        if channel.wire_estimate is not None:
                            deferred[sample.finger.index] = (channel.wire_estimate, message.header, removed, fit)
                    if channel.pub.get_subscription_count():
                        channel.pub.publish(message)
                if channel.raw_pub.get_subscription_count():  # nobody reading: not even serialised
                    channel.raw_pub.publish(channel.message(stamp, volts, False))
                channel.published += 1
            for topic, header, removed_v, seed in deferred.values():
                topic.publish(header, removed_v, seed)


class ReadSensorNode(ManagedDriver):
    """See the module docstring. Unmanaged, raises NoFingerFoundError / FingerSelectionError / ConfigurationError
    at start-up; managed, a failed configure says why in the log and leaves the node unconfigured."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("read_sensor_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, ReadSensorConfig)
        # The 500 Hz thread shares the GIL with the executor's thread: hand it over every 0.5 ms
        # instead of CPython's 5 ms, so a timer callback cannot hold a frame up for that long.
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        legacy_id = self.config.legacy_finger_id
        if len(legacy_id) != proto.FINGER_ID_SIZE or not legacy_id.isascii():
            raise ConfigurationError("legacy_finger_id", f"'{legacy_id}' is not 4 ASCII characters such as F000")
        self.workers: list[_PortWorker] = []
        # Loaded once: a bad calibration file stops the node here, naming it.
        self.wire_estimates = (
            WireEstimates(self, self.config, self.config.contact_threshold_v) if self.config.fit_wire_estimate else None
        )
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.zero_srv = self.create_service(Trigger, "~/zero_offset", self._on_zero)
        self._last_diag: tuple[float, dict[int, int]] = (time.monotonic(), {})
        self.create_timer(self.config.diagnostics_period_s, self._publish_diagnostics)
        self.context.on_shutdown(self._stop_workers)
        if self.config.managed:
            self.get_logger().info("managed: waiting for configure (ros2 lifecycle set /read_sensor_node configure)")
        else:
            self.bring_up()

    # -- lifecycle -----------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._open_fingers()
        except RemodelError as exc:
            self._close_fingers()
            return self.failed(exc)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._last_diag = (time.monotonic(), {id(c): c.published for c in self.channels})
        for worker in self.workers:
            worker.start()
        try:
            apply_realtime_priority(self, self.config.realtime_priority)  # after the threads exist
        except RemodelError as exc:
            self._stop_workers()
            return self.failed(exc)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_workers()
        self.get_logger().info("inactive: polling stopped")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close_fingers()
        self.get_logger().info("cleaned up: ports closed, topics removed")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close_fingers()
        return TransitionCallbackReturn.SUCCESS

    def _close_fingers(self) -> None:
        self._stop_workers()
        for channel in self.channels:
            channel.destroy(self)
        self.workers = []

    def _open_fingers(self) -> None:
        """Scan the ports, choose the fingers, make their topics and pollers (not started)."""
        ports = candidate_ports(self.config.port_patterns, self.config.ports)
        if not ports:
            raise NoFingerFoundError(
                f"no serial port matches {list(self.config.port_patterns)} or {list(self.config.ports)}; "
                "plug a finger in, or set 'ports' (e.g. to a simulator's port)"
            )
        self.get_logger().info(f"scanning {len(ports)} port(s): {', '.join(ports)}")
        found, next_seqs = self._scan(ports)
        ask = ask_on_terminal if self.config.interactive and sys.stdin.isatty() else None
        chosen = select_fingers(found, list(self.config.fingers), ask)
        prefix = self.config.frame_id_prefix
        for port in dict.fromkeys(f.port for f in chosen):
            channels = [
                _FingerChannel(
                    self,
                    f,
                    self.config.offset_samples,
                    prefix + f.finger_id,
                    self.config.contact_threshold_v if self.config.fit_algorithm_1 else None,
                    self.wire_estimates,
                )
                for f in chosen
                if f.port == port
            ]
            self.workers.append(_PortWorker(self, port, channels, self.config, next_seqs.get(port, 0)))
        for worker in self.workers:
            for channel in worker.channels:
                self.get_logger().info(
                    f"polling {channel.finger.label} ({channel.finger.mode}) at {self.config.rate_hz} Hz on "
                    f"{channel.raw_pub.topic_name} and {channel.pub.topic_name}"
                )
            capacity = link_capacity_hz(self.config.baudrate, [c.finger.info.cell_count for c in worker.channels])
            if worker.protocol == FRAMED and self.config.rate_hz > capacity:
                self.get_logger().warning(
                    f"{worker.port}: rate_hz {self.config.rate_hz:g} is more than {self.config.baudrate} baud "
                    f"carries for {len(worker.channels)} finger(s) ({capacity:.0f} Hz): expect lost replies; "
                    "lower rate_hz or put the fingers on separate ports"
                )

    def _scan(self, ports: list[str]) -> tuple[list[FoundFinger], dict[str, int]]:
        """Scan, and scan again the ports that failed while a wanted finger is missing (a damaged reply
        or a stalled board at start-up is not a reason to exit); the fingers found and each port's seq."""
        config = self.config
        found: list[FoundFinger] = []
        failures: dict[str, str] = {}
        next_seqs: dict[str, int] = {}
        todo = list(ports)
        for scan in range(config.startup_scans):
            report = scan_ports(
                todo,
                lambda path: open_serial_port(path, config.baudrate),
                time.monotonic,
                identify_timeout_s=config.identify_timeout_ms / 1000.0,
                legacy_finger_id=config.legacy_finger_id,
                protocol=config.protocol,
                first_seqs=next_seqs,
                legacy_max_step_counts=config.legacy_max_step_counts,
            )
            found += report.found
            next_seqs.update(report.next_seqs)
            failures = report.failures
            for port, why in failures.items():
                self.get_logger().debug(f"{port}: {why}")
            # Scan again: every failed port while nothing or not every wanted finger was found; else the
            # ports named in 'ports' (the pattern matches may be other devices, which never answer).
            ids = {f.finger_id for f in found} | {f.label for f in found}
            missing = not found or any(w not in ids for w in config.fingers if w != "all")
            todo = [p for p in failures if missing or p in config.ports]
            if not todo or scan + 1 == config.startup_scans:
                break
            self.get_logger().info(
                f"scan {scan + 1} of {config.startup_scans}: no answer yet from {', '.join(todo)}; "
                f"again in {config.reconnect_period_s} s"
            )
            time.sleep(config.reconnect_period_s)
        if not found:
            details = "; ".join(f"{p}: {w}" for p, w in failures.items())
            raise NoFingerFoundError(
                f"no tactile finger answered on {len(ports)} scanned port(s) in {config.startup_scans} scans "
                f"({details})"
            )
        found.sort(key=lambda f: (ports.index(f.port), f.index))
        return found, next_seqs

    def _stop_workers(self) -> None:
        for worker in self.workers:
            worker.stop()

    @property
    def channels(self) -> list[_FingerChannel]:
        return [c for w in self.workers for c in w.channels]

    def _on_zero(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        for channel in self.channels:
            channel.zero_requested = True
        response.success = True
        response.message = (
            f"re-zeroing {len(self.channels)} finger(s) over the next {self.config.offset_samples} samples"
        )
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self) -> None:
        """One status per port (its link's counters: a damaged frame names no finger) and one per finger
        (its rate and its own lost replies and index gaps); summing a key over all statuses counts once.
        Only while active: an inactive driver polls nothing, so it has nothing to report."""
        if self.lifecycle_state != "active":
            return
        now = time.monotonic()
        then, counts = self._last_diag
        elapsed = max(now - then, 1e-6)
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        new_counts = {}
        for worker in self.workers:
            stats = worker.link.stats if worker.link is not None else None
            port_status = DiagnosticStatus(name=f"read_sensor_node: port {worker.port}", hardware_id=worker.port)
            if worker.connected:
                port_status.level, port_status.message = DiagnosticStatus.OK, f"connected ({worker.protocol})"
            else:
                port_status.level, port_status.message = DiagnosticStatus.ERROR, f"disconnected: {worker.last_error}"
            port_values = {
                "connected": str(worker.connected),
                "protocol": worker.protocol,
                "reconnects": str(worker.reconnects),
                "fingers": " ".join(c.finger.finger_id for c in worker.channels),
            }
            if stats is not None:
                port_values.update(
                    polls=str(stats.polls),
                    bad_frames=str(stats.bad_frames),
                    stale_replies=str(stats.stale_replies),
                    error_replies=str(stats.error_replies),
                    legacy_held_back=str(stats.legacy_held_back),
                    legacy_rejected=str(stats.legacy_rejected),
                )
            port_status.values = [KeyValue(key=k, value=v) for k, v in port_values.items()]
            msg.status.append(port_status)
            for channel in worker.channels:
                published = channel.published
                new_counts[id(channel)] = published
                rate = (published - counts.get(id(channel), 0)) / elapsed
                status = DiagnosticStatus()
                status.name = f"read_sensor_node: {channel.finger.label}"
                status.hardware_id = channel.finger.label
                if not worker.connected:
                    status.level, status.message = DiagnosticStatus.ERROR, f"disconnected: {worker.last_error}"
                elif rate < 0.9 * self.config.rate_hz:
                    status.level, status.message = DiagnosticStatus.WARN, f"rate {rate:.1f} Hz below target"
                else:
                    status.level, status.message = DiagnosticStatus.OK, "polling"
                values = {
                    "rate_hz": f"{rate:.2f}",
                    "samples_published": str(published),
                    "offset_ready": str(channel.offset.ready),
                    "connected": str(worker.connected),
                }
                if stats is not None:
                    finger_stats = stats.finger(channel.finger.index)
                    values.update(
                        lost_replies=str(finger_stats.lost_replies),
                        device_index_gaps=str(finger_stats.index_gaps),
                    )
                status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
                msg.status.append(status)
        self._last_diag = (now, new_counts)
        self.diagnostics_pub.publish(msg)

    def destroy_node(self) -> None:
        if hasattr(self, "workers"):
            self._stop_workers()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(ReadSensorNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "read_sensor_node", argv)


if __name__ == "__main__":
    sys.exit(main())
