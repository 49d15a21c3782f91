"""grasp_demo: the deliverable's grasp / re-grasp experiment (Figure 25) in simulation, every node its own process.

1. calibrates the refined tactile estimator for the simulated finger;
2. starts sim_world (the cable, the virtual finger and PG70 on ptys, the
   camera), read_sensor_node, wire_params_node, pg70_node, sim_arm,
   dlo_detector_node, camera_pose_node and grasp_coordinator_node;
3. runs ``--trials`` grasps through the ``grasp_cable`` action: the first
   grasp of each goes to the cable's detected location plus random offsets,
   then the coordinator corrects it from the tactile finger;
4. prints Figure 25 as a table (the errors the finger measured, the
   simulator's true errors, and the deliverable's own figures), and writes a
   CSV of every trial, PNG plots, every node's log and a recording of every
   topic (``run.mcap``, an MCAP bag that ``ros2 bag`` and Foxglove open) under
   ``--output-dir``.

The simulator's ground truth (``sim/world_truth``) is read here for evaluation
only; no node of the pipeline subscribes to it. So is ``sim/cable_on_supports``:
a cable that comes off its supports (physics world) ends its trial as
``CABLE_OFF_SUPPORTS``: the goal is cancelled, the coordinator releases and goes
home (a ``release_only`` goal), and the cable is put back (``sim/reset_cable``)
before the next trial.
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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import RemodelError
from remodel_common.progress import format_time_left, time_left_s
from remodel_common.qos import LATCHED
from remodel_common.topics import first_order_topic, tactile_topic, wire_estimate_topic
from remodel_grasp.errors import GraspClientError
from remodel_grasp.grasp_client import GraspClient, GraspReport
from remodel_grasp.grasp_geometry import grasp_errors
from remodel_tactile.refined_fit import save_calibration_file
from remodel_vision.image_conversion import to_rgb8
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from sim_serial.calibration_rig import calibrate_device_fingers
from std_msgs.msg import Bool, Empty

from remodel_msgs.action import GraspCable
from remodel_msgs.msg import FirstOrderParams, TactileSensorData, WireContact, WireEstimate

from .cell import CellConfig, ParamValue, add_config_options, cell_nodes, config_from_args, start_cell
from .errors import BringupError
from .launcher import ProcessGroup
from .render_cell_view import render as render_cell_view

# The deliverable's Figure 25: mean and standard deviation over its 20 trials.
DELIVERABLE = {
    "first_pos": (4.0, 2.2),
    "first_ang": (0.32, 0.14),
    "final_pos": (1.9, 1.5),
    "final_ang": (0.11, 0.07),
}
FINGER_ID = "F001"
FILM_RATE_HZ = 4.0  # frames a second of the trial's GIF (trial.gif), played in real time
MAX_FILM_FRAMES = 160
RECORDING = "run.mcap"  # every topic of the run, in --output-dir
CABLE_OFF_SUPPORTS = "CABLE_OFF_SUPPORTS"  # a trial's outcome of its own: the cable fell, the goal was cancelled


@dataclass
class Trial:
    index: int
    outcome: str
    message: str
    regrasps: int
    first_pos_err_mm: float
    first_ang_err_rad: float
    final_pos_err_mm: float
    final_ang_err_rad: float
    true_first_pos_err_mm: float = math.nan
    true_first_ang_err_rad: float = math.nan
    true_final_pos_err_mm: float = math.nan
    true_final_ang_err_rad: float = math.nan
    diameter_mm: float = math.nan  # the wire's diameter from the gripper while it holds the cable at the end
    seconds: float = 0.0


@dataclass
class Snapshot:
    """What the demo keeps of one grasp for its picture."""

    image: np.ndarray | None = None
    voltages: np.ndarray | None = None
    first: FirstOrderParams | None = None
    estimate: WireEstimate | None = None
    truth: WireContact | None = None


@dataclass
class FilmFrame:
    """One moment of the filmed trial: the camera (half size), the pad, the phase, the truth."""

    seconds: float
    image: np.ndarray | None
    voltages: np.ndarray | None
    phase: str
    truth: WireContact | None


@dataclass
class Observer:
    """Collects the truth and the last camera / tactile messages (its lock guards them if a spinner thread is used)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    truth: WireContact | None = None
    debug_image: Image | None = None
    tactile: TactileSensorData | None = None
    first: FirstOrderParams | None = None
    estimate: WireEstimate | None = None
    feedback: list[GraspCable.Feedback] = field(default_factory=list)
    truth_at_first: WireContact | None = None
    sim_clock_s: float = math.nan  # the physical world's /clock (nan: the geometric world, which has none)
    camera: Image | None = None
    film: list[FilmFrame] = field(default_factory=list)
    filming_since: float | None = None  # wall time the filmed trial began; None: not filming
    cable_on_supports: bool = True  # sim/cable_on_supports: false once the cable came off them

    def on_supports(self, msg: Bool) -> None:
        with self.lock:
            self.cable_on_supports = bool(msg.data)

    def supported(self) -> bool:
        """Whether the cable is on its supports, as sim_world last said."""
        with self.lock:
            return self.cable_on_supports

    def film_frame(self) -> None:
        """Keep what the camera and the pad show now, while a trial is filmed (a timer calls it)."""
        with self.lock:
            if self.filming_since is None or len(self.film) >= MAX_FILM_FRAMES:
                return
            image = to_rgb8(self.camera)[::2, ::2].copy() if self.camera is not None else None
            voltages = np.asarray(self.tactile.voltages) if self.tactile is not None else None
            phase = self.feedback[-1].phase_name if self.feedback else ""
            self.film.append(FilmFrame(time.monotonic() - self.filming_since, image, voltages, phase, self.truth))

    def on_clock(self, msg: Clock) -> None:
        with self.lock:
            self.sim_clock_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def keep(self, name: str):  # type: ignore[no-untyped-def]
        def callback(msg: object) -> None:
            with self.lock:
                setattr(self, name, msg)

        return callback

    def on_feedback(self, feedback: GraspCable.Feedback) -> None:
        with self.lock:
            self.feedback.append(feedback)
            # The first grasp is still closed on the cable when the first re-grasp begins.
            if feedback.phase == GraspCable.Feedback.PHASE_RELEASE and feedback.attempt == 1:
                self.truth_at_first = self.truth


