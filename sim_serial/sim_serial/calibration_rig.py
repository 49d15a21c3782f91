"""tactile_calibrate: a simulated bench rig for the wire estimators.

As on a real rig, a wire of known diameter is pressed on the pad at known
poses and forces (uniform over the pad; ``--near-goal-share`` puts a share of
them near the grasp goal); the frames are read through the real link (pseudo-terminal,
protocol, offset removal) and :func:`remodel_tactile.refined_fit.calibrate_finger`
learns the finger from them: the refined estimator's constants and the learned
estimator's response functions (remodel_tactile.learned_fit). The estimator never sees the
simulator's hidden parameters: only frames and the poses the rig set.
``--write-recording`` writes those frames and poses as a recording CSV
(remodel_tactile.recording), and ``--recording`` calibrates from any such file,
a real rig's included.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from remodel_common.errors import RemodelError
from remodel_common.progress import ProgressBar
from remodel_common.serial_transport import open_serial_port
from remodel_tactile.learned_fit import NEIGHBOUR_KINDS
from remodel_tactile.link import TactileLink
from remodel_tactile.offset import OffsetEstimator
from remodel_tactile.recording import check_for_calibration, read_recording, write_recording
from remodel_tactile.refined_fit import KnownContact, RefinedCalibration, calibrate_finger, save_calibration_file

from remodel_tactile import protocol as proto

from .finger_mechanics import FINGER_MODELS
from .tactile_physics import NO_CONTACT, WireContact
from .virtual_finger import VirtualTactileDevice

DEFAULT_DIAMETERS_MM = (1.0, 2.0, 2.5, 3.5)


# The rig's poses near the grasp goal: a little wider than where the re-grasp ends (1 mm, 0.05 rad).
NEAR_GOAL_OFFSET_MM = 1.5
NEAR_GOAL_ANGLE_RAD = 0.1


def random_poses(
    count: int,
    rng: np.random.Generator,
    diameters_mm: Sequence[float] = DEFAULT_DIAMETERS_MM,
    max_offset_mm: float = 8.0,
    max_angle_rad: float = 0.5,
    force_range_n: tuple[float, float] = (0.8, 4.0),
    near_goal_share: float = 0.0,
) -> list[WireContact]:
    """Poses a rig would visit: uniform offsets, angles and forces, the given wire diameters. Every
    ``1 / near_goal_share``-th pose (when above zero) lies near the grasp goal instead (offset within
    NEAR_GOAL_OFFSET_MM, angle within NEAR_GOAL_ANGLE_RAD), where the re-grasp decides."""
    every = round(1.0 / near_goal_share) if near_goal_share > 0.0 else 0
    poses = []
    for k in range(count):
        near = every > 0 and k % every == every - 1
        offset_mm = NEAR_GOAL_OFFSET_MM if near else max_offset_mm
        angle_rad = NEAR_GOAL_ANGLE_RAD if near else max_angle_rad
        poses.append(
            WireContact(
                offset_mm=float(rng.uniform(-offset_mm, offset_mm)),
                angle_rad=float(rng.uniform(-angle_rad, angle_rad)),
                diameter_mm=float(rng.choice(np.asarray(diameters_mm))),
                force_n=float(rng.uniform(*force_range_n)),
            )
        )
    return poses


def record_frames(
    device: VirtualTactileDevice,
    link: TactileLink,
    finger_id: str,
    poses: Sequence[WireContact],
    offset_samples: int = 50,
    frames_per_pose: int = 1,
    on_pose: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Offset-removed frames (volts), ``frames_per_pose`` averaged per pose, read through ``link``;
    ``on_pose(k)`` after the k-th pose (progress)."""
    finger = next(f for f in link.fingers if f.finger_id == finger_id)
    device.set_contact(NO_CONTACT, finger_id)
    offset = OffsetEstimator(offset_samples, finger.info.cell_count)
    while not offset.ready:
        for sample in link.poll([finger]):
            offset.update(proto.counts_to_volts(sample.counts))
    frames = np.empty((len(poses), finger.info.cell_count))
    for k, pose in enumerate(poses):
        device.set_contact(pose, finger_id)
        acc: list[np.ndarray] = []
        while len(acc) < frames_per_pose:
            for sample in link.poll([finger]):
                removed = offset.update(proto.counts_to_volts(sample.counts))
                assert removed is not None
                acc.append(removed)
        frames[k] = np.mean(acc, axis=0)
        if on_pose is not None:
            on_pose(k + 1)
    device.set_contact(NO_CONTACT, finger_id)
    return frames


