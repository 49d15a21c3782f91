"""The real cable photographs of ../shared/datasets, read in place, with a fixed train / validation split.

Layout (see that folder's README): ``cables_dataset/{simple,hard}/NNNNN.jpg``
with ``NNNNN_mask_all.png``, ``NNNNN_mask_K.png`` and ``NNNNN.txt`` (spline
control points per cable); ``cables_segmentation_real/{images,masks}/NAME.jpeg``
(.jpg, .jpeg or .png, masks stored as JPEG: threshold at 127). The split is by file name: every third image
(sorted) is held out and never trained on; the held-out images alternate between ``val`` (for choosing
stage counts, thresholds, architectures) and ``test`` (which no choice looks at: report it, never tune on
it). ``held_out`` is both, the validation split of sessions before the test split existed. No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from .errors import DatasetError, InvalidValueError

CABLES_DATASET = "cables_dataset"
SEGMENTATION_REAL = "cables_segmentation_real"
SPLITS = ("train", "val", "test", "held_out", "all")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass
class Sample:
    name: str
    image_path: Path
    mask_path: Path
    instance_mask_paths: list[Path] = field(default_factory=list)
    splines_path: Path | None = None

    def image_rgb(self) -> npt.NDArray[np.uint8]:
        image = cv2.imread(str(self.image_path), cv2.IMREAD_COLOR)
        if image is None:
            raise DatasetError(f"cannot read {self.image_path}")
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2RGB), dtype=np.uint8)

    def mask(self) -> npt.NDArray[np.bool_]:
        mask = cv2.imread(str(self.mask_path), cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise DatasetError(f"cannot read {self.mask_path}")
        return np.asarray(mask > 127, dtype=bool)

    def instance_masks(self) -> list[npt.NDArray[np.bool_]]:
        masks = []
        for path in self.instance_mask_paths:
            mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if mask is None:
                raise DatasetError(f"cannot read {path}")
            masks.append(np.asarray(mask > 127, dtype=bool))
        return masks

    def spline_control_points(self) -> list[npt.NDArray[np.float64]]:
        """Per cable, the annotated control points (N, 2) in pixels."""
        if self.splines_path is None:
            return []
        cables = []
        for line in self.splines_path.read_text().split("\n"):
            values = line.split()
            if len(values) < 3:
                continue
            coords = np.asarray(values[1:], dtype=np.float64)
            cables.append(coords[: len(coords) // 2 * 2].reshape(-1, 2))
        return cables


def _split(samples: list[Sample], split: str) -> list[Sample]:
    if split not in SPLITS:
        raise InvalidValueError(f"split must be one of {SPLITS}, got {split!r}")
    ordered = sorted(samples, key=lambda s: s.name)
    if split == "all":
        return ordered
    if split == "train":
        return [s for k, s in enumerate(ordered) if k % 3 != 2]
    held_out = [s for k, s in enumerate(ordered) if k % 3 == 2]
    if split == "held_out":
        return held_out
    return [s for k, s in enumerate(held_out) if (k % 2 == 1) == (split == "test")]


def cables_dataset(root: str | Path, split: str = "all") -> list[Sample]:
    """The ARIADNE photographs (simple and hard) under ``root``/cables_dataset."""
    base = Path(root) / CABLES_DATASET
    if not base.is_dir():
        raise DatasetError(f"{base} is not there: pass the folder that holds {CABLES_DATASET}/")
    samples = []
    for sub in ("simple", "hard"):
        for image in sorted((base / sub).glob("*.jpg")):
            stem = image.stem
            mask = image.with_name(f"{stem}_mask_all.png")
            if not mask.is_file():
                raise DatasetError(f"{image} has no {mask.name}")
            instances = sorted(
                image.parent.glob(f"{stem}_mask_[0-9]*.png"), key=lambda p: int(p.stem.rsplit("_", 1)[1])
            )
            splines = image.with_suffix(".txt")
            samples.append(Sample(f"{sub}/{stem}", image, mask, instances, splines if splines.is_file() else None))
    return _split(samples, split)


def segmentation_real(root: str | Path, split: str = "all") -> list[Sample]:
    """The lab wire-bundle photographs under ``root``/cables_segmentation_real."""
    base = Path(root) / SEGMENTATION_REAL
    if not (base / "images").is_dir():
        raise DatasetError(f"{base}/images is not there: pass the folder that holds {SEGMENTATION_REAL}/")
    samples = []
    images = sorted(p for p in (base / "images").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    for image in images:
        mask = base / "masks" / image.name
        if not mask.is_file():
            raise DatasetError(f"{image} has no mask {mask}")
        samples.append(Sample(image.stem, image, mask))
    return _split(samples, split)
