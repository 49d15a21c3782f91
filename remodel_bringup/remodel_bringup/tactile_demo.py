"""tactile_demo: the simulated tactile chain end to end, every node in its own process.

1. calibrates the refined estimator on a simulated bench rig (known poses);
2. starts tactile_device (virtual fingers on a pty), read_sensor_node and
   wire_params_node as separate processes talking over DDS;
3. presses wires of four diameters (the deliverable's Figures 19-22) at
   several poses through ``sim/set_contact`` and compares the estimates of
   Algorithm 1 and of the refined estimator with the truth;
4. writes a table (CSV), a picture of the four wires (true vs estimated
   shape), the plotter's own tactile map, and every node's log.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import RemodelError
from remodel_common.pad_line import line_offset_angle
from remodel_common.ros_cli import BackgroundSpinner, wait_until
from remodel_common.topics import first_order_topic, tactile_topic, wire_estimate_topic
from remodel_tactile.refined_fit import save_calibration_file
from sim_serial.calibration_rig import calibrate_device_fingers

from remodel_msgs.msg import FirstOrderParams, TactileSensorData, WireContact, WireEstimate

from .errors import BringupError
from .launcher import ProcessGroup

# Wires 1-4 of the deliverable's Figures 19-22 (it gives 3.5 mm for wire 3 and 1 mm for wire 4).
WIRES_MM = (2.5, 2.0, 3.5, 1.0)
POSES = ((0.0, 0.0), (2.5, 0.25), (-4.0, -0.35), (6.5, 0.1))  # (offset mm, angle rad)


@dataclass
class Row:
    wire_mm: float
    true_offset_mm: float
    true_angle_rad: float
    seed_offset_mm: float
    seed_angle_rad: float
    refined_offset_mm: float
    refined_angle_rad: float
    refined_offset_std_mm: float  # the estimate's own standard deviations, mean over the samples
    refined_angle_std_rad: float


class Observer(Node):
    """Sets the wire on the virtual finger and collects what the pipeline says about it."""

    def __init__(self, finger_id: str, tactile: str, **kwargs: object) -> None:
        super().__init__("tactile_demo", **kwargs)  # type: ignore[arg-type]
        self.finger_id = finger_id
        self.lock = threading.Lock()
        self.first: list[FirstOrderParams] = []
        self.estimates: list[WireEstimate] = []
        self.tactile: TactileSensorData | None = None
        self.truth: WireContact | None = None  # the device's own word on where the wire is
        self.contact_pub = self.create_publisher(WireContact, "sim/set_contact", 10)
        self.create_subscription(WireContact, "sim/tactile_truth", self._on_truth, 10)
        self.create_subscription(FirstOrderParams, first_order_topic(finger_id), self._keep(self.first), 50)
        self.create_subscription(WireEstimate, wire_estimate_topic(finger_id), self._keep(self.estimates), 50)
        self.create_subscription(TactileSensorData, tactile, self._on_tactile, qos_profile_sensor_data)

    def _keep(self, store: list[object]):  # type: ignore[no-untyped-def]
        def callback(msg: object) -> None:
            with self.lock:
                store.append(msg)

        return callback

    def _on_tactile(self, msg: TactileSensorData) -> None:
        with self.lock:
            self.tactile = msg

    def _on_truth(self, msg: WireContact) -> None:
        if msg.finger_id == self.finger_id:
            with self.lock:
                self.truth = msg

    def holds(self, wire_mm: float, offset_mm: float, angle_rad: float) -> bool:
        """Whether the device says the wire lies at this pose now (its truth on sim/tactile_truth; float32
        fields, so compared to 1e-4, far closer than any two of the demo's poses)."""
        with self.lock:
            truth = self.truth
        return (
            truth is not None
            and truth.in_contact
            and math.isclose(truth.diameter_mm, wire_mm, abs_tol=1e-4)
            and math.isclose(truth.offset_mm, offset_mm, abs_tol=1e-4)
            and math.isclose(truth.angle_rad, angle_rad, abs_tol=1e-4)
        )

    def press_until_held(
        self, wire_mm: float, offset_mm: float, angle_rad: float, force_n: float, timeout_s: float = 10.0
    ) -> bool:
        """Press, and press again each second until the device's truth shows the pose. A press published
        before the device's subscription has matched this publisher is lost (a volatile topic), which a
        loaded machine makes likely for the first one."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.press(wire_mm, offset_mm, angle_rad, force_n)
            if wait_until(lambda: self.holds(wire_mm, offset_mm, angle_rad), min(1.0, deadline - time.monotonic())):
                return True
        return False

    def press(self, wire_mm: float, offset_mm: float, angle_rad: float, force_n: float) -> None:
        self.contact_pub.publish(
            WireContact(
                finger_id=self.finger_id,
                in_contact=True,
                offset_mm=offset_mm,
                angle_rad=angle_rad,
                diameter_mm=wire_mm,
                force_n=force_n,
            )
        )

    def clear(self) -> None:
        with self.lock:
            self.first.clear()
            self.estimates.clear()


def _mean_angle(angles: list[float]) -> float:
    # Lines are undirected: average on the doubled angle.
    return 0.5 * math.atan2(sum(math.sin(2 * a) for a in angles), sum(math.cos(2 * a) for a in angles))


def run(args: argparse.Namespace) -> int:
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    ids = [f"F{k + 1:03d}" for k in range(args.fingers)]
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"[1/4] calibrating the refined estimator on a simulated rig ({args.calibration_poses} poses per finger)")
    start = time.monotonic()
    calibration_path = out / "tactile_calibration.json"
    save_calibration_file(calibration_path, calibrate_device_fingers(ids, args.seed, args.calibration_poses))
    print(f"      wrote {calibration_path} in {time.monotonic() - start:.1f} s")
    port_dir = Path(tempfile.mkdtemp(prefix="remodel_demo_"))
    port = str(port_dir / "ttyUSB0")
    print("[2/4] starting tactile_device, read_sensor_node and wire_params_node (one process each)")
    with ProcessGroup(out / "logs") as group:
        group.start(
            "tactile_device",
            "sim_serial.tactile_device",
            [
                "--port",
                port,
                "--finger-count",
                str(args.fingers),
                "--seed",
                str(args.seed),
                "--in-contact",
                "false",
            ],
        )
        if not wait_until(lambda: os.path.exists(port), 15.0):
            group.check_alive()
            raise BringupError(f"the virtual port {port} did not appear")
        group.start(
            "read_sensor_node",
            "remodel_tactile.read_sensor_node",
            ["--ports", port, "--port-patterns", "--fingers", "all"],
        )
        group.start(
            "wire_params_node", "remodel_tactile.wire_params_node", ["--calibration-file", str(calibration_path)]
        )
        context = Context()
        rclpy.init(context=context)
        try:
            rows = _measure(args, group, context, ids[0], tactile_topic(port, ids[0], raw=False), out)
        finally:
            rclpy.try_shutdown(context=context)
    _report(rows, out)
    print(f"      node logs in {out / 'logs'}")
    return 0


def _measure(
    args: argparse.Namespace, group: ProcessGroup, context: Context, finger_id: str, tactile: str, out: Path
) -> list[Row]:
    node = Observer(finger_id, tactile, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rows: list[Row] = []
    try:
        with BackgroundSpinner(executor):
            ready = wait_until(lambda: bool(node.first) and node.tactile is not None, 60.0, 0.1)
            group.check_alive()
            if not ready:
                raise BringupError("the pipeline published no wire parameters within 60 s; see the node logs")
            print("[3/4] pressing wires and comparing estimates with the truth")
            pictures = []
            total = len(WIRES_MM) * args.poses_per_wire
            for w, wire_mm in enumerate(WIRES_MM):
                for p, (offset, angle) in enumerate(POSES[: args.poses_per_wire]):
                    if not node.press_until_held(wire_mm, offset, angle, args.force):
                        group.check_alive()
                        raise BringupError(
                            f"tactile_device did not take the press of wire {wire_mm} mm at offset {offset} mm "
                            "within 10 s (its truth on sim/tactile_truth never showed it); see the node logs"
                        )
                    time.sleep(0.15)  # frames of the old pose still on their way through the fit
                    node.clear()
                    wait_until(lambda: len(node.first) >= args.samples and len(node.estimates) >= args.samples, 5.0)
                    with node.lock:
                        seeds = [line_offset_angle(m.main_direction, m.m, m.n) for m in node.first if m.in_contact]
                        refs = [e for e in node.estimates if e.in_contact]
                        frame = node.tactile
                    if not seeds or not refs:
                        raise BringupError(f"no contact reported for wire {wire_mm} mm at offset {offset} mm")
                    rows.append(
                        Row(
                            wire_mm,
                            offset,
                            angle,
                            float(np.mean([s[0] for s in seeds])),
                            _mean_angle([s[1] for s in seeds]),
                            float(np.mean([e.offset_mm for e in refs])),
                            _mean_angle([e.angle_rad for e in refs]),
                            float(np.nanmean([e.offset_std_mm for e in refs])),
                            float(np.nanmean([e.angle_std_rad for e in refs])),
                        )
                    )
                    if p == 1 and frame is not None:
                        pictures.append((rows[-1], np.asarray(frame.voltages), node.first[-1]))
                    done = w * args.poses_per_wire + p + 1
                    print(f"\r      {done}/{total} poses", end="", flush=True)
            print()
            group.check_alive()
            _figure(pictures, out / "wire_shapes.png")
            # The plotter as a user would run it, on the last pose.
            node.press_until_held(WIRES_MM[0], POSES[1][0], POSES[1][1], args.force)
            plotter = group.start(
                "plotter",
                "remodel_tactile.plotter",
                [
                    "--finger",
                    finger_id,
                    "--mode",
                    "line",
                    "--truth",
                    "--no-input",
                    "--output",
                    str(out / "tactile_map.png"),
                    "--timeout",
                    "20",
                ],
            )
            plotter.process.wait(timeout=60)
            if plotter.process.returncode != 0:
                print(f"      plotter failed:\n{plotter.tail()}")
    finally:
        node.destroy_node()
    return rows


def _figure(pictures: list[tuple[Row, np.ndarray, FirstOrderParams]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from remodel_tactile.plotting import LINE, ShapeOverlay, TrueWire, draw_tactile_map

    fig, axes = plt.subplots(1, len(pictures), figsize=(5 * len(pictures), 5.4))
    for ax, (row, volts, first) in zip(np.atleast_1d(axes), pictures, strict=True):
        overlay = ShapeOverlay(in_contact=first.in_contact, main_direction=first.main_direction, m=first.m, n=first.n)
        draw_tactile_map(
            ax,
            volts,
            mode=LINE,
            overlay=overlay,
            truth=TrueWire(row.true_offset_mm, row.true_angle_rad),
            refined=TrueWire(row.refined_offset_mm, row.refined_angle_rad),
            title=f"wire {row.wire_mm} mm: true vs estimated",
        )
    fig.suptitle("Estimated and real wire shapes (cf. deliverable D5.2, Figures 19-22); red: Algorithm 1")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _report(rows: list[Row], out: Path) -> None:
    path = out / "tactile_demo.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(Row.__dataclass_fields__))
        for row in rows:
            writer.writerow([f"{getattr(row, k):.4f}" for k in Row.__dataclass_fields__])
    print("[4/4] results (mm, rad)")
    print(
        f"{'wire':>5} {'true off':>9} {'true ang':>9} | {'seed off':>9} {'seed ang':>9} | "
        f"{'refined off':>11} {'ang':>7} {'std off':>8} {'std ang':>8}"
    )
    for r in rows:
        print(
            f"{r.wire_mm:5.1f} {r.true_offset_mm:9.2f} {r.true_angle_rad:9.3f} | {r.seed_offset_mm:9.2f} "
            f"{r.seed_angle_rad:9.3f} | {r.refined_offset_mm:11.2f} {r.refined_angle_rad:7.3f} "
            f"{r.refined_offset_std_mm:8.3f} {r.refined_angle_std_rad:8.4f}"
        )
    seed_off = np.mean([abs(r.seed_offset_mm - r.true_offset_mm) for r in rows])
    ref_off = np.mean([abs(r.refined_offset_mm - r.true_offset_mm) for r in rows])
    seed_ang = np.mean([abs(r.seed_angle_rad - r.true_angle_rad) for r in rows])
    ref_ang = np.mean([abs(r.refined_angle_rad - r.true_angle_rad) for r in rows])
    print(
        f"mean abs error: Algorithm 1 {seed_off:.3f} mm, {seed_ang:.4f} rad; "
        f"refined {ref_off:.3f} mm, {ref_ang:.4f} rad"
    )
    print(f"wrote {path}, {out / 'wire_shapes.png'}, {out / 'tactile_map.png'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tactile_demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", default="out", help="where results and logs go (default out/)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the virtual fingers (default 0)")
    parser.add_argument("--fingers", type=int, default=2, choices=range(1, 5), help="fingers on the link (default 2)")
    parser.add_argument("--poses-per-wire", type=int, default=3, choices=range(1, len(POSES) + 1))
    parser.add_argument("--samples", type=int, default=25, help="estimates averaged per pose (default 25)")
    parser.add_argument("--force", type=float, default=2.0, help="pressing force, N (default 2)")
    parser.add_argument("--calibration-poses", type=int, default=300, help="rig poses per finger (default 300)")
    args = parser.parse_args(argv)
    try:
        return run(args)
    except (RemodelError, OSError) as exc:
        print(f"[tactile_demo] error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