@dataclass(frozen=True)
class RigOptions:
    """How the simulated rig records: the device (as ``tactile_device`` makes it with this seed and
    finger model), how many poses per finger and their seed, where its pty goes."""

    seed: int = 0
    pose_count: int = 300
    pose_seed: int = 1
    finger_model: str = "profile"
    port_dir: str | None = None
    # The share of the poses near the grasp goal (random_poses). Off by default: on the validation contacts
    # a quarter there made the learned estimate better near the goal (thick layer 0.018 -> 0.012 mm) but its
    # 2 sigma too narrow over the whole pad on the thick layer (95.0 -> 90.0 % of the offset errors inside).
    near_goal_share: float = 0.0


def record_device_fingers(
    finger_ids: Sequence[str], options: RigOptions, progress: bool = False
) -> dict[str, tuple[list[WireContact], np.ndarray]]:
    """Run the rig on a virtual device: per finger, the poses and their offset-removed frames (volts).
    ``progress``: a bar with the time left on stderr, per finger."""
    rng = np.random.default_rng(options.pose_seed)
    with tempfile.TemporaryDirectory(prefix="remodel_rig_", dir=options.port_dir) as tmp:
        port = str(Path(tmp) / "ttyUSB0")
        device = VirtualTactileDevice(port, list(finger_ids), seed=options.seed, finger_model=options.finger_model)
        with device:
            link = TactileLink(open_serial_port(port, 1_000_000), port, time.monotonic, reply_timeout_s=0.05)
            try:
                link.identify()
                result = {}
                for finger_id in finger_ids:
                    poses = random_poses(options.pose_count, rng, near_goal_share=options.near_goal_share)
                    bar = ProgressBar(f"rig: pressing {finger_id}", len(poses)) if progress else None
                    on_pose = bar.update if bar is not None else None
                    result[finger_id] = (poses, record_frames(device, link, finger_id, poses, on_pose=on_pose))
                return result
            finally:
                link.close()


def known_contacts(poses: Sequence[WireContact]) -> list[KnownContact]:
    return [KnownContact(p.offset_mm, p.angle_rad, p.diameter_mm, p.force_n) for p in poses]


def calibrate_device_fingers(
    finger_ids: Sequence[str],
    seed: int,
    pose_count: int = 300,
    pose_seed: int = 1,
    port_dir: str | None = None,
    finger_model: str = "profile",
    progress: bool = False,
) -> dict[str, RefinedCalibration]:
    """The rig's recordings (:func:`record_device_fingers`), each calibrated (``progress``: bars on stderr)."""
    options = RigOptions(seed, pose_count, pose_seed, finger_model, port_dir)  # near_goal_share: the default
    recorded = record_device_fingers(finger_ids, options, progress)
    return {fid: calibrate_finger(frames, known_contacts(poses)) for fid, (poses, frames) in recorded.items()}