def _truth_errors(truth: WireContact | None) -> tuple[float, float]:
    if truth is None or not truth.in_contact:
        return math.nan, math.nan
    return grasp_errors(truth.offset_mm, truth.angle_rad)


@dataclass
class Pictures:
    """What the pictures are drawn from, once the cell has stopped (drawing beside it took a minute)."""

    snapshot: Snapshot
    film: list[FilmFrame]
    filmed_trial: int  # 1-based

    def draw(self, out: Path) -> None:
        if self.snapshot.voltages is not None:
            _grasp_picture(self.snapshot, out / "grasp.png")
        if self.film:
            _trial_film(self.film, self.filmed_trial, out / "trial.gif")


@dataclass(frozen=True)
class CableFell:
    """A trial that the cable's fall ended, and the phase the goal was in when the supports lost it."""

    phase: str

    @property
    def message(self) -> str:
        return f"the cable came off its supports ({self.phase}); the goal was cancelled, the arm released and went home"


def grasp_unless_the_cable_falls(
    client: GraspClient, observer: Observer, reset_pub: Any, timeout_s: float, **goal: Any
) -> GraspReport | CableFell:
    """One goal, watched: a cable that comes off its supports cancels it, then the coordinator lets go and
    goes home and the cable is put back. Raises GraspClientError when a goal is refused or does not end."""
    fell_before = not observer.supported()
    if not fell_before:
        if not client.grasp(**goal):
            raise GraspClientError("grasp_cable refused the goal; see the coordinator's log")
        started = time.monotonic()
        while not client.is_task_complete():
            if not observer.supported():
                break
            if time.monotonic() - started > timeout_s:
                raise GraspClientError(f"the goal did not end within {timeout_s} s")
        else:
            return client.get_result()
    feedback = client.get_feedback()
    phase = feedback.phase_name if feedback is not None and not fell_before else "before the trial"
    print(f"  the cable came off its supports ({phase}): cancelling, releasing, putting it back", flush=True)
    if not fell_before:
        client.cancel_task(10.0)
        if not client.spin(client.is_task_complete, 30.0):
            raise GraspClientError("the cancelled goal did not end within 30 s")
    released = client.release_and_wait(60.0)
    if not released.succeeded:
        raise GraspClientError(f"the coordinator could not release and go home: {released.message}")
    reset_pub.publish(Empty())

    if not client.spin(observer.supported, 30.0):
        raise GraspClientError("sim_world did not put the cable back on its supports within 30 s")
    client.spin(lambda: False, 1.0)  # the camera's next frames show it back
    return CableFell(phase)


