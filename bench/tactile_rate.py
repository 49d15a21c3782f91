"""Tactile chain rate, losses, latency and CPU, through the real nodes in separate processes.

For 1, 2 and 4 fingers on one link: tactile_device (virtual fingers on a
pty), read_sensor_node and wire_params_node each run in their own process;
this process subscribes to every first_order_params_FXXX over DDS. Measured
over --seconds per configuration, after a warm-up:

* rate per finger through the whole chain (first_order_params received / s);
* frames lost on the serial link (replies that never came, sample-index gaps)
  and bad frames (CRC, length), from read_sensor_node's /diagnostics;
* latency from the frame read (header stamp set by read_sensor_node) to the
  first_order_params arriving here, p50 and p99;
* rate of the calibrated wire_estimate_FXXX received here (uncalibrated refined fit), per finger;
* CPU of each node process (from /proc), percent of one core, and the chain's (read_sensor_node and
  wire_params_node) per finger.

``--fused``: read_sensor_node fits Algorithm 1 itself and publishes first_order_params
(``fit_algorithm_1``), one DDS hop sooner; wire_params_node runs beside it for the refined
estimate only (``publish_algorithm_1: false``). ``--fused-estimate``: read_sensor_node also fits the
calibrated estimate (``fit_wire_estimate``) and wire_params_node is not started: the 500 Hz frames
never leave the reading process. ``--rate-hz 1000``: every finger polled at 1 kHz (JSON keys end in
``_1khz``).

Prints a summary, then one JSON line.
    python bench/tactile_rate.py [--seconds 60] [--fingers 1 2 4] [--rate-hz 500] [--fused] [--fused-estimate]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from remodel_bringup.launcher import ProcessGroup
from remodel_common.errors import RealtimeError
from remodel_common.fast_lane import FastLane
from remodel_common.progress import ProgressBar
from remodel_common.realtime import set_realtime_priority
from remodel_common.ros_cli import wait_until

from remodel_msgs.msg import FirstOrderParams, WireEstimate

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime + stime


class Probe(Node):
    def __init__(self, finger_ids: list[str], context: Context) -> None:
        super().__init__("tactile_rate_probe", context=context)
        self.latencies: dict[str, list[float]] = {f: [] for f in finger_ids}
        self.estimates: dict[str, int] = dict.fromkeys(finger_ids, 0)
        self.counting = False
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.history: list[tuple[float, dict[str, dict[str, str]]]] = []  # (receive time, latest per finger)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        # The measuring subscriber should load the shared cores as little as it can: the fast lane.
        self.lane = FastLane(self)
        for fid in finger_ids:
            self.lane.add(FirstOrderParams, f"first_order_params_{fid}", qos, lambda m, f=fid: self._on_params(f, m))
            # As the re-grasp coordinator reads it: counted, so that a layout that skips the estimate shows.
            self.lane.add(WireEstimate, f"wire_estimate_{fid}", qos, lambda m, f=fid: self._on_estimate(f))
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_params(self, finger_id: str, msg: FirstOrderParams) -> None:
        if self.counting:
            now = time.time_ns()
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.latencies[finger_id].append((now - stamp) / 1e6)

    def _on_estimate(self, finger_id: str) -> None:
        if self.counting:
            self.estimates[finger_id] += 1

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.hardware_id.rsplit(":", 1)[-1]] = {kv.key: kv.value for kv in status.values}
        self.history.append((time.monotonic(), {k: dict(v) for k, v in self.diagnostics.items()}))


KEYS = ("samples_published", "lost_replies", "device_index_gaps", "bad_frames", "stale_replies")


def window_counters(probe: Probe, t0: float, t1: float) -> tuple[float, dict[str, dict[str, int]]]:
    """Counter deltas between the first and the last diagnostics report inside [t0, t1], and their time span."""
    inside = [(t, d) for t, d in probe.history if t0 <= t <= t1]
    if len(inside) < 2:
        raise RuntimeError("fewer than two diagnostics reports inside the window: measure longer")
    (ta, a), (tb, b) = inside[0], inside[-1]
    return tb - ta, {f: {k: int(b[f].get(k, 0)) - int(a[f].get(k, 0)) for k in KEYS} for f in b}


def key_tag(fingers: int, rate_hz: float) -> str:
    """The suffix of a configuration's JSON keys: ``2f``, and ``1f_1khz`` for a 1 kHz run."""
    return f"{fingers}f" + ("" if rate_hz == 500.0 else "_1khz" if rate_hz == 1000.0 else f"_{rate_hz:g}hz")


