"""The shipped segmentation network: loads offline, beats a colour threshold, and says 'no cable' clearly."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_vision.ariadne import detect_cables
from remodel_vision.errors import NoCableError, VisionError
from remodel_vision.segmentation import DEFAULT_WEIGHTS, CableSegmenter, WeightsError, colour_threshold_mask, iou
from remodel_vision.synthetic import SceneSpec, render_scene


@pytest.fixture(scope="module")
def segmenter() -> CableSegmenter:
    return CableSegmenter()


def test_weights_ship_with_their_record(segmenter):
    assert DEFAULT_WEIGHTS.stat().st_size < 1_000_000  # small enough for the repository
    record = segmenter.record.data
    assert record["iterations"] > 0 and "synthetic_scenes" in record["data"]
    if "real_data" in record["data"]:  # the validation split was held out, and named
        assert record["data"]["cables_dataset_validation_never_trained_on"]


def test_network_beats_a_colour_threshold_on_fixed_synthetic_scenes(segmenter):
    rng = np.random.default_rng(2024)  # a fixed set, not the training pool's seed
    net, baseline = [], []
    for background in ("drip", "texture", "pattern", "drip", "plain", "drip"):
        scene = render_scene(SceneSpec(background=background, cables=2, diameter_m=(0.003, 0.008)), rng)
        net.append(iou(segmenter.mask(scene.image), scene.mask_all))
        baseline.append(iou(colour_threshold_mask(scene.image), scene.mask_all))
    assert np.mean(net) > np.mean(baseline) + 0.2
    assert np.mean(net) > 0.5


def test_probability_map_has_the_image_size(segmenter):
    image = np.zeros((200, 300, 3), np.uint8)
    prob = segmenter.probability(image)
    assert prob.shape == (200, 300) and prob.dtype == np.float32
    assert prob.min() >= 0.0 and prob.max() <= 1.0


@pytest.mark.parametrize("value", [0, 128, 255])
def test_blank_image_gives_no_cable(segmenter, value):
    image = np.full((480, 640, 3), value, np.uint8)
    with pytest.raises(NoCableError):
        detect_cables(segmenter.mask(image))


def test_bad_input_and_missing_weights_are_clear_errors(segmenter, tmp_path):
    with pytest.raises(VisionError, match="RGB"):
        segmenter.probability(np.zeros((10, 10), np.uint8))
    with pytest.raises(WeightsError, match="train_segmentation"):
        CableSegmenter(tmp_path / "absent.pt")
    (tmp_path / "junk.pt").write_bytes(b"not weights")
    with pytest.raises(WeightsError):
        CableSegmenter(tmp_path / "junk.pt")