def run_trials(args: argparse.Namespace, group: ProcessGroup, context: Context) -> tuple[list[Trial], float, Pictures]:
    """The trials, the physical world's real-time factor over them (nan for the geometric world), the pictures."""
    node = Node("grasp_demo", context=context)
    observer = Observer()
    port_topic = tactile_topic(str(Path(args.port_dir) / "ttyUSB0"), FINGER_ID, raw=False)
    node.create_subscription(WireContact, "sim/world_truth", observer.keep("truth"), qos_profile_sensor_data)
    node.create_subscription(Image, "debug_image", observer.keep("debug_image"), qos_profile_sensor_data)
    node.create_subscription(TactileSensorData, port_topic, observer.keep("tactile"), qos_profile_sensor_data)
    node.create_subscription(FirstOrderParams, first_order_topic(FINGER_ID), observer.keep("first"), 10)
    node.create_subscription(WireEstimate, wire_estimate_topic(FINGER_ID), observer.keep("estimate"), 10)
    node.create_subscription(Clock, "/clock", observer.on_clock, 10)
    node.create_subscription(Image, "image", observer.keep("camera"), qos_profile_sensor_data)
    node.create_timer(1.0 / FILM_RATE_HZ, observer.film_frame)
    node.create_subscription(Bool, "sim/cable_on_supports", observer.on_supports, LATCHED)
    reset_pub = node.create_publisher(Empty, "sim/reset_cable", 10)
    # The second trial is filmed (the first begins with the long camera-pose phase).
    filmed = 1 if args.trials > 1 else 0
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = GraspClient(node, executor)
    trials: list[Trial] = []
    snapshot = Snapshot()
    real_time_factor = math.nan
    # This thread spins the executor itself (see spin_until): no spinner thread.

    spin = client.spin
    try:
        if not client.wait_until_ready(120.0):
            group.check_alive()
            raise BringupError("grasp_coordinator_node's action did not appear; see the logs")
        if not spin(lambda: observer.estimate is not None or observer.tactile is not None, 60.0):
            group.check_alive()
            raise BringupError("the tactile chain published nothing within 60 s; see the logs")
        trials_start = time.monotonic()
        with observer.lock:
            clock_start = observer.sim_clock_s
        for k in range(args.trials):
            start = time.monotonic()
            with observer.lock:
                observer.feedback.clear()
                observer.truth_at_first = None
                observer.filming_since = time.monotonic() if k == filmed else None
            try:
                result = grasp_unless_the_cable_falls(
                    client,
                    observer,
                    reset_pub,
                    args.trial_timeout_s,
                    max_regrasps=args.max_regrasps,
                    recompute_camera_pose=(k == 0),
                    on_feedback=observer.on_feedback,
                )
            except GraspClientError as exc:
                group.check_alive()
                raise BringupError(f"trial {k + 1}: {exc}") from exc
            spin(lambda: False, 0.1)  # the truth of the grasp now held
            with observer.lock:
                observer.filming_since = None
                final_truth = observer.truth
                held = observer.estimate
                diameter_mm = (
                    float(held.diameter_mm)
                    if held is not None and held.diameter_source == WireEstimate.DIAMETER_GRIPPER
                    else math.nan
                )
                if isinstance(result, CableFell):
                    first_truth = None
                else:
                    first_truth = observer.truth_at_first if result.regrasps else final_truth
                if isinstance(result, GraspReport) and result.succeeded and observer.tactile is not None:
                    snapshot = Snapshot(
                        to_rgb8(observer.debug_image) if observer.debug_image is not None else snapshot.image,
                        np.asarray(observer.tactile.voltages),
                        observer.first,
                        observer.estimate,
                        final_truth,
                    )
            if isinstance(result, CableFell):
                trial = Trial(
                    k + 1, CABLE_OFF_SUPPORTS, result.message, 0, *(math.nan,) * 4, seconds=time.monotonic() - start
                )
            else:
                success = result.succeeded
                trial = Trial(
                    k + 1,
                    result.outcome.name,
                    result.message,
                    result.regrasps,
                    result.first_pos_err_mm,
                    result.first_ang_err_rad,
                    result.final_pos_err_mm,
                    result.final_ang_err_rad,
                    *_truth_errors(first_truth),
                    *(_truth_errors(final_truth) if success else (math.nan, math.nan)),
                    diameter_mm=diameter_mm if success else math.nan,
                    seconds=time.monotonic() - start,
                )
            trials.append(trial)
            print(
                f"  trial {k + 1:3d}/{args.trials}: {trial.outcome:<17} first |n| {trial.first_pos_err_mm:5.2f} mm "
                f"|atan m| {trial.first_ang_err_rad:.3f} rad -> final {trial.final_pos_err_mm:5.2f} mm "
                f"{trial.final_ang_err_rad:.3f} rad, {trial.regrasps} re-grasps ({trial.seconds:.1f} s, "
                f"{format_time_left(time_left_s(k + 1, args.trials, time.monotonic() - trials_start))})",
                flush=True,
            )
            group.check_alive()
        with observer.lock:
            # Simulated over wall time across the trials: whether the physics kept up with the cell.
            real_time_factor = (observer.sim_clock_s - clock_start) / (time.monotonic() - trials_start)
    finally:
        client.destroy()
        node.destroy_node()
    return trials, real_time_factor, Pictures(snapshot, observer.film, filmed + 1)