def run_config(
    fingers: int,
    seconds: float,
    workdir: Path,
    priority: int = 0,
    rate_hz: float = 500.0,
    fused: bool = False,
    wire_params_niceness: int = 0,
    fused_estimate: bool = False,
) -> dict[str, float]:
    ids = [f"F{k + 1:03d}" for k in range(fingers)]
    realtime = ["--realtime-priority", str(priority)]
    # Fused: read_sensor_node fits Algorithm 1 itself; wire_params_node only the refined estimate.
    # Fused estimate: read_sensor_node fits that too, and wire_params_node is not started.
    reader_extra = ["--rate-hz", str(rate_hz), "--fit-algorithm-1", "true" if fused else "false"]
    reader_extra += ["--fit-wire-estimate", "true" if fused_estimate else "false"]
    fitter_extra = ["--publish-algorithm-1", "false" if fused else "true", "--niceness", str(wire_params_niceness)]
    port = str(workdir / f"ttyUSB{fingers}")
    with ProcessGroup(workdir / f"logs_{fingers}f") as group:
        device = group.start(
            "tactile_device",
            "sim_serial.tactile_device",
            [
                "--port",
                port,
                "--finger-count",
                str(fingers),
                "--contact-delay-s",
                "1.0",
                "--offset-mm",
                "1.0",
                "--angle-rad",
                "0.1",
                *realtime,
            ],
        )
        if not wait_until(lambda: os.path.exists(port), 20):
            group.check_alive()
            raise RuntimeError(f"{port} did not appear")
        reader = group.start(
            "read_sensor_node",
            "remodel_tactile.read_sensor_node",
            ["--ports", port, "--port-patterns", "--fingers", "all", *reader_extra, *realtime],
        )
        fitter = (
            None
            if fused_estimate
            else group.start("wire_params_node", "remodel_tactile.wire_params_node", [*fitter_extra, *realtime])
        )
        context = Context()
        rclpy.init(context=context)
        try:
            probe = Probe(ids, context)
            gc.freeze()  # as the nodes do (ros_cli.run_node): no full collections over the imports
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(probe)

            def spin_for(duration: float) -> None:
                end = time.monotonic() + duration
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.01)

            probe.counting = True
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (
                all(probe.latencies[f] for f in ids) and len(probe.diagnostics) == fingers
            ):
                spin_for(0.2)
                group.check_alive()
            if not all(probe.latencies[f] for f in ids):
                raise RuntimeError(f"{fingers} finger(s): no first_order_params within 60 s")
            spin_for(2.0)  # warm-up: offsets taken, wire pressed, DDS settled
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not all(probe.estimates.values()):
                spin_for(0.1)
            if not all(probe.estimates.values()):
                raise RuntimeError(f"{fingers} finger(s): no wire_estimate of every finger within 20 s")
            for values in probe.latencies.values():
                values.clear()
            probe.estimates = dict.fromkeys(ids, 0)
            procs = {"tactile_device": device, "read_sensor_node": reader}
            if fitter is not None:
                procs["wire_params_node"] = fitter
            cpu0 = {name: cpu_seconds(p.process.pid) for name, p in procs.items()}
            t0 = time.monotonic()
            bar = ProgressBar(f"measuring {fingers} finger(s) at {rate_hz:g} Hz", max(round(seconds), 1))
            while (now := time.monotonic()) < t0 + seconds:
                spin_for(1.0 if now + 1.0 < t0 + seconds else t0 + seconds - now)
                bar.update(round(time.monotonic() - t0))
            t1 = time.monotonic()
            probe.counting = False
            elapsed = t1 - t0
            cpu1 = {name: cpu_seconds(p.process.pid) for name, p in procs.items()}
            diag_span, delta = window_counters(probe, t0, t1)
            group.check_alive()
            probe.lane.stop()
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
    tag = key_tag(fingers, rate_hz)
    rates = [len(probe.latencies[f]) / elapsed for f in ids]
    estimate_rates = [probe.estimates[f] / elapsed for f in ids]
    cpu = {name: 100 * (cpu1[name] - cpu0[name]) / elapsed for name in cpu0}
    lat = np.concatenate([np.asarray(probe.latencies[f]) for f in ids])
    published = [delta[f]["samples_published"] / diag_span for f in ids]
    return {
        f"rate_hz_min_{tag}": round(min(rates), 2),
        f"published_rate_hz_min_{tag}": round(min(published), 2),
        f"rate_hz_mean_{tag}": round(float(np.mean(rates)), 2),
        f"estimate_rate_hz_min_{tag}": round(min(estimate_rates), 2),
        # A poll that gave no frame. (A reply that comes too late is one lost frame, and also shows as
        # a stale reply and a gap in the device's sample index: those are reported, not added.)
        f"lost_frames_{tag}": sum(d["lost_replies"] for d in delta.values()),
        f"stale_replies_{tag}": sum(d["stale_replies"] for d in delta.values()),
        f"device_index_gaps_{tag}": sum(d["device_index_gaps"] for d in delta.values()),
        f"bad_frames_{tag}": sum(d["bad_frames"] for d in delta.values()),
        f"latency_p50_ms_{tag}": round(float(np.percentile(lat, 50)), 3),
        f"latency_p99_ms_{tag}": round(float(np.percentile(lat, 99)), 3),
        f"cpu_read_node_pct_{tag}": round(cpu["read_sensor_node"], 1),
        f"cpu_wire_params_pct_{tag}": round(cpu.get("wire_params_node", 0.0), 1),  # 0: not started
        f"cpu_device_pct_{tag}": round(cpu["tactile_device"], 1),
        # The chain is read_sensor_node and wire_params_node (tactile_device stands in for the fingers).
        f"cpu_chain_pct_per_finger_{tag}": round(
            (cpu["read_sensor_node"] + cpu.get("wire_params_node", 0.0)) / fingers, 1
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measurement window per configuration")
    parser.add_argument("--fingers", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help="run the nodes and this probe at this SCHED_FIFO priority (their realtime_priority; 0: ordinary)",
    )
    parser.add_argument("--rate-hz", type=float, default=500.0, help="polling rate per finger (default 500)")
    parser.add_argument(
        "--fused",
        action="store_true",
        help="read_sensor_node fits Algorithm 1 itself (fit_algorithm_1), wire_params_node only the refined estimate",
    )
    parser.add_argument(
        "--fused-estimate",
        action="store_true",
        help="read_sensor_node also fits the calibrated estimate (fit_wire_estimate); wire_params_node is not started",
    )
    parser.add_argument(
        "--wire-params-niceness",
        type=int,
        default=0,
        choices=range(20),
        metavar="0..19",
        help="wire_params_node's niceness: its work yields the cores to the frame's path (default 0: unchanged)",
    )
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 30))
    try:  # this probe at the nodes' priority; refused, stop now rather than after a configuration
        set_realtime_priority(args.realtime_priority)
    except RealtimeError as exc:
        parser.error(f"--realtime-priority {args.realtime_priority}: {exc}")
    results: dict[str, float] = {
        "seconds": args.seconds,
        "realtime_priority": args.realtime_priority,
        "rate_hz": args.rate_hz,
        "fused": args.fused,
        "wire_params_niceness": args.wire_params_niceness,
        "fused_estimate": args.fused_estimate,
    }
    with tempfile.TemporaryDirectory(prefix="remodel_bench_") as tmp:
        for n in args.fingers:
            print(f"{n} finger(s): measuring for {args.seconds:g} s ...", flush=True)
            r = run_config(
                n,
                args.seconds,
                Path(tmp),
                args.realtime_priority,
                args.rate_hz,
                args.fused,
                args.wire_params_niceness,
                args.fused_estimate,
            )
            results.update(r)
            t = key_tag(n, args.rate_hz)
            print(
                f"  rate per finger min {r[f'rate_hz_min_{t}']:.1f} Hz (target {args.rate_hz:g}), "
                f"lost {r[f'lost_frames_{t}']}, "
                f"bad {r[f'bad_frames_{t}']}, latency p50 {r[f'latency_p50_ms_{t}']:.3f} ms "
                f"p99 {r[f'latency_p99_ms_{t}']:.3f} ms"
            )
            print(
                f"  stale replies {r[f'stale_replies_{t}']}, gaps in the device's sample index "
                f"{r[f'device_index_gaps_{t}']}"
            )
            print(f"  read_sensor_node's own count: {r[f'published_rate_hz_min_{t}']:.1f} Hz per finger (min)")
            print(f"  wire_estimate received: {r[f'estimate_rate_hz_min_{t}']:.1f} Hz per finger (min)")
            print(
                f"  CPU: read_sensor_node {r[f'cpu_read_node_pct_{t}']}%, wire_params_node "
                f"{r[f'cpu_wire_params_pct_{t}']}%, tactile_device {r[f'cpu_device_pct_{t}']}% of one core; "
                f"the chain {r[f'cpu_chain_pct_per_finger_{t}']}% per finger"
            )
    scheduler = f"SCHED_FIFO priority {args.realtime_priority}" if args.realtime_priority else "the ordinary scheduler"
    mode = "fused (read_sensor_node fits Algorithm 1)" if args.fused else "Algorithm 1 in wire_params_node"
    mode += (
        "; the calibrated estimate in read_sensor_node (no wire_params_node)"
        if args.fused_estimate
        else "; the calibrated estimate in wire_params_node"
    )
    print(
        f"machine: {os.cpu_count()} cores, {platform.machine()}, CPython {platform.python_version()}; {scheduler}; "
        f"{args.rate_hz:g} Hz; {mode}"
    )
    print(json.dumps(results))


if __name__ == "__main__":
    main()
