"""Two segmentation weights timed against each other in one process, their calls interleaved.

On a machine whose own speed swings by half within minutes (docs/BENCHMARKS.md, machine B), runs of
bench/vision_real.py back to back can disagree on which network is quicker. Here both weights are
loaded together and each 640x480 frame of the chosen split goes through the whole chain (network,
graph walk, first cable's spline, as dlo_detector_node does) with one, then the other, the order
swapped every pass, so both see the same moments of the machine. Prints a summary, then one JSON
line: each one's median ms a frame and the median of the paired differences (B - A).

    python bench/vision_pair_timing.py --data ../shared/datasets --weights-b other.pt [--passes 8]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np
from remodel_vision.datasets import cables_dataset
from remodel_vision.segmentation import DEFAULT_WEIGHTS, CableSegmenter

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vision_real import timed_chain  # the chain as vision_real times it


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True, help="the shared datasets' folder (cables_dataset's 640x480 frames)")
    parser.add_argument("--split", default="val", choices=("train", "val", "test", "all"))
    parser.add_argument("--weights-a", default=str(DEFAULT_WEIGHTS), help="default: the shipped weights")
    parser.add_argument("--weights-b", required=True)
    parser.add_argument("--passes", type=int, default=8, help="passes over the frames (the order swaps each pass)")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    if args.passes < 1:
        parser.error("--passes must be at least 1")

    frames = [s.image_rgb() for s in cables_dataset(args.data, args.split)]
    frames = [f for f in frames if f.shape[:2] == (480, 640)]
    if not frames:
        parser.error(f"no 640x480 frame in cables_dataset's {args.split} split under {args.data}")
    segmenters = {
        "a": CableSegmenter(args.weights_a, threads=args.threads),
        "b": CableSegmenter(args.weights_b, threads=args.threads),
    }
    for segmenter in segmenters.values():  # warm: the first calls allocate and pick kernels
        for frame in frames[:2]:
            timed_chain(segmenter, frame)
    ms: dict[str, list[float]] = {"a": [], "b": []}
    for k in range(args.passes):
        order = ("a", "b") if k % 2 == 0 else ("b", "a")
        for frame in frames:
            for name in order:
                ms[name].append(sum(timed_chain(segmenters[name], frame)[2]))
        print(f"  pass {k + 1}/{args.passes}: a {np.median(ms['a']):.1f} ms, b {np.median(ms['b']):.1f} ms", flush=True)
    a, b = np.array(ms["a"]), np.array(ms["b"])
    difference = b - a
    print(
        f"A {args.weights_a}: median {np.median(a):.2f} ms a frame (p25 {np.percentile(a, 25):.2f}, p75 "
        f"{np.percentile(a, 75):.2f})"
    )
    print(
        f"B {args.weights_b}: median {np.median(b):.2f} ms a frame (p25 {np.percentile(b, 25):.2f}, p75 "
        f"{np.percentile(b, 75):.2f})"
    )
    print(
        f"paired difference B - A: median {np.median(difference):+.2f} ms over {len(difference)} pairs; B quicker "
        f"in {np.mean(difference < 0):.0%} of them"
    )
    print(f"machine: {platform.machine()}, CPython {platform.python_version()}, {args.threads} threads")
    print(json.dumps({
        "frames": len(frames), "passes": args.passes, "pairs": len(difference),
        "a_ms_per_frame_median": round(float(np.median(a)), 2), "b_ms_per_frame_median": round(float(np.median(b)), 2),
        "b_minus_a_ms_median": round(float(np.median(difference)), 2),
        "b_quicker_share": round(float(np.mean(difference < 0)), 3),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