def summary(trials: list[Trial]) -> dict[str, float]:
    ok = [t for t in trials if t.outcome == "SUCCESS"]

    def stats(values: list[float]) -> tuple[float, float]:
        finite = [v for v in values if math.isfinite(v)]
        return (float(np.mean(finite)), float(np.std(finite))) if finite else (math.nan, math.nan)

    figures: dict[str, float] = {"trials": len(trials), "success_rate": len(ok) / max(len(trials), 1)}
    for prefix, source in (("", ""), ("true_", "true_")):
        for stage in ("first", "final"):
            for kind, unit in (("pos", "mm"), ("ang", "rad")):
                name = f"{source}{stage}_{kind}_err_{unit}"
                mean, std = stats([getattr(t, name) for t in (ok if stage == "final" else trials)])
                figures[f"{prefix}{stage}_{kind}_err_mean_{unit}"] = mean
                figures[f"{prefix}{stage}_{kind}_err_std_{unit}"] = std
    figures["regrasps_mean"] = float(np.mean([t.regrasps for t in trials])) if trials else math.nan
    figures["cable_off_supports"] = sum(t.outcome == CABLE_OFF_SUPPORTS for t in trials)
    figures["diameter_mean_mm"], figures["diameter_std_mm"] = stats([t.diameter_mm for t in ok])
    return figures


def print_table(figures: dict[str, float]) -> None:
    print()
    print("Figure 25: grasp errors before and after the tactile correction (mean +- standard deviation)")
    print(f"{'':33}{'measured by the finger':>26}{'true (simulator)':>22}{'deliverable D5.2':>20}")

    def pair(key: str) -> str:
        return f"{figures[key.format('mean')]:.3f} +- {figures[key.format('std')]:.3f}"

    for stage, label in (("first", "first grasp"), ("final", "after re-grasping")):
        for kind, unit in (("pos", "mm"), ("ang", "rad")):
            measured = pair(f"{stage}_{kind}_err_{{}}_{unit}")
            true = pair(f"true_{stage}_{kind}_err_{{}}_{unit}")
            d_mean, d_std = DELIVERABLE[f"{stage}_{kind}"]
            name = f"{label}, {'position' if kind == 'pos' else 'angle'} ({unit})"
            print(f"{name:33}{measured:>26}{true:>22}{f'{d_mean} +- {d_std}':>20}")
    print(f"success rate {figures['success_rate']:.0%}, {figures['regrasps_mean']:.2f} re-grasps per trial on average")
    if figures.get("cable_off_supports"):
        print(f"{figures['cable_off_supports']:.0f} trials ended with the cable pulled off its supports")
    if math.isfinite(figures.get("diameter_mean_mm", math.nan)):
        print(
            f"wire diameter from the gripper's opening while holding: {figures['diameter_mean_mm']:.2f} +- "
            f"{figures['diameter_std_mm']:.2f} mm (uncalibrated: gripper_diameter_offset_mm is 0)"
        )


