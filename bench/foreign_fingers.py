"""The learned wire estimator on fingers that are not the device's presets (issue 14's generality check).

Issue 14's targets will be checked on a finger model nobody on the project wrote. This bench stands in
for that as well as the project can: fingers of another family (sim_serial.foundation_finger: a pad
on an elastic foundation, crowned, with exponential optics, diagonal crosstalk and a common drift)
and mechanical designs whose constants lie outside the presets' (sim_serial.finger_mechanics), and a
preset's pad on cells that rest high in the converter's range, so that firm presses are cut off at its
top (ADC_CLIPPING_DESIGNS). Each is
calibrated as tactile_calibrate calibrates the learned estimator (learn_response, the part of
calibrate_finger it uses, on --calibration-poses rig poses, sampled in-process, not through a pty),
then tested on --contacts fresh contacts over the whole range and --near-goal-contacts near the grasp
goal; offset and angle MAE and p95, and the share of errors inside the reported 2 sigma, against
issue 14's targets.

These designs are a validation set, not a test: the amplitude prior's weight
(remodel_tactile.learned_fit.AMPLITUDE_PRIOR_WEIGHT) was chosen on them and on the presets' validation
contacts (docs/BENCHMARKS.md). Prints a table, then one JSON line.

    python bench/foreign_fingers.py [--design NAME ...] [--amplitude-prior-weight W] [--contact-seed 4242]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from remodel_common.progress import ProgressBar
from remodel_tactile.learned_fit import AMPLITUDE_PRIOR_WEIGHT, LearnedWireEstimator, learn_response
from remodel_tactile.protocol import ADC_MAX_COUNT, counts_to_volts
from sim_serial.calibration_rig import random_poses
from sim_serial.finger_mechanics import OUTSIDE_PRESETS, PRESETS, MechanicalFinger
from sim_serial.foundation_finger import FOUNDATION_DESIGNS, FoundationFinger
from sim_serial.tactile_physics import NO_CONTACT, WireContact
from wire_accuracy import contacts

# A preset's pad on a board whose cells rest high in the converter's range (2.0 to 2.6 V instead of 0.45
# to 1.2): a firm press drives the cells under the wire to 3.3 V, the 12-bit ADC's top, and their readings
# are cut off there, as a lab that turns its LEDs up for sensitivity would find (session 41).
ADC_CLIPPING_DESIGNS = {"thick_layer_adc_clipping": ("thick_layer", (2.0, 2.6))}
DESIGNS = (*FOUNDATION_DESIGNS, *OUTSIDE_PRESETS, *ADC_CLIPPING_DESIGNS)
FINGER_SEED = 3
ADC_TOP_V = float(counts_to_volts(np.array([ADC_MAX_COUNT]))[0])


def make_finger(design: str) -> FoundationFinger | MechanicalFinger:
    if design in FOUNDATION_DESIGNS:
        return FoundationFinger(FOUNDATION_DESIGNS[design], seed=FINGER_SEED)
    if design in ADC_CLIPPING_DESIGNS:
        preset, baselines_v = ADC_CLIPPING_DESIGNS[design]
        return MechanicalFinger(PRESETS[preset], seed=FINGER_SEED, baseline_range_v=baselines_v)
    return MechanicalFinger(OUTSIDE_PRESETS[design], seed=FINGER_SEED)


def measure(design: str, args: argparse.Namespace) -> dict[str, float]:
    finger = make_finger(design)
    rng = np.random.default_rng(args.contact_seed)

    def frame(contact: WireContact) -> np.ndarray:
        return counts_to_volts(finger.sample_counts(contact, rng)).astype(np.float64)

    rest = np.mean([frame(NO_CONTACT) for _ in range(50)], axis=0)
    rig = random_poses(args.calibration_poses, rng)
    frames = np.array([frame(c) - rest for c in rig])
    poses = np.array([[c.offset_mm, c.angle_rad] for c in rig])
    # What calibrate_finger learns for the learned estimator, with the prior's weight asked for.
    estimator = LearnedWireEstimator(learn_response(frames, poses, amplitude_prior_weight=args.amplitude_prior_weight))
    # Readings at the converter's top (cut off): none on a finger whose cells rest low in its range.
    result: dict[str, float] = {"rig_share_at_adc_top": float(np.mean(frames + rest >= ADC_TOP_V - 1e-9))}
    for region, truth in (
        ("whole", contacts(args.contacts, rng)),
        ("near", contacts(args.near_goal_contacts, rng, max_offset_mm=1.0, max_angle_rad=0.05)),
    ):
        rows = []
        for contact in truth:
            fit = estimator.estimate(frame(contact) - rest)
            if fit.in_contact:
                rows.append(
                    (
                        fit.offset_mm - contact.offset_mm,
                        fit.angle_rad - contact.angle_rad,
                        fit.offset_std_mm,
                        fit.angle_std_rad,
                    )
                )
        errors = np.array(rows)
        offset_err, angle_err = np.abs(errors[:, 0]), np.abs(errors[:, 1])
        result |= {
            f"{region}_found": len(rows) / len(truth),
            f"{region}_offset_mae_mm": float(offset_err.mean()),
            f"{region}_offset_p95_mm": float(np.percentile(offset_err, 95)),
            f"{region}_angle_mae_rad": float(angle_err.mean()),
            f"{region}_angle_p95_rad": float(np.percentile(angle_err, 95)),
            f"{region}_offset_inside_2sigma": float(np.mean(offset_err <= 2 * errors[:, 2])),
            f"{region}_angle_inside_2sigma": float(np.mean(angle_err <= 2 * errors[:, 3])),
        }
    return result


def misses(r: dict[str, float]) -> list[str]:
    """Issue 14's targets this design misses."""
    out = []
    for key, limit in (
        ("whole_offset_mae_mm", 0.05),
        ("near_offset_mae_mm", 0.03),
        ("whole_angle_mae_rad", 0.008),
        ("near_angle_mae_rad", 0.008),
        ("whole_offset_p95_mm", 0.15),
        ("near_offset_p95_mm", 0.15),
        ("whole_angle_p95_rad", 0.02),
        ("near_angle_p95_rad", 0.02),
    ):
        if r[key] > limit:
            out.append(f"{key} {r[key]:.4g} > {limit}")
    for key in ("whole_offset", "whole_angle", "near_offset", "near_angle"):
        share = r[f"{key}_inside_2sigma"]
        if not 0.90 <= share <= 0.98:
            out.append(f"{key} inside 2 sigma {100 * share:.1f} %")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--design", nargs="*", choices=DESIGNS, default=list(DESIGNS))
    parser.add_argument("--calibration-poses", type=int, default=400)
    parser.add_argument("--contacts", type=int, default=1000)
    parser.add_argument("--near-goal-contacts", type=int, default=500)
    parser.add_argument("--contact-seed", type=int, default=4242, help="seed of the rig poses, contacts and noise")
    parser.add_argument(
        "--amplitude-prior-weight",
        type=float,
        default=AMPLITUDE_PRIOR_WEIGHT,
        help=f"the learned response's amplitude prior (default {AMPLITUDE_PRIOR_WEIGHT}; 0: amplitudes free)",
    )
    args = parser.parse_args()
    start = time.monotonic()
    bar = ProgressBar("foreign_fingers", len(args.design))
    results = {}
    for done, design in enumerate(args.design, 1):
        results[design] = measure(design, args)
        bar.update(done, design)
    print(
        f"learned estimator on fingers that are not the presets: {args.calibration_poses} rig poses, "
        f"{args.contacts} contacts over the pad, {args.near_goal_contacts} near the goal, "
        f"amplitude prior weight {args.amplitude_prior_weight:g}"
    )
    print(
        f"{'design':>24} {'region':>6} {'offset MAE':>11} {'p95':>8} {'angle MAE':>10} {'p95':>8} {'2 sigma':>12} "
        f"{'found':>6}"
    )
    for design, r in results.items():
        for region in ("whole", "near"):
            print(
                f"{design:>24} {region:>6} {r[f'{region}_offset_mae_mm']:9.4f}mm {r[f'{region}_offset_p95_mm']:6.3f}mm "
                f"{r[f'{region}_angle_mae_rad']:8.5f}rad {r[f'{region}_angle_p95_rad']:6.4f}rad "
                f"{100 * r[f'{region}_offset_inside_2sigma']:5.1f}/{100 * r[f'{region}_angle_inside_2sigma']:4.1f}% "
                f"{100 * r[f'{region}_found']:5.1f}%"
            )
    for design, r in results.items():
        missed = misses(r)
        print(f"{design}: " + ("every target met" if not missed else "misses " + "; ".join(missed)))
    print(
        json.dumps(
            {
                "bench": "foreign_fingers",
                "amplitude_prior_weight": args.amplitude_prior_weight,
                "contact_seed": args.contact_seed,
                "calibration_poses": args.calibration_poses,
                "designs": results,
                "targets_missed": {d: misses(r) for d, r in results.items()},
                "seconds": round(time.monotonic() - start, 1),
                "machine": platform.processor() or platform.machine(),
            }
        )
    )


if __name__ == "__main__":
    main()
