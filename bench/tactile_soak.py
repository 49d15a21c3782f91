"""Soak: the tactile chain and the PG70 driver for --minutes under the faults of a lab's noisy cables.

The virtual devices run in this process, where their faults are switched: a
two-finger framed tactile board (every sample carries a checkable pattern:
sim_serial.virtual_finger.checkable_pattern_holds) and a PG70. The nodes run in
their own processes: read_sensor_node, wire_params_node, pg70_node. This process
subscribes to the fingers' raw voltages and checks every frame, and drives the
PG70 with a move every few seconds.

1. Start-ups: --startups times, read_sensor_node starts while the board's replies
   are damaged (every byte flipped with probability 0.5 for a random 0.1 to
   0.6 s); a start-up is good when every finger is published.
2. Soak, after a 20 s warm-up without faults: 0.2 % of bytes with a flipped bit,
   one byte dropped in 6 % of messages (0.1 % of bytes), 1 % of messages after a
   garbage burst and 1 % after a fake sync, on both devices; two 2 s stalls of
   the board; --replugs unplug / replug cycles of the board (1 s unplugged) and
   four of the PG70.

Reports frames published (as received here), invalid frames (the pattern broken:
the target is 0), reconnect times after a replug (to the next valid frame of both
fingers), PG70 moves refused or states impossible, and each node process's
memory growth (RSS after the warm-up to the end) and CPU. Prints a summary, then
one JSON line.   python bench/tactile_soak.py [--minutes 10] [--replugs 20] [--startups 10]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from remodel_bringup.launcher import NodeProcess, ProcessGroup
from remodel_common.fast_lane import FastLane
from remodel_common.progress import ProgressBar
from remodel_common.ros_cli import wait_until
from remodel_common.topics import tactile_topic
from remodel_tactile.protocol import VOLTS_PER_COUNT
from sim_serial.pg70_physics import PG70Physics
from sim_serial.tactile_physics import WireContact
from sim_serial.virtual_finger import VirtualTactileDevice, checkable_pattern_holds
from sim_serial.virtual_pg70 import VirtualPG70

from remodel_msgs.msg import GripperState, TactileSensorData
from remodel_msgs.srv import GripperMove

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime + stime


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for process {pid}")


class Probe(Node):
    """Checks every raw frame of both fingers; keeps the PG70's states and the diagnostics."""

    def __init__(self, context: Context, port: str, fingers: tuple[str, ...]) -> None:
        super().__init__("tactile_soak_probe", context=context)
        self.valid = dict.fromkeys(fingers, 0)
        self.invalid = dict.fromkeys(fingers, 0)
        self.last_valid_s = dict.fromkeys(fingers, 0.0)
        self.lock = threading.Lock()
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.lane = FastLane(self)
        for finger in fingers:
            topic = tactile_topic(port, finger, True)
            self.lane.add(TactileSensorData, topic, qos, lambda m, f=finger: self._on_frame(f, m))
        self.states: list[GripperState] = []
        self.create_subscription(GripperState, "gripper/state", self.states.append, 100)
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.move = self.create_client(GripperMove, "gripper/move")

    def _on_frame(self, finger: str, msg: TactileSensorData) -> None:
        counts = np.rint(np.asarray(msg.voltages, dtype=np.float64) / VOLTS_PER_COUNT)
        with self.lock:
            if checkable_pattern_holds(counts):
                self.valid[finger] += 1
                self.last_valid_s[finger] = time.monotonic()
            else:
                self.invalid[finger] += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.hardware_id] = {kv.key: kv.value for kv in status.values}


