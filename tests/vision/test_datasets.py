"""The real photographs are read in place with a fixed, disjoint train / validation / test split."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.datasets import DatasetError, cables_dataset, segmentation_real


def test_cables_dataset_split_is_fixed_and_disjoint(shared_dir):
    root = shared_dir / "datasets"
    train, val, every = cables_dataset(root, "train"), cables_dataset(root, "val"), cables_dataset(root, "all")
    test, held_out = cables_dataset(root, "test"), cables_dataset(root, "held_out")
    assert len(every) == 45 and len(held_out) == 15 and len(train) == 30 and (len(val), len(test)) == (8, 7)
    names = [{s.name for s in split} for split in (train, val, test)]
    assert not names[0] & names[1] and not names[0] & names[2] and not names[1] & names[2]
    assert names[1] | names[2] == {s.name for s in held_out} and set().union(*names) == {s.name for s in every}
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
    val, test = segmentation_real(root, "val"), segmentation_real(root, "test")
    assert len(val) == len(test) == 10 and not {s.name for s in val} & {s.name for s in test}
    assert not {s.name for s in val + test} & {s.name for s in segmentation_real(root, "train")}
    assert 0 < val[0].mask().mean() < 0.5


def test_missing_folders_are_clear_errors(tmp_path):
    with pytest.raises(DatasetError, match="cables_dataset"):
        cables_dataset(tmp_path)
    with pytest.raises(DatasetError, match="cables_segmentation_real"):
        segmentation_real(tmp_path)


def test_a_folder_laid_out_like_shared_works_without_shared(tmp_path):
    """A lab's own images in the same layout: read, every third held out (val and test in turn), bad split refused."""
    images, masks = tmp_path / "cables_segmentation_real" / "images", tmp_path / "cables_segmentation_real" / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for k in range(12):
        cv2.imwrite(str(images / f"img{k}.png"), np.full((8, 8, 3), 20 * k, np.uint8))
        cv2.imwrite(str(masks / f"img{k}.png"), np.where(np.eye(8) > 0, 255, 0).astype(np.uint8))
    # sorted by name: img0 img1 img10 img11 img2 ... ; held out: every third of that order
    assert [s.name for s in segmentation_real(tmp_path, "held_out")] == ["img10", "img3", "img6", "img9"]
    assert [s.name for s in segmentation_real(tmp_path, "val")] == ["img10", "img6"]
    assert [s.name for s in segmentation_real(tmp_path, "test")] == ["img3", "img9"]
    assert segmentation_real(tmp_path, "train")[0].mask().sum() == 8
    (masks / "img0.png").unlink()
    with pytest.raises(DatasetError, match="no mask"):
        segmentation_real(tmp_path)
    (tmp_path / "cables_dataset" / "simple").mkdir(parents=True)
    with pytest.raises(ValueError, match="split"):
        cables_dataset(tmp_path, "validation")