def _plots(trials: list[Trial], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    index = [t.index for t in trials]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    for ax, (kind, unit) in zip(axes[:2], (("pos", "mm"), ("ang", "rad")), strict=True):
        ax.plot(index, [getattr(t, f"first_{kind}_err_{unit}") for t in trials], "o-", label="first grasp")
        ax.plot(index, [getattr(t, f"final_{kind}_err_{unit}") for t in trials], "s-", label="after re-grasping")
        ax.plot(index, [getattr(t, f"true_final_{kind}_err_{unit}") for t in trials], "k.", label="final, true")
        ax.set_xlabel("trial")
        ax.set_ylabel(f"{'position' if kind == 'pos' else 'angular'} error ({unit})")
        ax.grid(alpha=0.3)
        ax.legend()
    ax = axes[2]
    ax.scatter([t.first_pos_err_mm for t in trials], [t.final_pos_err_mm for t in trials], label="position (mm)")
    ax.scatter([t.first_ang_err_rad * 10 for t in trials], [t.final_ang_err_rad * 10 for t in trials],
               marker="s", label="angle (rad x 10)")  # fmt: skip
    top = max([1.0] + [t.first_pos_err_mm for t in trials if math.isfinite(t.first_pos_err_mm)])
    ax.plot([0, top], [0, top], "k--", lw=0.8, label="no change")
    ax.set_xlabel("first grasp")
    ax.set_ylabel("after re-grasping")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.suptitle("Grasp errors per trial (cf. deliverable D5.2, Figure 25)")
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=100)
    plt.close(fig)


