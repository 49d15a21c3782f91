"""Cable vision on real photographs: segmentation quality, instances, centreline, and time per frame.

Per dataset of ``--data`` (laid out like ../shared/datasets), on the
validation and test splits (never trained on; the test split chooses nothing) or ``--split all``:
semantic IoU and DICE of the network's mask, averaged over images, and the IoU of the same images turned
a quarter (a camera mounted another way); where mask and annotation part, pooled over the images (beside
the other mask: the same cable drawn wider; away from it: background taken for cable or a cable missed)
and the median ratio of the mask's mean width to the annotation's; on
cables_dataset also the instance IoU (each annotated cable matched to its best
predicted cable) and the mean distance in pixels from the predicted
centrelines to the annotated splines, how well the dataset's splines and
masks agree with each other, and, where network and mask disagree, how many
of each side's pixels have the cable's colour; the time per frame at 640x480, split
into network, superpixel graph and spline (the first cable's spline and grasp frame: what dlo_detector_node
fits; median over --timing-passes passes of the 640x480 frames). Prints a summary, then one JSON line.

    python bench/vision_real.py --data ../shared/datasets [--split val test] [--weights W] [--overlays out/overlays]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import cv2
import numpy as np
from mask_settings import add_mask_arguments, check_mask_settings
from remodel_common.progress import ProgressBar
from remodel_vision.ariadne import DetectedCable, detect_cables
from remodel_vision.cable_model import grasp_frame_in_image
from remodel_vision.datasets import cables_dataset, segmentation_real
from remodel_vision.errors import NoCableError
from remodel_vision.segmentation import (
    DEFAULT_WEIGHTS,
    PRECISIONS,
    CableSegmenter,
    MaskDisagreement,
    dice,
    iou,
    mask_disagreement,
    mean_stroke_width_px,
)
from scipy import interpolate
from sim_serial.synthetic import SceneSpec, render_scene

# A pixel that one mask has and the other lacks, within this of the other, is the same cable drawn wider
# (cables_dataset's strokes are about 6 px wide; the cables of both sets 6 to 20 px).
NEAR_PX = 6.0


def annotated_curve(points: np.ndarray) -> np.ndarray:
    """Dense samples of an annotated cable (its control points joined by an interpolating spline)."""
    keep = np.concatenate(([True], np.any(np.diff(points, axis=0) != 0, axis=1)))
    pts = points[keep]
    if len(pts) < 4:
        return pts
    tck, _ = interpolate.splprep(pts.T, s=0, k=3)
    return np.column_stack(interpolate.splev(np.linspace(0, 1, 500), tck))


def spline_stroke(control_points: list[np.ndarray], shape: tuple[int, ...], width_px: int) -> np.ndarray:
    """A cable set's spline annotation (each cable's control points joined) drawn as strokes ``width_px`` wide."""
    canvas = np.zeros(shape[:2], np.uint8)
    for points in control_points:
        cv2.polylines(canvas, [np.round(points).astype(np.int32)], False, 1, width_px)
    return canvas.astype(bool)


def annotation_agreement(data: str, split: str) -> tuple[float, int]:
    """How well cables_dataset's two annotations of the same cables agree: mean IoU of its splines, as strokes,
    against its masks on ``split``, at the stroke width (px) that agrees best on the training split."""

    def annotations(which: str) -> list[tuple[list[np.ndarray], np.ndarray]]:
        return [(s.spline_control_points(), s.mask()) for s in cables_dataset(data, which)]

    def mean_iou(pairs: list[tuple[list[np.ndarray], np.ndarray]], width: int) -> float:
        return float(np.mean([iou(spline_stroke(points, mask.shape, width), mask) for points, mask in pairs]))

    train = annotations("train")
    width = max(range(3, 12), key=lambda w: mean_iou(train, w))
    return mean_iou(annotations(split), width), width


def disagreement_colours(image: np.ndarray, predicted: np.ndarray, truth: np.ndarray, tile: int = 32) -> np.ndarray:
    """Where the network and the mask disagree, which of them the image supports.

    Per ``tile``-pixel square holding enough of each: the cable's colour is the mean (CIE Lab) of the
    pixels both call cable, the background's the median of those more than 6 px from either mask.
    Returns counts [[predicted-only pixels nearer the cable's colour, predicted-only pixels],
    [annotated-only nearer the cable's colour, annotated-only]].
    """
    lab = cv2.cvtColor(image, cv2.COLOR_RGB2LAB).astype(np.float32)
    near = cv2.dilate((predicted | truth).astype(np.uint8), np.ones((13, 13), np.uint8)) > 0
    counts = np.zeros((2, 2), np.int64)
    for y0 in range(0, image.shape[0], tile):
        for x0 in range(0, image.shape[1], tile):
            window = (slice(y0, y0 + tile), slice(x0, x0 + tile))
            p, t, colours = predicted[window], truth[window], lab[window]
            both, background = p & t, ~near[window]
            only = (p & ~t, ~p & t)
            if both.sum() < 30 or background.sum() < 30 or only[0].sum() + only[1].sum() < 10:
                continue
            cable, floor = colours[both].mean(axis=0), np.median(colours[background], axis=0)
            for row, pixels in enumerate(only):
                values = colours[pixels]
                cable_like = np.linalg.norm(values - cable, axis=1) < np.linalg.norm(values - floor, axis=1)
                counts[row] += (int(cable_like.sum()), len(values))
    return counts


def colour_test_control(scenes: int = 12, seed: int = 3) -> tuple[float, float]:
    """disagreement_colours where the mask is known to be right: synthetic renders (exact masks)
    against the same mask moved 2 px. The fractions of cable-coloured pixels (moved-only, exact-only)."""
    rng = np.random.default_rng(seed)
    counts = np.zeros((2, 2), np.int64)
    for _ in range(scenes):
        scene = render_scene(SceneSpec(cables=2, background="texture", diameter_m=(0.006, 0.012)), rng)
        counts += disagreement_colours(scene.image, np.roll(scene.mask_all, 2, axis=0), scene.mask_all)
    return float(counts[0, 0] / counts[0, 1]), float(counts[1, 0] / counts[1, 1])


def write_overlay(path: Path, image: np.ndarray, predicted: np.ndarray, truth: np.ndarray) -> None:
    """The image and, beside it, the agreement of the predicted and annotated masks over a dimmed copy."""
    overlay = image // 2
    overlay[predicted & truth] = (0, 255, 0)
    overlay[predicted & ~truth] = (255, 0, 0)
    overlay[~predicted & truth] = (0, 0, 255)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate((image, overlay), axis=1)[:, :, ::-1])


def timed_chain(
    segmenter: CableSegmenter, image: np.ndarray
) -> tuple[np.ndarray, list[DetectedCable], tuple[float, float, float]]:
    """Mask, cables, and the milliseconds of network, graph and spline for one frame: what dlo_detector_node
    does with it (the grasp frame and 50 samples on the first cable's spline, the only one it fits)."""
    t0 = time.perf_counter()
    predicted = segmenter.mask(image)
    t1 = time.perf_counter()
    try:
        cables = detect_cables(predicted)
    except NoCableError:
        cables = []
    t2 = time.perf_counter()
    if cables:
        grasp_frame_in_image(cables[0].spline)
        cables[0].spline.sample(50)
    t3 = time.perf_counter()
    return predicted, cables, ((t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default="../shared/datasets")
    parser.add_argument(
        "--split",
        nargs="+",
        default=["val", "test"],
        choices=("train", "val", "test", "held_out", "all"),
        help="splits to score (default val test; JSON keys end in the split's name). val chose; test is reported "
        "only; held_out is both, the validation split before the test split existed; train only for a set "
        "the weights never saw (leave-one-dataset-out)",
    )
    parser.add_argument(
        "--sets",
        nargs="+",
        default=["cables_dataset", "cables_segmentation_real"],
        choices=("cables_dataset", "cables_segmentation_real"),
        help="datasets to score (default both); e.g. the set a leave-one-dataset-out network never saw, --split all",
    )
    parser.add_argument("--timing-passes", type=int, default=4, help="passes over the 640x480 frames for the time")
    parser.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="network weights (default: the shipped ones)")
    add_mask_arguments(parser)
    parser.add_argument(
        "--precision",
        default="auto",
        choices=PRECISIONS,
        help="network arithmetic (default auto: bfloat16 where the CPU has bfloat16 units, as the node does)",
    )
    parser.add_argument(
        "--overlays",
        default="",
        help="folder to write each scored image beside its overlay: agreed cable green, predicted only red, "
        "annotated only blue (to see where the masks and the network part)",
    )
    parser.add_argument(
        "--keep-freed-memory",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="have malloc keep the buffers a frame frees for the next one, as the node does (default on)",
    )
    parser.add_argument(
        "--compile-network",
        action="store_true",
        help="compile the network for 640x480 frames first (dlo_detector_node's compile_network); other sizes "
        "run it uncompiled",
    )
    args = parser.parse_args()
    check_mask_settings(parser, args)
    segmenter = CableSegmenter(
        args.weights,
        threshold=args.threshold,
        min_blob_px=args.min_blob_px,
        precision=args.precision,
        keep_freed_memory=args.keep_freed_memory,
    )
    results: dict[str, float] = {"threshold": args.threshold, "min_blob_px": args.min_blob_px}
    if args.compile_network:
        print(f"compiled the network for 640x480 frames in {segmenter.compile_for(640, 480):.1f} s")
    results["compiled_network"] = args.compile_network
    frame_ms: list[tuple[float, float, float]] = []
    timing_images: list[np.ndarray] = []
    loaders = {"cables_dataset": cables_dataset, "cables_segmentation_real": segmentation_real}
    for split, (name, loader) in [(sp, item) for sp in args.split for item in loaders.items() if item[0] in args.sets]:
        samples = loader(args.data, split)
        ious, dices, instance_ious, centreline_px, turned_ious = [], [], [], [], []
        parts, width_ratios = MaskDisagreement(), []
        colours = np.zeros((2, 2), np.int64)
        bar = ProgressBar(f"{name} {split}", len(samples))
        for index, sample in enumerate(samples):
            bar.update(index)
            image, truth = sample.image_rgb(), sample.mask()
            predicted, cables, split_ms = timed_chain(segmenter, image)
            if image.shape[:2] == (480, 640):
                frame_ms.append(split_ms)
                timing_images.append(image)
            ious.append(iou(predicted, truth))
            # The same photograph turned a quarter: a camera mounted another way sees the same cables.
            turned_ious.append(iou(segmenter.mask(np.ascontiguousarray(np.rot90(image))), np.rot90(truth)))
            if args.overlays:
                write_overlay(
                    Path(args.overlays) / name / f"{sample.name.replace('/', '_')}.png", image, predicted, truth
                )
            dices.append(dice(predicted, truth))
            parts += mask_disagreement(predicted, truth, NEAR_PX)
            if predicted.any() and truth.any():
                width_ratios.append(mean_stroke_width_px(predicted) / mean_stroke_width_px(truth))
            if name != "cables_dataset":
                continue
            colours += disagreement_colours(image, predicted, truth)
            for gt_mask, points in zip(sample.instance_masks(), sample.spline_control_points(), strict=False):
                instance_ious.append(max((iou(c.mask, gt_mask) for c in cables), default=0.0))
                curve = annotated_curve(points)
                best = None
                for cable in cables:
                    _, pts = cable.spline.sample(200)
                    d = np.min(np.hypot(pts[:, None, 0] - curve[None, :, 0], pts[:, None, 1] - curve[None, :, 1]), 1)
                    if best is None or d.mean() < best:
                        best = float(d.mean())
                if best is not None:
                    centreline_px.append(best)
        bar.update(len(samples))
        results[f"iou_{name}_{split}"] = round(float(np.mean(ious)), 4)
        results[f"dice_{name}_{split}"] = round(float(np.mean(dices)), 4)
        results[f"images_{name}_{split}"] = len(samples)
        results[f"iou_turned_{name}_{split}"] = round(float(np.mean(turned_ious)), 4)
        print(
            f"{name} ({split}, {len(samples)} images): IoU {np.mean(ious):.3f}, DICE {np.mean(dices):.3f}; "
            f"the same images turned a quarter: IoU {np.mean(turned_ious):.3f}"
        )
        shares = parts.shares()
        for part, share in shares.items():
            results[f"union_share_{part}_{name}_{split}"] = round(share, 4)
        width_ratio = float(np.median(width_ratios)) if width_ratios else float("nan")
        results[f"width_ratio_median_{name}_{split}"] = round(width_ratio, 3)
        print(
            f"  of the union, pooled: agreed {shares['agreed']:.1%}; predicted only beside the annotation "
            f"{shares['predicted_beside']:.1%}, away from it {shares['predicted_away']:.1%}; annotated only "
            f"beside the prediction {shares['annotated_beside']:.1%}, away from it (missed) "
            f"{shares['annotated_away']:.1%} (beside: within {NEAR_PX:g} px); the mask's mean width over the "
            f"annotation's, median of the images: {width_ratio:.2f}"
        )
        if name == "cables_dataset":
            results[f"instance_iou_cables_dataset_{split}"] = round(float(np.mean(instance_ious)), 4)
            results[f"centreline_px_cables_dataset_{split}"] = round(float(np.mean(centreline_px)), 3)
            print(
                f"  instance IoU {np.mean(instance_ious):.3f} over {len(instance_ious)} annotated cables; "
                f"centreline to annotated spline {np.mean(centreline_px):.2f} px (matched cables)"
            )
            predicted_only, annotated_only = colours[0, 0] / colours[0, 1], colours[1, 0] / colours[1, 1]
            results[f"cable_coloured_predicted_only_cables_dataset_{split}"] = round(float(predicted_only), 3)
            results[f"cable_coloured_annotated_only_cables_dataset_{split}"] = round(float(annotated_only), 3)
            print(
                f"  where they disagree, pixels with the cable's colour: {predicted_only:.0%} of "
                f"{colours[0, 1]} predicted only, {annotated_only:.0%} of {colours[1, 1]} annotated only"
            )
            moved_only, exact_only = colour_test_control()  # the same every split: it reads no dataset
            results["colour_test_control_moved_only"] = round(moved_only, 3)
            results["colour_test_control_exact_only"] = round(exact_only, 3)
            print(
                f"  (the same test where the mask is right, synthetic renders against their mask moved 2 px: "
                f"{moved_only:.0%} of the moved-only pixels, {exact_only:.0%} of the exact-only)"
            )
            agreement, width = annotation_agreement(args.data, split)
            results[f"annotation_agreement_iou_cables_dataset_{split}"] = round(agreement, 4)
            print(
                f"  the dataset's own splines drawn {width} px wide score IoU {agreement:.3f} against its masks "
                "(how far its two annotations of the same cables agree)"
            )
    # More passes over the same 640x480 frames: the median of one pass of 15 moved by 10 ms
    # from run to run on this shared machine.
    for _ in range(args.timing_passes - 1):
        frame_ms.extend(timed_chain(segmenter, image)[2] for image in timing_images)
    results["network_dtype"] = str(segmenter.dtype).removeprefix("torch.")
    results["keeps_freed_memory"] = segmenter.keeps_freed_memory
    if frame_ms:  # no timing where no scored image is 640x480 (cables_segmentation_real alone)
        times = np.array(frame_ms)
        total = times.sum(axis=1)
        results.update(
            ms_per_frame_median=round(float(np.median(total)), 2),
            ms_network_median=round(float(np.median(times[:, 0])), 2),
            ms_graph_median=round(float(np.median(times[:, 1])), 2),
            ms_spline_median=round(float(np.median(times[:, 2])), 2),
        )
        print(
            f"time per 640x480 frame (median of {len(times)}: {len(timing_images)} frames x {args.timing_passes}): "
            f"{np.median(total):.1f} ms = network {np.median(times[:, 0]):.1f} + graph "
            f"{np.median(times[:, 1]):.1f} + spline {np.median(times[:, 2]):.1f}"
        )
    else:
        print("no 640x480 image scored: no time per frame")
    print(
        f"machine: {platform.machine()}, CPython {platform.python_version()}, network in {segmenter.dtype}, "
        "weights trained: "
        f"{segmenter.record.data.get('iterations', '?')} iterations"
        + (
            f" after a first stage of {segmenter.record.data['data']['initial_weights_record'].get('iterations', '?')}"  # type: ignore[index]
            if "initial_weights_record" in segmenter.record.data.get("data", {})  # type: ignore[operator]
            else ""
        )
    )
    print(json.dumps(results))


if __name__ == "__main__":
    main()