def calibrate_recording(path: str) -> RefinedCalibration:
    """Calibrate from a recording file (a real rig's, or --write-recording's); RecordingError if it cannot."""
    recording = read_recording(path)
    check_for_calibration(recording)
    assert recording.poses is not None
    known = [KnownContact(*(float(v) for v in pose)) for pose in recording.poses]
    return calibrate_finger(recording.frames_v, known)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tactile_calibrate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="", help="calibration JSON to write (for wire_params_node)")
    parser.add_argument("--finger-ids", nargs="+", default=["F001"], help="finger IDs, as given to tactile_device")
    parser.add_argument("--seed", type=int, default=0, help="the tactile_device's seed (default 0)")
    parser.add_argument("--poses", type=int, default=300, help="poses recorded per finger (default 300)")
    parser.add_argument(
        "--near-goal-share",
        type=float,
        default=RigOptions.near_goal_share,
        help=f"share of the poses near the grasp goal (offset within {NEAR_GOAL_OFFSET_MM} mm, angle within "
        f"{NEAR_GOAL_ANGLE_RAD} rad), the rest over the whole pad (default {RigOptions.near_goal_share})",
    )
    parser.add_argument(
        "--finger-model", default="profile", choices=FINGER_MODELS, help="the tactile_device's finger_model"
    )
    parser.add_argument(
        "--write-recording",
        default="",
        metavar="FILE",
        help="also write the rig's frames and poses as a recording CSV (one finger)",
    )
    parser.add_argument(
        "--recording",
        default="",
        metavar="FILE",
        help="calibrate from this recording CSV instead of the simulated rig (its finger: the first --finger-ids)",
    )
    args = parser.parse_args(argv)
    if args.poses < 20:
        parser.error("--poses must be at least 20")
    if not 0.0 <= args.near_goal_share <= 0.5:
        parser.error(f"--near-goal-share {args.near_goal_share} is outside [0, 0.5]: the pad's range must stay covered")
    if not args.output and not args.write_recording:
        parser.error("give --output, --write-recording, or both")
    if args.write_recording and (args.recording or len(args.finger_ids) != 1):
        parser.error("--write-recording records one finger of the simulated rig: one --finger-ids, no --recording")
    try:
        start = time.monotonic()
        if args.recording:
            calibrations = {args.finger_ids[0]: calibrate_recording(args.recording)}
        else:
            options = RigOptions(
                seed=args.seed,
                pose_count=args.poses,
                finger_model=args.finger_model,
                near_goal_share=args.near_goal_share,
            )
            recorded = record_device_fingers(args.finger_ids, options, progress=True)
            if args.write_recording:
                poses, frames = recorded[args.finger_ids[0]]
                table = [[p.offset_mm, p.angle_rad, p.diameter_mm, p.force_n] for p in poses]
                write_recording(args.write_recording, frames, table)
                print(f"wrote {len(poses)} frames to {args.write_recording}")
            if args.output:
                print(f"fitting the calibration of {', '.join(recorded)}", file=sys.stderr, flush=True)
            calibrations = (
                {fid: calibrate_finger(frames, known_contacts(poses)) for fid, (poses, frames) in recorded.items()}
                if args.output
                else {}
            )
        if args.output:
            save_calibration_file(args.output, calibrations)
    except RemodelError as exc:
        print(f"[tactile_calibrate] error: {exc}", file=sys.stderr)
        return 1
    for finger_id, cal in calibrations.items():
        print(
            f"{finger_id}: profile exponent {cal.profile_exponent:.2f}, spread {cal.spread_mm:.2f} mm, "
            f"gains {min(cal.gains):.3f}..{max(cal.gains):.3f}, from {cal.frames_used} frames"
        )
        learned = cal.learned
        if learned is not None:
            # What the learned estimator took from the recording: its misfit, and how much of each kind of
            # neighbour's signal a cell reads (taken out of every frame before the fit).
            shares = (
                ", ".join(
                    f"{kind} {share:+.3f}" for kind, share in zip(NEIGHBOUR_KINDS, learned.neighbour_leak, strict=True)
                )
                if learned.neighbour_leak
                else "none"
            )
            # And the offset's bias its held-out frames showed (taken off every estimate), if any was worth it.
            bias = (
                f"up to {max(abs(v) for v in learned.offset_correction_mm):.3f} mm, taken off"
                if learned.offset_correction_mm
                else "none worth its noise"
            )
            # And how the misfit grows with a cell's signal (the final fit weights the cells by it).
            law = (
                f"{1000 * learned.misfit_floor_v:.1f} mV on weak cells, {100 * learned.misfit_per_signal:.1f} % of the "
                "reading on strong ones"
                if learned.misfit_per_signal
                else "even over the signal"
            )
            # And the cells the converter cut off in the recording (v01..v25 as its columns), whose cut-off
            # readings the learning and the fit leave out.
            cut = {
                side: ", ".join(f"v{cell + 1:02d}" for cell, _, s in learned.cut_off_levels_v if s == side)
                for side in (1, -1)
            }
            cut_offs = (
                "; ".join(f"{cells} at its {name}" for cells, name in ((cut[1], "top"), (cut[-1], "bottom")) if cells)
                + " (those readings left out)"
                if learned.cut_off_levels_v
                else "none"
            )
            print(
                f"{finger_id}: learned response, rms misfit {1000 * learned.rms_residual_v:.1f} mV ({law}), "
                f"neighbours' share {shares}, offset bias {bias}, converter cut-offs {cut_offs}"
            )
    if args.output:
        print(f"wrote {args.output} in {time.monotonic() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
