"""train_segmentation end to end: one process, and two under torchrun (DistributedDataParallel over gloo)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("torch")


def _run(args: list[str], tmp_path, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout_s)


TINY = ["--iterations", "2", "--synthetic", "2", "--batch", "2", "--widths", "4", "8", "--threads", "1"]


def test_one_process_trains_and_writes_weights_and_record(tmp_path):
    from remodel_vision.segmentation import load_cable_net

    done = _run([sys.executable, "-m", "sim_serial.train_segmentation", *TINY, "--output", "w.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((tmp_path / "w.json").read_text())
    assert record["processes"] == 1 and record["global_batch"] == 2 and record["iterations"] == 2
    assert load_cable_net(tmp_path / "w.pt").widths == (4, 8)


def test_two_processes_under_torchrun_train_one_model(tmp_path):
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    done = _run([*args, "-m", "sim_serial.train_segmentation", *TINY, "--device", "cpu", "--output", "d.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    record = json.loads((tmp_path / "d.json").read_text())
    assert record["processes"] == 2 and record["backend"] == "gloo" and record["global_batch"] == 4
    # Both processes end with the same weights: their gradients were averaged at every step.
    first, second = record["parameter_abs_sum_per_process"]
    assert first == pytest.approx(second, rel=1e-9)
    assert done.stdout.count("wrote d.pt") == 1  # rank 0 reports, rank 1 stays quiet


def test_randomised_pool_holds_empty_frames_and_photographs(tmp_path):
    import numpy as np
    from sim_serial.train_segmentation import augment_batch, synthetic_pool

    photo = np.zeros((300, 400, 3), np.uint8)
    photo[..., 2] = 220
    pool = synthetic_pool(
        40, np.random.default_rng(0), full_resolution=True, progress=False, scenes="randomised", photos=[photo]
    )
    assert len(pool) == 40
    empty = [mask for _, mask, _ in pool if not mask.any()]
    assert 0 < len(empty) < 10  # about EMPTY_SCENE_FRACTION of the pool: hard negatives with no cable
    x, y = augment_batch(pool, 4, np.random.default_rng(1), (64, 48), augment="strong")
    assert tuple(x.shape) == (4, 3, 48, 64) and tuple(y.shape) == (4, 1, 48, 64)
    assert float(y.min()) >= 0.0 and float(y.max()) <= 1.0
    with pytest.raises(ValueError, match="augment"):
        augment_batch(pool, 1, np.random.default_rng(1), augment="wild")
    with pytest.raises(ValueError, match="scenes"):
        synthetic_pool(1, np.random.default_rng(0), progress=False, scenes="cartoon")


def test_leaving_a_real_set_out_trains_on_none_of_its_images(tmp_path):
    import cv2
    import numpy as np
    from sim_serial.train_segmentation import real_pool

    images, masks = tmp_path / "cables_segmentation_real" / "images", tmp_path / "cables_segmentation_real" / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for k in range(6):
        cv2.imwrite(str(images / f"img{k}.png"), np.full((48, 64, 3), 30 * k, np.uint8))
        cv2.imwrite(str(masks / f"img{k}.png"), np.full((48, 64), 255 * (k % 2), np.uint8))
    # No cables_dataset folder at all: leaving that set out must not even look for it.
    pool, record = real_pool(str(tmp_path), sets=("cables_segmentation_real",))
    assert len(pool) == 4 and record["cables_dataset_never_trained_on"] == ["all of it"]
    assert record["cables_segmentation_real_test_never_trained_on"] == ["img5"]
    assert record["cables_segmentation_real_validation_never_trained_on"] == ["img2"]
    with pytest.raises(ValueError, match="real sets"):
        real_pool(str(tmp_path), sets=("kitti",))


def test_strong_crops_turn_a_quarter_half_the_time_but_never_a_set_with_one_sided_masks():
    """Scenes run mostly left to right: half the strong crops are turned so that cables also run up and down
    (a network trained without it missed vertical cables); a no-mirror set keeps its offset's side."""
    import numpy as np
    from sim_serial.train_segmentation import augment_batch

    image = np.zeros((480, 640, 3), np.uint8)
    mask = np.zeros((480, 640), np.float32)
    mask[200:210, :] = 1.0  # one horizontal cable

    def vertical(pool) -> int:  # type: ignore[no-untyped-def]
        _, y = augment_batch(pool, 64, np.random.default_rng(0), (320, 240), augment="strong")
        return sum(int(y[k, 0].sum(0).max() > y[k, 0].sum(1).max()) for k in range(64))

    assert 20 <= vertical([(image, mask, True)]) <= 44
    assert vertical([(image, mask, False)]) == 0
    _, classic = augment_batch([(image, mask, True)], 32, np.random.default_rng(0), (320, 240))
    assert all(classic[k, 0].sum(1).max() >= classic[k, 0].sum(0).max() for k in range(32))  # classic never turns