class Soak:
    def __init__(self, args: argparse.Namespace, workdir: Path) -> None:
        self.args = args
        self.tactile_port = str(workdir / "ttyUSB0")
        self.pg70_port = str(workdir / "ttyUSB1")
        contact = WireContact(offset_mm=1.0, angle_rad=0.1)
        if args.protocol == "legacy":  # one finger, which names itself nothing: the host calls it F000
            self.board = VirtualTactileDevice(self.tactile_port, ["F009"], mode="legacy", seed=3, contact=contact)
            self.fingers: tuple[str, ...] = ("F000",)
        else:
            self.board = VirtualTactileDevice(self.tactile_port, ["F001", "F002"], seed=3, contact=contact)
            self.fingers = ("F001", "F002")
        self.board.checkable = True
        # The pattern's last cell jumps with the others' noise, which the legacy plausibility check would
        # (rightly) hold back: a legacy board sends the same sample for the same contact instead.
        self.board.repeatable_noise = args.protocol == "legacy"
        self.pg70 = VirtualPG70(self.pg70_port, physics=PG70Physics(position_mm=30.0, target_mm=30.0))
        self.group = ProcessGroup(workdir / "logs")
        self.context = Context()
        rclpy.init(context=self.context)
        self.probe = Probe(self.context, self.tactile_port, self.fingers)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(condition())

    def start_reader(self, name: str) -> NodeProcess:
        args = ["--ports", self.tactile_port, "--port-patterns", "--fingers", "all", "--reconnect-period-s", "0.1"]
        return self.group.start(name, "remodel_tactile.read_sensor_node", args)

    def both_fingers_since(self, since: float) -> bool:
        with self.probe.lock:
            return all(self.probe.last_valid_s[f] > since for f in self.fingers)

    # -- 1. start-ups ------------------------------------------------------------------------------------
    def startups(self, rng: np.random.Generator) -> tuple[int, list[float]]:
        good, times = 0, []
        bar = ProgressBar("start-ups", self.args.startups)
        for k in range(self.args.startups):
            bar.update(k)
            self.board.faults.corrupt_byte_prob = 0.5
            threading.Timer(float(rng.uniform(0.1, 0.6)), self._clean_board).start()
            started = time.monotonic()
            self.start_reader(f"read_sensor_startup_{k}")
            found = self.spin_until(lambda s=started: self.both_fingers_since(s), 60.0)
            if found:
                good += 1
                times.append(time.monotonic() - started)
            self.group.stop_node(f"read_sensor_startup_{k}")
            print(f"  start-up {k + 1}/{self.args.startups}: {'every finger' if found else 'FAILED'}")
        bar.update(self.args.startups)
        return good, times

    def _clean_board(self) -> None:
        self.board.faults.corrupt_byte_prob = 0.0

    # -- 2. soak ----------------------------------------------------------------------------------------
    def faults_on(self, on: bool) -> None:
        for device in (self.board, self.pg70):
            device.faults.corrupt_byte_prob = 0.002 if on else 0.0
            device.faults.drop_byte_prob = 0.06 if on else 0.0
            device.faults.garbage_prob = 0.01 if on else 0.0
            device.faults.fake_sync_prob = 0.01 if on else 0.0

    def soak(self) -> dict[str, object]:
        args = self.args
        reader = self.start_reader("read_sensor_node")
        fitter = self.group.start("wire_params_node", "remodel_tactile.wire_params_node", [])
        gripper = self.group.start(
            "pg70_node",
            "remodel_grasp.pg70.pg70_node",
            ["--port", self.pg70_port, "--state-rate-hz", "10", "--reconnect-period-s", "0.2"],
        )
        procs = {"read_sensor_node": reader, "wire_params_node": fitter, "pg70_node": gripper}
        if not self.spin_until(lambda: self.both_fingers_since(0.0) and self.probe.move.service_is_ready(), 60):
            self.group.check_alive()
            raise RuntimeError("the chain did not come up within 60 s")
        self.spin_for(20.0)  # warm-up: imports done, caches and DDS settled
        rss0 = {name: rss_mb(p.process.pid) for name, p in procs.items()}
        cpu0 = {name: cpu_seconds(p.process.pid) for name, p in procs.items()}
        with self.probe.lock:
            valid0, invalid0 = sum(self.probe.valid.values()), sum(self.probe.invalid.values())
        self.faults_on(True)
        duration = args.minutes * 60.0
        t0 = time.monotonic()
        replug_at = [t0 + duration * (k + 1) / (args.replugs + 1) for k in range(args.replugs)]
        stall_at = [t0 + duration / 3.0 + 5.0, t0 + 2.0 * duration / 3.0 + 5.0]
        pg70_replug_at = [t0 + duration * (k + 0.5) / 4.0 for k in range(4)]
        reconnects: list[float] = []
        pg70_reconnects: list[float] = []
        moves = move_failures = invalid_states = states_seen = 0
        next_move, target = t0, 20.0
        pending = None
        referenced_once = False
        bar = ProgressBar(f"soak, {args.minutes:g} min under faults", max(round(duration), 1))
        shown_s = -1
        while (now := time.monotonic()) < t0 + duration:
            if int(now - t0) != shown_s:  # redrawn once a second, not at every spin
                shown_s = int(now - t0)
                bar.update(shown_s)
            if replug_at and now >= replug_at[0]:
                replug_at.pop(0)
                self.board.unplug()
                self.spin_for(1.0)
                self.board.replug()
                back = time.monotonic()
                if self.spin_until(lambda b=back: self.both_fingers_since(b), 30.0):
                    reconnects.append(time.monotonic() - back)
                else:
                    reconnects.append(float("inf"))
                print(f"  replug {len(reconnects)}/{args.replugs}: both fingers back after {reconnects[-1]:.2f} s")
            if stall_at and now >= stall_at[0]:
                stall_at.pop(0)
                self.board.faults.stalled = True
                self.spin_for(2.0)
                self.board.faults.stalled = False
            if pg70_replug_at and now >= pg70_replug_at[0]:
                pg70_replug_at.pop(0)
                self.pg70.unplug()
                self.spin_until(lambda: bool(self.probe.states) and not self.probe.states[-1].connected, 10.0)
                self.pg70.replug()
                back = time.monotonic()
                del self.probe.states[:]
                ok = self.spin_until(lambda: bool(self.probe.states) and self.probe.states[-1].connected, 30.0)
                pg70_reconnects.append(time.monotonic() - back if ok else float("inf"))
            if pending is not None and pending.done():
                moves += 1
                move_failures += 0 if pending.result().success else 1
                pending = None
            if pending is None and now >= next_move:
                pending = self.probe.move.call_async(GripperMove.Request(position_mm=target, speed_mm_s=50.0))
                target = 50.0 if target == 20.0 else 20.0
                next_move = now + 3.0
            for state in self.probe.states:
                states_seen += 1
                position_ok = -0.5 <= state.position_mm <= 69.5
                referenced_once = referenced_once or (state.connected and state.referenced)
                lost_reference = referenced_once and state.connected and not state.referenced
                invalid_states += int(not position_ok or lost_reference)
            del self.probe.states[:]
            self.executor.spin_once(timeout_sec=0.01)
        elapsed = time.monotonic() - t0
        bar.update(round(duration))
        self.faults_on(False)
        self.spin_for(3.0)
        self.group.check_alive()
        rss1 = {name: rss_mb(p.process.pid) for name, p in procs.items()}
        cpu1 = {name: cpu_seconds(p.process.pid) for name, p in procs.items()}
        with self.probe.lock:
            valid = sum(self.probe.valid.values()) - valid0
            invalid = sum(self.probe.invalid.values()) - invalid0
        port_diag = self.probe.diagnostics.get(self.tactile_port, {})
        finite = [r for r in reconnects if np.isfinite(r)]
        result: dict[str, object] = {
            "minutes": args.minutes,
            "frames_published": valid + invalid,
            "frames_per_s": round((valid + invalid) / elapsed, 1),
            "invalid_frames": invalid,
            "replugs": len(reconnects),
            "replugs_recovered": len(finite),
            "reconnect_p50_s": round(float(np.percentile(finite, 50)), 3) if finite else None,
            "reconnect_p99_s": round(float(np.percentile(finite, 99)), 3) if finite else None,
            "reconnect_max_s": round(max(reconnects), 3) if reconnects else None,
            "bad_frames": int(port_diag.get("bad_frames", 0)),
            "stale_replies": int(port_diag.get("stale_replies", 0)),
            "lost_replies": sum(
                int(self.probe.diagnostics.get(f"{self.tactile_port}:{f}", {}).get("lost_replies", 0))
                for f in self.fingers
            ),
            "board_messages_damaged": self.board.messages_corrupted,
            "pg70_moves": moves,
            "pg70_move_failures": move_failures,
            "pg70_states": states_seen,
            "pg70_invalid_states": invalid_states,
            "pg70_reconnect_max_s": round(max(pg70_reconnects), 3) if pg70_reconnects else None,
            "pg70_messages_damaged": self.pg70.messages_corrupted,
        }
        for name in procs:
            result[f"memory_growth_mb_{name}"] = round(rss1[name] - rss0[name], 2)
            result[f"rss_mb_{name}"] = round(rss1[name], 1)
            result[f"cpu_pct_{name}"] = round(100.0 * (cpu1[name] - cpu0[name]) / (elapsed + 3.0), 1)
        return result

    def close(self) -> None:
        self.probe.lane.stop()
        self.group.stop()
        self.board.stop()
        self.pg70.stop()
        rclpy.try_shutdown(context=self.context)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the soak with faults")
    parser.add_argument("--replugs", type=int, default=20, help="unplug / replug cycles of the tactile board")
    parser.add_argument("--startups", type=int, default=10, help="read_sensor_node start-ups with damaged replies")
    parser.add_argument(
        "--protocol",
        choices=("framed", "legacy"),
        default="framed",
        help="the board: two framed fingers, or one legacy finger (no checksum: see docs/tactile_protocol.md)",
    )
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(130 + os.getpid() % 30))
    with tempfile.TemporaryDirectory(prefix="tactile_soak_") as tmp:
        soak = Soak(args, Path(tmp))
        try:
            soak.board.start()
            soak.pg70.start()
            if not wait_until(lambda: os.path.exists(soak.tactile_port) and os.path.exists(soak.pg70_port), 10):
                raise RuntimeError("the virtual ports did not appear")
            print(f"start-ups with damaged replies: {args.startups}")
            good, startup_s = soak.startups(np.random.default_rng(7))
            print(f"soak: {args.minutes} min with faults, {args.replugs} replugs")
            result = soak.soak()
        finally:
            soak.close()
    result = {
        "protocol": args.protocol,
        "startups": args.startups,
        "startups_found_every_finger": good,
        "startup_s_max": round(max(startup_s), 2) if startup_s else None,
        **result,
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
    }
    print()
    print(f"start-ups: {good} of {args.startups} found every finger ({args.protocol})")
    print(
        f"frames published: {result['frames_published']} ({result['frames_per_s']}/s), invalid: "
        f"{result['invalid_frames']}; bad frames dropped {result['bad_frames']}, lost replies {result['lost_replies']}"
    )
    print(
        f"replugs: {result['replugs_recovered']} of {result['replugs']} recovered; reconnect p50 "
        f"{result['reconnect_p50_s']} s, p99 {result['reconnect_p99_s']} s, max {result['reconnect_max_s']} s"
    )
    print(
        f"PG70: {result['pg70_moves']} moves, {result['pg70_move_failures']} refused; {result['pg70_states']} states, "
        f"{result['pg70_invalid_states']} impossible; reconnect max {result['pg70_reconnect_max_s']} s"
    )
    for name in ("read_sensor_node", "wire_params_node", "pg70_node"):
        print(
            f"{name}: memory growth {result[f'memory_growth_mb_{name}']} MB (RSS {result[f'rss_mb_{name}']} MB), "
            f"CPU {result[f'cpu_pct_{name}']} %"
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
