"""The best any wire estimator can do on a simulated finger: the Cramer-Rao bound of offset and angle.

Issue 14's accuracy targets are the same for every finger, but a noisier or flatter finger carries less
information about the wire. This bench says how much: for each contact it takes the finger's own
noise-free response (the simulator's, which no estimator has), its derivatives in offset, angle,
force and diameter (central differences), and the noise of the finger's ADC frames at rest (their
full covariance over --rest-frames frames, so a drift common to all cells counts as it should; where
the noise grows with the signal, as the profile model's 1 %, the bound is optimistic, and the table
gives the strongest cell's noise under a centred wire beside the noise at rest), and
inverts the Fisher information. Force and diameter are unknown to the estimator, so they are nuisance
parameters here too. The bound is what an unbiased estimator that knew the finger's exact response
would reach; an estimator that learns the response from a recording cannot beat it by much (only by
bias, e.g. a prior pulling toward the recording's poses). A target below the bound cannot be met on
that finger by any estimator.

Reported per finger: the MAE an estimator at the bound would have (sqrt(2/pi) times the bound's
standard deviation, averaged over the contacts) near the grasp goal (|offset| <= 1 mm, |angle| <= 0.05
rad) and over the whole range (offsets to +-8 mm, angles to +-0.5 rad; there the wires past the last
row of cells make the mean large, so the median is given too). Fingers: the device's presets
(sim_serial.finger_mechanics, seed 0 as bench/wire_accuracy.py's finger) and bench/foreign_fingers.py's
designs. Prints a table, then one JSON line.

    python bench/wire_bound.py [--finger NAME ...] [--contacts 200] [--contact-seed 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import time

import numpy as np
from foreign_fingers import DESIGNS, make_finger
from remodel_common.progress import ProgressBar
from remodel_tactile.protocol import counts_to_volts
from sim_serial.finger_mechanics import FINGER_MODELS, FingerModel, make_finger_model
from sim_serial.tactile_physics import NO_CONTACT, FingerPhysics, SiliconeModel, WireContact

# Issue 14's accuracy targets: offset MAE (mm) whole range and near the goal, angle MAE (rad).
TARGET_WHOLE_OFFSET_MM, TARGET_NEAR_OFFSET_MM, TARGET_ANGLE_RAD = 0.05, 0.03, 0.008
# Central-difference steps: small against the response's widths (mm), large against rounding.
STEPS = {"offset_mm": 0.02, "angle_rad": 0.002, "force_n": 0.02, "diameter_mm": 0.02}
MAE_PER_SIGMA = math.sqrt(2.0 / math.pi)  # the mean |error| of a Gaussian error, per standard deviation


def finger_of(name: str) -> FingerModel:
    if name in DESIGNS:
        return make_finger(name)
    if name == "profile":
        return FingerPhysics(seed=0, silicone=SiliconeModel(noise_fraction=0.01))
    return make_finger_model(name, seed=0)


def bound_sigmas(finger: FingerModel, contact: WireContact, noise_precision: np.ndarray) -> np.ndarray:
    """Standard deviations (offset mm, angle rad) at the Cramer-Rao bound, force and diameter unknown."""
    columns = []
    for field, step in STEPS.items():
        value = getattr(contact, field)
        up = finger.response_v(dataclasses.replace(contact, **{field: value + step}))
        down = finger.response_v(dataclasses.replace(contact, **{field: value - step}))
        columns.append((up - down) / (2.0 * step))
    jacobian = np.array(columns).T  # cells x parameters
    fisher = jacobian.T @ noise_precision @ jacobian
    covariance = np.linalg.pinv(fisher)
    return np.sqrt(np.maximum(np.diag(covariance)[:2], 0.0))


def contacts(count: int, rng: np.random.Generator, max_offset_mm: float, max_angle_rad: float) -> list[WireContact]:
    """Like bench/wire_accuracy.py's contacts, but diameters over their whole range (1 to 3.5 mm), not the
    three wires: the bound is a smooth function of the diameter, and the estimator is not told it."""
    return [
        WireContact(
            offset_mm=float(rng.uniform(-max_offset_mm, max_offset_mm)),
            angle_rad=float(rng.uniform(-max_angle_rad, max_angle_rad)),
            diameter_mm=float(rng.uniform(1.0, 3.5)),
            force_n=float(rng.uniform(1.0, 4.0)),
        )
        for _ in range(count)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    names = ("profile", *(m for m in FINGER_MODELS if m != "profile"), *DESIGNS)
    parser.add_argument("--finger", nargs="*", choices=names, default=list(names), help="fingers to bound")
    parser.add_argument("--contacts", type=int, default=200, help="contacts near the goal and over the range each")
    parser.add_argument("--rest-frames", type=int, default=500, help="frames at rest for the noise covariance")
    parser.add_argument("--contact-seed", type=int, default=5)
    args = parser.parse_args()
    if args.contacts < 10 or args.rest_frames < 100:
        parser.error("--contacts needs at least 10 and --rest-frames at least 100")
    start = time.monotonic()
    results: dict[str, dict[str, float]] = {}
    progress = ProgressBar("bounds", len(args.finger) * 2 * args.contacts)
    done = 0
    for name in args.finger:
        finger = finger_of(name)
        rng = np.random.default_rng(args.contact_seed)
        rest = np.array([counts_to_volts(finger.sample_counts(NO_CONTACT, rng)) for _ in range(args.rest_frames)])
        precision = np.linalg.pinv(np.cov(rest.T))
        # The bound takes the noise at rest; where it grows with the signal, the bound is optimistic: the
        # strongest cell's noise under a centred wire says by how much.
        pressed = WireContact(offset_mm=0.0, angle_rad=0.0, diameter_mm=2.5, force_n=2.5)
        frames = np.array([counts_to_volts(finger.sample_counts(pressed, rng)) for _ in range(args.rest_frames)])
        strongest = int(np.argmax(np.abs(frames.mean(axis=0) - rest.mean(axis=0))))
        row: dict[str, float] = {
            "noise_mv": float(1000.0 * np.sqrt(np.mean(np.var(rest, axis=0)))),
            "noise_strongest_cell_pressed_mv": float(1000.0 * np.std(frames[:, strongest])),
        }
        for label, max_offset_mm, max_angle_rad in (("near", 1.0, 0.05), ("whole", 8.0, 0.5)):
            sigmas = []
            for contact in contacts(args.contacts, rng, max_offset_mm, max_angle_rad):
                sigmas.append(bound_sigmas(finger, contact, precision))
                done += 1
                progress.update(done, name)
            mae = MAE_PER_SIGMA * np.asarray(sigmas)
            row[f"{label}_offset_mae_mm"] = float(mae[:, 0].mean())
            row[f"{label}_angle_mae_rad"] = float(mae[:, 1].mean())
            row[f"{label}_offset_mae_median_mm"] = float(np.median(mae[:, 0]))
            row[f"{label}_angle_mae_median_rad"] = float(np.median(mae[:, 1]))
        results[name] = row
    print(f"Cramer-Rao bound as MAE (force and diameter unknown); {args.contacts} contacts per set")
    print(
        f"{'finger':>22} {'noise':>8} {'pressed':>8} {'near offset':>12} {'near angle':>11} {'whole offset':>13}"
        f" {'(median)':>9} {'whole angle':>12}"
    )
    below: dict[str, list[str]] = {}
    for name, row in results.items():
        print(
            f"{name:>22} {row['noise_mv']:6.2f}mV {row['noise_strongest_cell_pressed_mv']:6.2f}mV"
            f" {row['near_offset_mae_mm']:9.4f} mm"
            f" {row['near_angle_mae_rad']:8.5f} rd"
            f" {row['whole_offset_mae_mm']:10.4f} mm {row['whole_offset_mae_median_mm']:9.4f}"
            f" {row['whole_angle_mae_rad']:9.5f} rd"
        )
        unreachable = [
            f"{key} bound {row[key]:.4g} >= target {target}"
            for key, target in (
                ("near_offset_mae_mm", TARGET_NEAR_OFFSET_MM),
                ("near_angle_mae_rad", TARGET_ANGLE_RAD),
                ("whole_offset_mae_median_mm", TARGET_WHOLE_OFFSET_MM),
                ("whole_angle_mae_median_rad", TARGET_ANGLE_RAD),
            )
            if row[key] >= target
        ]
        below[name] = unreachable
        if unreachable:
            print(f"{'':>22}   targets at or below the bound: {'; '.join(unreachable)}")
    print(
        json.dumps(
            {
                "bench": "wire_bound",
                "contacts": args.contacts,
                "contact_seed": args.contact_seed,
                "fingers": results,
                "targets_at_or_below_bound": below,
                "seconds": round(time.monotonic() - start, 1),
                "machine": platform.machine(),
            }
        )
    )


if __name__ == "__main__":
    main()