def _grasp_picture(snapshot: Snapshot, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from remodel_tactile.plotting import LINE, ShapeOverlay, TrueWire, draw_tactile_map

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.5, 1]})
    if snapshot.image is not None:
        axes[0].imshow(snapshot.image)
    axes[0].set_title("camera: detected cable, spline and grasp frame")
    axes[0].axis("off")
    first = snapshot.first
    overlay = (
        ShapeOverlay(in_contact=first.in_contact, main_direction=first.main_direction, m=first.m, n=first.n)
        if first is not None
        else None
    )
    truth = TrueWire(snapshot.truth.offset_mm, snapshot.truth.angle_rad) if snapshot.truth else None
    refined = TrueWire(snapshot.estimate.offset_mm, snapshot.estimate.angle_rad) if snapshot.estimate else None
    assert snapshot.voltages is not None  # a picture is drawn only of a grasp with a tactile frame
    draw_tactile_map(axes[1], snapshot.voltages, mode=LINE, overlay=overlay, truth=truth, refined=refined,
                     title="tactile pad after the last re-grasp")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _trial_film(frames: list[FilmFrame], trial: int, path: Path) -> None:
    """An animated GIF of one trial: the camera and the pad side by side, the phase and the true error."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image as PILImage
    from remodel_tactile.plotting import MAP, TrueWire, draw_tactile_map

    pictures = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), gridspec_kw={"width_ratios": [1.33, 1]})
    for frame in frames:
        for ax in axes:
            ax.clear()
        if frame.image is not None:
            axes[0].imshow(frame.image)
        axes[0].axis("off")
        axes[0].set_title(f"trial {trial}, {frame.seconds:5.1f} s: {frame.phase}")
        truth = frame.truth if frame.truth is not None and frame.truth.in_contact else None
        if frame.voltages is not None:
            wire = TrueWire(truth.offset_mm, truth.angle_rad) if truth is not None else None
            position, angle = _truth_errors(truth)
            title = f"pad; true |n| {position:.2f} mm, |atan m| {angle:.3f} rad" if truth else "pad: no contact"
            draw_tactile_map(axes[1], frame.voltages, mode=MAP, truth=wire, title=title)
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=60)
        buffer.seek(0)
        pictures.append(PILImage.open(buffer).convert("P", palette=PILImage.Palette.ADAPTIVE))
    plt.close(fig)
    pictures[0].save(path, save_all=True, append_images=pictures[1:], duration=int(1000 / FILM_RATE_HZ), loop=0)


def run(args: argparse.Namespace) -> dict[str, float]:
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wall_start = time.monotonic()
    print(
        f"[1/4] calibrating the tactile estimator for finger {FINGER_ID} ({args.finger_model} model, "
        f"{args.calibration_poses} poses)",
        flush=True,
    )
    calibration = out / "tactile_calibration.json"
    save_calibration_file(
        calibration,
        calibrate_device_fingers(
            [FINGER_ID], args.seed, args.calibration_poses, finger_model=args.finger_model, progress=True
        ),
    )
    args.port_dir = tempfile.mkdtemp(prefix="remodel_grasp_demo_")
    config = cell_config(args, Path(args.port_dir), calibration)
    recording = f", recording every topic to {config.record_file}" if config.record_file else ""
    print(f"[2/4] starting the cell: {len(cell_nodes(config))} processes talking over DDS, devices on real ptys"
          f"{recording}", flush=True)  # fmt: skip
    with ProcessGroup(out / "logs") as group:
        start_cell(group, config)
        context = Context()
        rclpy.init(context=context)
        try:
            print(f"[3/4] {args.trials} grasp trials (camera pose first, then each grasp and its corrections)",
                  flush=True)  # fmt: skip
            trials, real_time_factor, pictures = run_trials(args, group, context)
        finally:
            rclpy.try_shutdown(context=context)
    pictures.draw(out)
    if config.record_file:  # the RViz / Foxglove views of the run, drawn from its recording
        render_cell_view(Path(config.record_file), out / "cell_view.png")
        render_cell_view(Path(config.record_file), out / "cell_view_rviz.png", view="rviz")
    figures = summary(trials)
    figures["wall_s"] = time.monotonic() - wall_start
    figures["real_time_factor"] = real_time_factor
    print("[4/4] results")
    print_table(figures)
    with open(out / "trials.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(asdict(trials[0]).keys()) if trials else ["index"])
        writer.writeheader()
        for trial in trials:
            writer.writerow(asdict(trial))
    if trials:
        _plots(trials, out)
    print(
        f"wrote {out / 'trials.csv'}, {out / 'errors.png'}, {out / 'grasp.png'}, {out / 'trial.gif'}"
        + (
            f", {config.record_file}, {out / 'cell_view.png'}, {out / 'cell_view_rviz.png'}"
            if config.record_file
            else ""
        )
        + f"; node logs in {out / 'logs'}"
    )
    rtf = figures["real_time_factor"]
    world = f"physics, real-time factor {rtf:.2f}" if math.isfinite(rtf) else args.world
    print(f"wall time {figures['wall_s']:.0f} s ({world})")
    return figures


def cell_config(
    args: argparse.Namespace, ports: Path, calibration: Path, coordinator: dict[str, ParamValue] | None = None
) -> CellConfig:
    """The cell of these options, its virtual ports in ``ports`` and the finger calibrated in ``calibration``."""
    record = getattr(args, "record", False)
    return config_from_args(
        args,
        record_file=str(Path(args.output_dir) / RECORDING) if record else "",
        tactile_port=str(ports / "ttyUSB0"),
        pg70_port=str(ports / "ttyUSB1"),
        finger_id=FINGER_ID,
        calibration_file=str(calibration),
        coordinator=dict(coordinator or {}),
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="grasp_demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", default="out", help="where the CSV, plots and logs go (default out/)")
    parser.add_argument("--trials", type=int, default=20, help="grasp trials (default 20, as in the deliverable)")
    parser.add_argument("--max-regrasps", type=int, default=5, help="re-grasps allowed per trial")
    # The cell's own settings, named as the parameters they set (remodel_bringup.cell.CellConfig).
    add_config_options(parser, skip=("tactile_port", "pg70_port", "finger_id", "calibration_file", "record_file"))
    parser.add_argument(
        "--record", action=argparse.BooleanOptionalAction, default=True,
        help=f"record every topic of the run to OUTPUT_DIR/{RECORDING}, an MCAP bag (default: record)",
    )  # fmt: skip
    parser.add_argument("--calibration-poses", type=int, default=300, help="poses for the tactile calibration")
    parser.add_argument("--trial-timeout-s", type=float, default=120.0, help="give a trial up after this long")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.trials < 1:
        print("[grasp_demo] error: --trials must be at least 1", file=sys.stderr)
        return 2
    try:
        run(args)
    except (RemodelError, KeyboardInterrupt) as exc:
        print(f"[grasp_demo] error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
