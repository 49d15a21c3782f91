"""The real photographs are read in place with a fixed, disjoint train / validation split."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.datasets import DatasetError, cables_dataset, segmentation_real


def test_cables_dataset_split_is_fixed_and_disjoint(shared_dir):
    root = shared_dir / "datasets"
    train, val, every = cables_dataset(root, "train"), cables_dataset(root, "val"), cables_dataset(root, "all")
    assert len(every) == 45 and len(val) == 15 and len(train) == 30
    assert not {s.name for s in train} & {s.name for s in val}
    assert [s.name for s in cables_dataset(root, "val")] == [s.name for s in val]  # the same every time
    sample = every[0]
    image, mask = sample.image_rgb(), sample.mask()
    assert image.shape == (480, 640, 3) and mask.shape == (480, 640) and mask.dtype == bool
    assert len(sample.instance_masks()) == len(sample.spline_control_points()) > 0
    assert all(p.shape[1] == 2 for p in sample.spline_control_points())


def test_segmentation_real_reads_jpg_and_jpeg(shared_dir):
    root = shared_dir / "datasets"
    every = segmentation_real(root, "all")
    assert len(every) == 60
    assert {s.image_path.suffix for s in every} == {".jpg", ".jpeg"}
    val = segmentation_real(root, "val")
    assert len(val) == 20 and not {s.name for s in val} & {s.name for s in segmentation_real(root, "train")}
    assert 0 < val[0].mask().mean() < 0.5


def test_missing_folders_are_clear_errors(tmp_path):
    with pytest.raises(DatasetError, match="cables_dataset"):
        cables_dataset(tmp_path)
    with pytest.raises(DatasetError, match="cables_segmentation_real"):
        segmentation_real(tmp_path)


def test_a_folder_laid_out_like_shared_works_without_shared(tmp_path):
    """A lab's own images in the same layout: read, split every third, bad split refused."""
    images, masks = tmp_path / "cables_segmentation_real" / "images", tmp_path / "cables_segmentation_real" / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for k in range(6):
        cv2.imwrite(str(images / f"img{k}.png"), np.full((8, 8, 3), 40 * k, np.uint8))
        cv2.imwrite(str(masks / f"img{k}.png"), np.where(np.eye(8) > 0, 255, 0).astype(np.uint8))
    assert [s.name for s in segmentation_real(tmp_path, "val")] == ["img2", "img5"]
    assert segmentation_real(tmp_path, "train")[0].mask().sum() == 8
    (masks / "img0.png").unlink()
    with pytest.raises(DatasetError, match="no mask"):
        segmentation_real(tmp_path)
    (tmp_path / "cables_dataset" / "simple").mkdir(parents=True)
    with pytest.raises(ValueError, match="split"):
        cables_dataset(tmp_path, "test")
