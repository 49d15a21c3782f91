"""Cable vision on real photographs: segmentation quality, instances, centreline, and time per frame.

Per dataset of ``--data`` (laid out like ../shared/datasets), on the
validation split (never trained on) or ``--split all``:
semantic IoU and DICE of the network's mask, averaged over images; on
cables_dataset also the instance IoU (each annotated cable matched to its best
predicted cable) and the mean distance in pixels from the predicted
centrelines to the annotated splines; the time per frame at 640x480, split
into network, superpixel graph and splines (median over --timing-passes
passes of the 640x480 frames). Prints a summary, then one JSON line.

    python bench/vision_real.py --data ../shared/datasets [--split val|all]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from remodel_vision.ariadne import DetectedCable, detect_cables
from remodel_vision.datasets import cables_dataset, segmentation_real
from remodel_vision.errors import NoCableError
from remodel_vision.segmentation import DEFAULT_WEIGHTS, CableSegmenter, dice, iou
from scipy import interpolate


def annotated_curve(points: np.ndarray) -> np.ndarray:
    """Dense samples of an annotated cable (its control points joined by an interpolating spline)."""
    keep = np.concatenate(([True], np.any(np.diff(points, axis=0) != 0, axis=1)))
    pts = points[keep]
    if len(pts) < 4:
        return pts
    tck, _ = interpolate.splprep(pts.T, s=0, k=3)
    return np.column_stack(interpolate.splev(np.linspace(0, 1, 500), tck))


def timed_chain(
    segmenter: CableSegmenter, image: np.ndarray
) -> tuple[np.ndarray, list[DetectedCable], tuple[float, float, float]]:
    """Mask, cables, and the milliseconds of network, graph and splines for one frame."""
    t0 = time.perf_counter()
    predicted = segmenter.mask(image)
    t1 = time.perf_counter()
    try:
        cables = detect_cables(predicted)
    except NoCableError:
        cables = []
    t2 = time.perf_counter()
    for cable in cables:
        cable.spline.sample(100)
    t3 = time.perf_counter()
    return predicted, cables, ((t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default="../shared/datasets")
    parser.add_argument("--split", default="val", choices=("val", "all"))
    parser.add_argument("--timing-passes", type=int, default=4, help="passes over the 640x480 frames for the time")
    parser.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="network weights (default: the shipped ones)")
    args = parser.parse_args()
    segmenter = CableSegmenter(args.weights)
    results: dict[str, float] = {}
    frame_ms: list[tuple[float, float, float]] = []
    timing_images: list[np.ndarray] = []
    for name, loader in (("cables_dataset", cables_dataset), ("cables_segmentation_real", segmentation_real)):
        samples = loader(args.data, args.split)
        ious, dices, instance_ious, centreline_px = [], [], [], []
        for sample in samples:
            image, truth = sample.image_rgb(), sample.mask()
            predicted, cables, split_ms = timed_chain(segmenter, image)
            if image.shape[:2] == (480, 640):
                frame_ms.append(split_ms)
                timing_images.append(image)
            ious.append(iou(predicted, truth))
            dices.append(dice(predicted, truth))
            if name != "cables_dataset":
                continue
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
        results[f"iou_{name}"] = round(float(np.mean(ious)), 4)
        results[f"dice_{name}"] = round(float(np.mean(dices)), 4)
        results[f"images_{name}"] = len(samples)
        print(f"{name} ({args.split}, {len(samples)} images): IoU {np.mean(ious):.3f}, DICE {np.mean(dices):.3f}")
        if name == "cables_dataset":
            results["instance_iou_cables_dataset"] = round(float(np.mean(instance_ious)), 4)
            results["centreline_px_cables_dataset"] = round(float(np.mean(centreline_px)), 3)
            print(
                f"  instance IoU {np.mean(instance_ious):.3f} over {len(instance_ious)} annotated cables; "
                f"centreline to annotated spline {np.mean(centreline_px):.2f} px (matched cables)"
            )
    # More passes over the same 640x480 frames: the median of one pass of 15 moved by 10 ms
    # from run to run on this shared machine.
    for _ in range(args.timing_passes - 1):
        frame_ms.extend(timed_chain(segmenter, image)[2] for image in timing_images)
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
        f"{np.median(total):.1f} ms = network "
        f"{np.median(times[:, 0]):.1f} + graph {np.median(times[:, 1]):.1f} + spline {np.median(times[:, 2]):.1f}"
    )
    print(
        f"machine: {platform.machine()}, CPython {platform.python_version()}, weights trained: "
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
