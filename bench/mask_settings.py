"""The mask's two settings on the vision benchmarks' command lines, as dlo_detector_node has them, so a
lab can choose them on its own validation images with the bench scripts (docs/vision.md)."""

from __future__ import annotations

import argparse

from remodel_vision.segmentation import MIN_BLOB_PX


def add_mask_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threshold",
        type=float,
        default=0.5,
        help="probability above which a pixel is cable, 0.01 to 0.99 (dlo_detector_node's threshold; default 0.5)",
    )
    parser.add_argument(
        "--min-blob-px",
        type=int,
        default=MIN_BLOB_PX,
        help=f"mask pieces of fewer pixels are dropped as speckle, 0 keeps all (dlo_detector_node's min_blob_px; "
        f"default {MIN_BLOB_PX})",
    )


def check_mask_settings(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse what the node would refuse (exits through ``parser.error``, as argparse does)."""
    if not 0.01 <= args.threshold <= 0.99:
        parser.error(f"--threshold {args.threshold}: needs 0.01 to 0.99")
    if args.min_blob_px < 0:
        parser.error(f"--min-blob-px {args.min_blob_px}: needs 0 or more")
