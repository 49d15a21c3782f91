"""Wire-fit accuracy and speed: Algorithm 1 of D5.2 against the refined and the learned estimators.

Contacts: wires of 1, 2.5 and 3.5 mm, offsets up to +-8 mm, angles up to
+-0.5 rad, forces 1 to 4 N, on one simulated finger of the model --finger:
``profile`` (the response-profile model, 1 % noise), or a mechanical preset of
sim_serial.finger_mechanics (an elastic layer on a board, photo-reflector optics;
see docs/tactile_finger_models.md). The estimators are first calibrated on
the simulated bench rig (--calibration-poses of its own poses, read through a
real pty); the test contacts are new: --contacts over the whole range and
--near-goal-contacts near the grasp goal (|offset| <= 1 mm, |angle| <= 0.05 rad),
where the re-grasp decides, and --tilted-contacts near the goal whose load varies
along the wire (WireContact.load_tilt uniform in +-0.3, as a cable pulled to one
side presses one end of the chord harder). Prints a summary, then one JSON line.

    python bench/wire_accuracy.py [--finger profile] [--contacts 1000] [--seed 0] [--contact-seed 12345]
                                  [--figure wire_accuracy.png]

--figure also draws, for the learned estimator, where over the pad its errors lie (beside Algorithm
1's) and how its reported deviation holds: the share of errors inside k sigma for every k.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import time
from pathlib import Path

import numpy as np
from remodel_common.progress import ProgressBar
from remodel_tactile.learned_fit import LearnedWireEstimator
from remodel_tactile.protocol import counts_to_volts
from remodel_tactile.refined_fit import RefinedWireEstimator, calibrate_finger
from remodel_tactile.wire_fit import SeedWireEstimator
from sim_serial.calibration_rig import RigOptions, known_contacts, record_device_fingers
from sim_serial.finger_mechanics import FINGER_MODELS, FingerModel, make_finger_model
from sim_serial.tactile_physics import NO_CONTACT, FingerPhysics, SiliconeModel, WireContact

DIAMETERS_MM = (1.0, 2.5, 3.5)


def contacts(
    count: int, rng: np.random.Generator, max_offset_mm: float = 8.0, max_angle_rad: float = 0.5
) -> list[WireContact]:
    return [
        WireContact(
            offset_mm=float(rng.uniform(-max_offset_mm, max_offset_mm)),
            angle_rad=float(rng.uniform(-max_angle_rad, max_angle_rad)),
            diameter_mm=float(rng.choice(DIAMETERS_MM)),
            force_n=float(rng.uniform(1, 4)),
        )
        for _ in range(count)
    ]


def time_per_frame_us(estimate, frames, repeats: int = 7) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for frame in frames:
            estimate(frame)
        best = min(best, (time.perf_counter() - start) / len(frames))
    return best * 1e6


@dataclasses.dataclass(frozen=True)
class LearnedErrors:
    """The learned estimate on one set of contacts, where it found the wire: the true poses (mm, rad), the
    signed errors (estimate - truth) and the reported standard deviations."""

    true_offset_mm: np.ndarray
    true_angle_rad: np.ndarray
    offset_error_mm: np.ndarray
    angle_error_rad: np.ndarray
    offset_std_mm: np.ndarray
    angle_std_rad: np.ndarray


def draw_figure(
    path: Path,
    finger: str,
    sets: dict[str, LearnedErrors],
    seed_true_offset_mm: np.ndarray,
    seed_offset_error_mm: np.ndarray,
) -> None:
    """Four panels: the learned estimate's |offset| and |angle| error over the pad (the whole-range set),
    both estimators' offset error against the wire's offset, and the share of errors inside k reported
    sigma against k for every set (a Gaussian's share drawn for comparison; the target band at 2 sigma)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    whole = sets["whole"]
    fig, axes = plt.subplots(2, 3, figsize=(17, 9.5))
    for ax, error, unit, name in (
        (axes[0, 0], np.abs(whole.offset_error_mm), "mm", "offset"),
        (axes[0, 1], np.abs(whole.angle_error_rad), "rad", "angle"),
    ):
        low = max(float(np.percentile(error, 1)), 1e-6)
        points = ax.scatter(
            whole.true_offset_mm,
            whole.true_angle_rad,
            c=np.maximum(error, low),
            s=9,
            cmap=plt.get_cmap("viridis", 8),  # eight levels: easier to read off, and a small PNG
            norm=LogNorm(vmin=low, vmax=max(float(error.max()), low * 10)),
        )
        fig.colorbar(points, ax=ax, label=f"|{name} error| ({unit})")
        ax.add_patch(Rectangle((-1.0, -0.05), 2.0, 0.1, fill=False, edgecolor="red", linewidth=1.2))
        ax.set_xlabel("true offset (mm)")
        ax.set_ylabel("true angle (rad)")
        ax.set_title(f"learned estimate: |{name} error| over the pad\n(red box: near the goal)")
    ax = axes[1, 0]
    found = np.isfinite(seed_offset_error_mm)
    ax.scatter(
        seed_true_offset_mm[found], np.abs(seed_offset_error_mm[found]) + 1e-5, s=6, color="tab:red",
        alpha=0.5, label="Algorithm 1",
    )  # fmt: skip
    ax.scatter(
        whole.true_offset_mm, np.abs(whole.offset_error_mm) + 1e-5, s=6, color="tab:blue", alpha=0.5,
        label="learned",
    )  # fmt: skip
    ax.axhline(0.05, color="black", linestyle="--", linewidth=1, label="target MAE, whole range (0.05 mm)")
    ax.set_yscale("log")
    ax.set_xlabel("true offset (mm)")
    ax.set_ylabel("|offset error| (mm)")
    ax.set_title("offset error against the wire's offset (whole range)")
    ax.legend(loc="lower right", fontsize=8)
    # Near the goal, signed: a bias that the whole range's scatter hides shows as a trend.
    for ax, truth_of, error_of, unit, name in (
        (axes[0, 2], lambda e: e.true_offset_mm, lambda e: e.offset_error_mm, "mm", "offset"),
        (axes[1, 1], lambda e: e.true_angle_rad, lambda e: e.angle_error_rad, "rad", "angle"),
    ):
        for set_name, colour in (("near", "tab:orange"), ("tilted", "tab:purple")):
            if set_name in sets:
                ax.scatter(
                    truth_of(sets[set_name]), error_of(sets[set_name]), s=6, color=colour, alpha=0.5,
                    label=f"{set_name} ({sets[set_name].true_offset_mm.size})",
                )  # fmt: skip
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_xlabel(f"true {name} ({unit})")
        ax.set_ylabel(f"{name} error, estimate - truth ({unit})")
        ax.set_title(f"near the goal: the {name} error against the true {name}")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    ax = axes[1, 2]
    k = np.linspace(0.0, 4.0, 161)
    gaussian = np.array([math.erf(v / math.sqrt(2.0)) for v in k])
    ax.plot(k, 100 * gaussian, color="black", linewidth=0.8, label="a Gaussian error with that sigma")
    ax.fill_between([1.95, 2.05], 90, 98, color="green", alpha=0.3, label="target at 2 sigma: 90 to 98 %")
    for (name, errors), colour in zip(sets.items(), ("tab:blue", "tab:orange", "tab:purple"), strict=False):
        for ratio, style, what in (
            (np.abs(errors.offset_error_mm) / errors.offset_std_mm, "-", "offset"),
            (np.abs(errors.angle_error_rad) / errors.angle_std_rad, "--", "angle"),
        ):
            share = 100 * np.mean(ratio[None, :] <= k[:, None], axis=1)
            ax.plot(k, share, style, color=colour, label=f"{name}, {what}")
    ax.set_xlabel("k: |error| / reported sigma")
    ax.set_ylabel("errors inside k sigma (%)")
    ax.set_title("does the reported sigma hold? (solid: offset, dashed: angle)")
    ax.set_xlim(0, 4)
    ax.set_ylim(0, 101)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle(f"bench/wire_accuracy.py, finger model '{finger}': the learned estimator on fresh contacts")
    fig.tight_layout()
    fig.savefig(path, dpi=75)
    plt.close(fig)
    # A palette of 256 colours keeps the file about a third the size, the picture alike.
    from PIL import Image

    with Image.open(path) as picture:
        palette = picture.convert("RGB").quantize(colors=256)
    palette.save(path, optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--contacts", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="the finger's seed (as tactile_device --seed)")
    parser.add_argument("--calibration-poses", type=int, default=400)
    parser.add_argument("--near-goal-contacts", type=int, default=500)
    parser.add_argument(
        "--tilted-contacts", type=int, default=500, help="near the goal, the load tilted along the wire by up to 0.3"
    )
    parser.add_argument("--finger", default="profile", choices=FINGER_MODELS, help="the simulated finger's model")
    parser.add_argument(
        "--contact-seed",
        type=int,
        default=12345,
        help="seed of the test contacts and their noise (default 12345, the reported figures); another seed "
        "draws a fresh set, for choosing on a validation draw that the reported figures never saw",
    )
    parser.add_argument(
        "--figure",
        type=Path,
        help="also draw the learned estimate's errors over the pad and its sigma's coverage into this PNG",
    )
    args = parser.parse_args()

    start = time.monotonic()
    stages = ProgressBar("wire_accuracy", 5)
    options = RigOptions(seed=args.seed, pose_count=args.calibration_poses, pose_seed=1, finger_model=args.finger)
    rig_contacts, rig_frames = record_device_fingers(["F001"], options)["F001"]
    # As tactile_calibrate: the refined estimator's constants and the learned response, from the same frames.
    calibration = calibrate_finger(rig_frames, known_contacts(rig_contacts))
    assert calibration.learned is not None
    calibration_s = time.monotonic() - start
    stages.update(1, "calibrated; drawing frames")
    # The same finger as the rig's device: finger index 0 of a device with this seed.
    physics: FingerModel = (
        FingerPhysics(seed=args.seed * 1009, silicone=SiliconeModel(noise_fraction=0.01))
        if args.finger == "profile"
        else make_finger_model(args.finger, seed=args.seed * 1009)
    )
    rng = np.random.default_rng(args.contact_seed)
    offset = counts_to_volts(np.mean([physics.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    near = contacts(args.near_goal_contacts, rng, max_offset_mm=1.0, max_angle_rad=0.05)
    truth = contacts(args.contacts, rng)
    frames = np.array([counts_to_volts(physics.sample_counts(c, rng)) - offset for c in truth], dtype=np.float64)
    near_frames = np.array([counts_to_volts(physics.sample_counts(c, rng)) - offset for c in near], dtype=np.float64)
    # Drawn last, so that the contacts above stay those of earlier runs.
    tilted = [
        dataclasses.replace(c, load_tilt=float(rng.uniform(-0.3, 0.3)))
        for c in contacts(args.tilted_contacts, rng, max_offset_mm=1.0, max_angle_rad=0.05)
    ]
    tilted_frames = np.array([counts_to_volts(physics.sample_counts(c, rng)) - offset for c in tilted])

    stages.update(2, "Algorithm 1 and refined fits")
    seed_est = SeedWireEstimator()
    refined_est = RefinedWireEstimator(calibration)
    refined_est.estimate(frames[0])  # compile outside the timing
    seed_fits = [seed_est.estimate(f) for f in frames]
    refined_fits = [refined_est.estimate(f) for f in frames]

    def errors(fits, attr):  # type: ignore[no-untyped-def]
        return np.array(
            [
                abs(getattr(f, attr) - getattr(c, attr)) if f.in_contact else np.nan
                for f, c in zip(fits, truth, strict=True)
            ]
        )

    def near_errors(estimate, frame_set=near_frames, truth_set=near):  # type: ignore[no-untyped-def]
        fits = [estimate(f) for f in frame_set]
        return tuple(
            np.array(
                [
                    abs(getattr(f, attr) - getattr(c, attr)) if f.in_contact else np.nan
                    for f, c in zip(fits, truth_set, strict=True)
                ]
            )
            for attr in ("offset_mm", "angle_rad")
        )

    stages.update(3, "near-goal fits")
    near_seed_off, near_seed_ang = near_errors(seed_est.estimate)
    near_ref_off, near_ref_ang = near_errors(refined_est.estimate)
    seed_off, seed_ang = errors(seed_fits, "offset_mm"), errors(seed_fits, "angle_rad")
    ref_off, ref_ang = errors(refined_fits, "offset_mm"), errors(refined_fits, "angle_rad")
    diam = np.array([abs(f.diameter_mm - c.diameter_mm) for f, c in zip(refined_fits, truth, strict=True)])
    force = np.array([abs(f.force_n - c.force_n) / c.force_n for f, c in zip(refined_fits, truth, strict=True)])
    # The learned-response estimator (wire_params_node's default), from the same calibration.
    learned_est = LearnedWireEstimator(calibration.learned)

    # Contacts the learned fit answered "no wire" on, per set (every test contact has a wire on the pad).
    learned_no_wire: dict[str, int] = {}
    learned_sets: dict[str, LearnedErrors] = {}

    def learned_errors(frame_set, truth_set, name, estimator=learned_est):  # type: ignore[no-untyped-def]
        fits = [estimator.estimate(f) for f in frame_set]
        pairs = [(f, c) for f, c in zip(fits, truth_set, strict=True) if f.in_contact]
        learned_no_wire[name] = len(fits) - len(pairs)
        learned_sets[name] = LearnedErrors(
            *(
                np.array(values)
                for values in (
                    [c.offset_mm for _, c in pairs],
                    [c.angle_rad for _, c in pairs],
                    [f.offset_mm - c.offset_mm for f, c in pairs],
                    [f.angle_rad - c.angle_rad for f, c in pairs],
                    [f.offset_std_mm for f, _ in pairs],
                    [f.angle_std_rad for f, _ in pairs],
                )
            )
        )
        found = learned_sets[name]
        offset_err, angle_err = np.abs(found.offset_error_mm), np.abs(found.angle_error_rad)
        inside = (
            float(np.mean(offset_err <= 2 * found.offset_std_mm)),
            float(np.mean(angle_err <= 2 * found.angle_std_rad)),
        )
        return offset_err, angle_err, inside

    stages.update(4, "learned fits and timing")
    learn_off, learn_ang, learn_inside = learned_errors(frames, truth, "whole")
    near_learn_off, near_learn_ang, near_learn_inside = learned_errors(near_frames, near, "near")
    tilt_learn_off, tilt_learn_ang, tilt_learn_inside = learned_errors(tilted_frames, tilted, "tilted")
    even_est = LearnedWireEstimator(calibration.learned, follow_load_tilt=False)
    tilt_even_off, tilt_even_ang, _ = learned_errors(tilted_frames, tilted, "tilted_even_load", even_est)
    tilt_seed_off, tilt_seed_ang = near_errors(seed_est.estimate, tilted_frames, tilted)
    # wire_params_node has Algorithm 1's fit of each frame already: time the learned estimate given it.
    # (Row views of an array are new objects at each iteration: pair each frame with its seed explicitly.)
    with_seeds = [(frame, seed_est.estimate(frame)) for frame in frames]
    learned_us = time_per_frame_us(lambda pair: learned_est.estimate(pair[0], seed=pair[1]), with_seeds)
    # How often the refined estimate's reported uncertainty holds: |error| inside 2 sigma.
    inside = []
    for frame, fit, c in zip(frames, refined_fits, truth, strict=True):
        if fit.in_contact:
            offset_std, angle_std = refined_est.uncertainty(frame, fit)
            inside.append(
                (abs(fit.offset_mm - c.offset_mm) <= 2 * offset_std, abs(fit.angle_rad - c.angle_rad) <= 2 * angle_std)
            )
    inside_2sigma = np.mean(np.asarray(inside, dtype=float), axis=0) if inside else np.array([np.nan, np.nan])
    seed_us = time_per_frame_us(seed_est.estimate, frames)
    refined_us = time_per_frame_us(refined_est.estimate, frames)
    per_diameter = {}
    for d in DIAMETERS_MM:
        sel = np.array([c.diameter_mm == d for c in truth])
        per_diameter[d] = (
            np.nanmean(seed_off[sel]),
            np.nanmean(ref_off[sel]),
            np.nanmean(seed_ang[sel]),
            np.nanmean(ref_ang[sel]),
        )

    stages.update(5, "done")
    print(
        f"wire accuracy, finger model '{args.finger}': {args.contacts} contacts, diameters {DIAMETERS_MM} mm, "
        f"offsets +-8 mm, angles +-0.5 rad; both estimators calibrated on {args.calibration_poses} rig poses "
        f"in {calibration_s:.1f} s"
    )
    print(f"{'':>12} {'offset MAE':>11} {'offset p95':>11} {'angle MAE':>10} {'angle p95':>10} {'us/frame':>9}")
    for name, off, ang, us in (("Algorithm 1", seed_off, seed_ang, seed_us), ("refined", ref_off, ref_ang, refined_us)):
        print(
            f"{name:>12} {np.nanmean(off):9.3f}mm {np.nanpercentile(off, 95):9.3f}mm {np.nanmean(ang):8.4f}rad "
            f"{np.nanpercentile(ang, 95):8.4f}rad {us:9.1f}"
        )
    print(
        f"near the goal ({args.near_goal_contacts} contacts, |offset| <= 1 mm, |angle| <= 0.05 rad): offset MAE "
        f"Algorithm 1 {np.nanmean(near_seed_off):.3f} mm, refined {np.nanmean(near_ref_off):.3f} mm; angle MAE "
        f"{np.nanmean(near_seed_ang):.4f} rad, {np.nanmean(near_ref_ang):.4f} rad"
    )
    print(
        f"refined errors inside the reported 2 sigma: offset {inside_2sigma[0] * 100:.1f} %, "
        f"angle {inside_2sigma[1] * 100:.1f} % (target 90 to 98 %)"
    )
    print(
        f"learned response (wire_params_node's default): offset MAE {np.mean(learn_off):.3f} mm "
        f"(p95 {np.percentile(learn_off, 95):.3f}), angle MAE {np.mean(learn_ang):.4f} rad "
        f"(p95 {np.percentile(learn_ang, 95):.4f}); near the goal {np.mean(near_learn_off):.3f} mm, "
        f"{np.mean(near_learn_ang):.4f} rad; inside 2 sigma: offset {learn_inside[0] * 100:.1f} %, angle "
        f"{learn_inside[1] * 100:.1f} % (near the goal {near_learn_inside[0] * 100:.1f} / "
        f"{near_learn_inside[1] * 100:.1f} %); {learned_us:.1f} us a frame beside Algorithm 1's fit"
    )
    print(
        f"near the goal, the load tilted along the wire ({args.tilted_contacts} contacts, tilt up to 0.3): offset / "
        f"angle MAE Algorithm 1 {np.nanmean(tilt_seed_off):.3f} mm / {np.nanmean(tilt_seed_ang):.4f} rad, learned "
        f"{np.mean(tilt_learn_off):.3f} mm / {np.mean(tilt_learn_ang):.4f} rad (inside 2 sigma "
        f"{tilt_learn_inside[0] * 100:.1f} / {tilt_learn_inside[1] * 100:.1f} %), learned assuming an even load "
        f"{np.mean(tilt_even_off):.3f} mm / {np.mean(tilt_even_ang):.4f} rad"
    )
    for d, (so, ro, sa, ra) in per_diameter.items():
        print(f"  {d} mm wire: offset MAE {so:.3f} -> {ro:.3f} mm, angle MAE {sa:.4f} -> {ra:.4f} rad")
    print(
        f"refined diameter MAE {diam.mean():.3f} mm, force relative error {np.mean(force) * 100:.1f} %; "
        f"no-contact answers: Algorithm 1 {int(np.isnan(seed_off).sum())}, refined {int(np.isnan(ref_off).sum())}, "
        f"learned {learned_no_wire['whole']} (near the goal: Algorithm 1 {int(np.isnan(near_seed_off).sum())}, "
        f"learned {learned_no_wire['near']}; tilted {int(np.isnan(tilt_seed_off).sum())}, {learned_no_wire['tilted']})"
    )
    if args.figure is not None:
        draw_figure(
            args.figure,
            args.finger,
            {name: learned_sets[name] for name in ("whole", "near", "tilted")},
            np.array([c.offset_mm for c in truth]),
            np.array(
                [f.offset_mm - c.offset_mm if f.in_contact else np.nan for f, c in zip(seed_fits, truth, strict=True)]
            ),
        )
        print(f"figure: {args.figure}")
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}"
    )
    print(
        json.dumps(
            {
                "finger": args.finger,
                "contact_seed": args.contact_seed,
                "calibration_poses": args.calibration_poses,
                "contacts": args.contacts,
                "near_goal_contacts": args.near_goal_contacts,
                "near_seed_offset_mae_mm": round(float(np.nanmean(near_seed_off)), 4),
                "near_seed_angle_mae_rad": round(float(np.nanmean(near_seed_ang)), 5),
                "near_refined_offset_mae_mm": round(float(np.nanmean(near_ref_off)), 4),
                "near_refined_angle_mae_rad": round(float(np.nanmean(near_ref_ang)), 5),
                "seed_offset_mae_mm": round(float(np.nanmean(seed_off)), 4),
                "seed_angle_mae_rad": round(float(np.nanmean(seed_ang)), 5),
                "seed_offset_p95_mm": round(float(np.nanpercentile(seed_off, 95)), 4),
                "refined_offset_mae_mm": round(float(np.nanmean(ref_off)), 4),
                "refined_angle_mae_rad": round(float(np.nanmean(ref_ang)), 5),
                "refined_offset_p95_mm": round(float(np.nanpercentile(ref_off, 95)), 4),
                "refined_angle_p95_rad": round(float(np.nanpercentile(ref_ang, 95)), 5),
                "refined_offset_inside_2sigma": round(float(inside_2sigma[0]), 3),
                "refined_angle_inside_2sigma": round(float(inside_2sigma[1]), 3),
                "refined_diameter_mae_mm": round(float(diam.mean()), 4),
                "seed_no_contact": int(np.isnan(seed_off).sum()),
                "near_seed_no_contact": int(np.isnan(near_seed_off).sum()),
                "learned_no_contact": learned_no_wire["whole"],
                "near_learned_no_contact": learned_no_wire["near"],
                "tilted_learned_no_contact": learned_no_wire["tilted"],
                "learned_offset_mae_mm": round(float(np.mean(learn_off)), 4),
                "learned_offset_p95_mm": round(float(np.percentile(learn_off, 95)), 4),
                "learned_angle_mae_rad": round(float(np.mean(learn_ang)), 5),
                "learned_angle_p95_rad": round(float(np.percentile(learn_ang, 95)), 5),
                "near_learned_offset_mae_mm": round(float(np.mean(near_learn_off)), 4),
                "near_learned_angle_mae_rad": round(float(np.mean(near_learn_ang)), 5),
                "learned_offset_inside_2sigma": round(learn_inside[0], 3),
                "learned_angle_inside_2sigma": round(learn_inside[1], 3),
                "near_learned_offset_inside_2sigma": round(near_learn_inside[0], 3),
                "near_learned_angle_inside_2sigma": round(near_learn_inside[1], 3),
                "tilted_contacts": args.tilted_contacts,
                "tilted_seed_offset_mae_mm": round(float(np.nanmean(tilt_seed_off)), 4),
                "tilted_seed_angle_mae_rad": round(float(np.nanmean(tilt_seed_ang)), 5),
                "tilted_learned_offset_mae_mm": round(float(np.mean(tilt_learn_off)), 4),
                "tilted_learned_angle_mae_rad": round(float(np.mean(tilt_learn_ang)), 5),
                "tilted_learned_offset_inside_2sigma": round(tilt_learn_inside[0], 3),
                "tilted_learned_angle_inside_2sigma": round(tilt_learn_inside[1], 3),
                "tilted_even_load_offset_mae_mm": round(float(np.mean(tilt_even_off)), 4),
                "tilted_even_load_angle_mae_rad": round(float(np.mean(tilt_even_ang)), 5),
                # Given Algorithm 1's fit of the frame, as in wire_params_node (seed_fit_us_per_frame more alone).
                "learned_us_per_frame": round(learned_us, 1),
                "refined_force_rel_err": round(float(np.mean(force)), 4),
                # The 50 us target is the refined estimator's, its own seed fit included.
                "fit_us_per_frame": round(refined_us, 2),
                "seed_fit_us_per_frame": round(seed_us, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
