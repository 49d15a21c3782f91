"""The training-time measures for unseen domains change looks, keep shapes, and act only while training."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from sim_serial.domain_generalisation import FeatureStyleMixing, mix_styles, random_convolution  # noqa: E402
from sim_serial.errors import InvalidValueError  # noqa: E402


def square_images(n: int = 4) -> torch.Tensor:
    images = torch.zeros(n, 3, 32, 32)
    images[:, 0] = -1.0
    images[:, :, 8:20, 10:24] = torch.tensor([1.0, 0.5, -0.5])[:, None, None]
    return images


def test_a_random_colour_mix_keeps_the_shape_and_the_image_s_statistics():
    images = square_images()
    out = random_convolution(images, 1.0, np.random.default_rng(3), kernel_sizes=(1,))
    assert not torch.allclose(out, images)
    inside = np.zeros((32, 32), bool)
    inside[8:20, 10:24] = True
    for i in range(len(images)):
        pixels = out[i].reshape(3, -1).T.numpy()
        # A 1 x 1 kernel mixes colours per pixel: equal pixels stay equal, so the square stays a square.
        assert np.ptp(pixels[inside.ravel()], axis=0).max() < 1e-5
        assert np.ptp(pixels[~inside.ravel()], axis=0).max() < 1e-5
        assert np.abs(pixels[inside.ravel()][0] - pixels[~inside.ravel()][0]).max() > 1e-3
        # Brought back to the original's per-channel mean and spread.
        assert out[i].mean(dim=(1, 2)) == pytest.approx(images[i].mean(dim=(1, 2)).tolist(), abs=1e-4)
        assert out[i].std(dim=(1, 2)) == pytest.approx(images[i].std(dim=(1, 2)).tolist(), abs=1e-3)


def test_random_convolution_filters_the_share_asked_reproducibly():
    images = square_images(200)
    out = random_convolution(images, 0.3, np.random.default_rng(5))
    changed = (out - images).abs().amax(dim=(1, 2, 3)) > 1e-4
    assert 0.2 < changed.float().mean().item() < 0.4
    again = random_convolution(images, 0.3, np.random.default_rng(5))
    assert torch.equal(out, again)
    assert random_convolution(images, 0.0, np.random.default_rng(5)) is images
    with pytest.raises(InvalidValueError, match="between 0 and 1"):
        random_convolution(images, 1.5, np.random.default_rng(5))


def test_mixed_styles_are_between_the_two_images_and_keep_each_one_s_pattern():
    rng = np.random.default_rng(0)
    features = torch.randn(2, 4, 8, 8)
    features[1] = 3.0 * features[1] + 5.0
    out = mix_styles(features, rng, alpha=0.1)
    means_in, means_out = features.mean(dim=(2, 3)), out.mean(dim=(2, 3))
    low, high = means_in.min(dim=0).values, means_in.max(dim=0).values
    assert torch.all(means_out >= low - 1e-4) and torch.all(means_out <= high + 1e-4)
    for i in range(2):
        for c in range(4):
            corr = np.corrcoef(features[i, c].flatten().numpy(), out[i, c].flatten().numpy())[0, 1]
            assert corr == pytest.approx(1.0, abs=1e-5)  # an affine change of each channel: the pattern stays
    assert mix_styles(features[:1], rng) is not None and torch.equal(mix_styles(features[:1], rng), features[:1])


def test_style_mixing_acts_only_while_training_and_can_be_removed():
    layer = torch.nn.Conv2d(3, 4, 3, padding=1)
    torch.manual_seed(0)
    x = torch.randn(4, 3, 8, 8)
    plain = layer(x)
    mixing = FeatureStyleMixing([layer], 1.0, np.random.default_rng(1))
    mixing.new_batch()
    layer.train()
    assert not torch.allclose(layer(x), plain)
    layer.eval()
    assert torch.allclose(layer(x), plain)  # inference is untouched
    layer.train()
    mixing.remove()
    assert torch.allclose(layer(x), plain)
    assert mixing.batches_mixed == 1
    never = FeatureStyleMixing([layer], 0.0, np.random.default_rng(1))
    never.new_batch()
    assert torch.allclose(layer(x), plain) and never.batches_mixed == 0
    never.remove()
    with pytest.raises(InvalidValueError, match="alpha"):
        FeatureStyleMixing([layer], 0.5, np.random.default_rng(1), alpha=0.0)


def test_training_with_both_records_them_and_refuses_shares_out_of_range(tmp_path):
    tiny = ["--iterations", "2", "--synthetic", "2", "--batch", "2", "--widths", "4", "8", "--threads", "1"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "sim_serial.train_segmentation", *tiny, "--output", "w.pt"]
    done = subprocess.run(
        [*command, "--style-mixing", "1", "--random-convolution", "1"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((tmp_path / "w.json").read_text())["data"]
    assert data["style_mixing"] == 1.0 and data["random_convolution"] == 1.0 and data["style_mixing_blocks"] == [0, 1]
    refused = subprocess.run(
        [*command, "--style-mixing", "2"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60
    )
    assert refused.returncode == 2 and "--style-mixing must be a share between 0 and 1" in refused.stderr
