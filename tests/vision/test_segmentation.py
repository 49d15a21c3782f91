"""The shipped segmentation network: loads offline, beats a colour threshold, and says 'no cable' clearly."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.ariadne import detect_cables
from remodel_vision.errors import NoCableError, VisionError
from remodel_vision.segmentation import (
    DEFAULT_WEIGHTS,
    CableSegmenter,
    MaskDisagreement,
    WeightsError,
    colour_threshold_mask,
    iou,
    mask_disagreement,
    mean_stroke_width_px,
)
from sim_serial.synthetic import SceneSpec, render_scene


@pytest.fixture(scope="module")
def segmenter() -> CableSegmenter:
    return CableSegmenter()


def test_weights_ship_with_their_record(segmenter):
    assert DEFAULT_WEIGHTS.stat().st_size < 2_500_000  # small enough for the repository (float16)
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


@pytest.mark.parametrize(
    "shape, dtype",
    [((1, 1, 3), np.uint8), ((3, 7, 3), np.uint8), ((40, 30, 3), np.uint8), ((1, 3000, 3), np.uint8),
     ((2500, 1, 3), np.uint8), ((240, 320), np.uint8), ((240, 320, 1), np.uint8), ((240, 320, 4), np.uint8),
     ((240, 320, 3), np.uint16), ((1500, 2100, 3), np.uint8)],
)  # fmt: skip
def test_images_of_any_size_grey_or_rgba_give_a_mask_of_their_size(segmenter, shape, dtype):
    mask = segmenter.mask(np.full(shape, 90, dtype))
    assert mask.shape == shape[:2] and mask.dtype == bool


def test_grey_and_rgba_copies_of_a_scene_are_segmented_as_the_scene(segmenter):
    scene = render_scene(SceneSpec(background="plain", cables=1, diameter_m=(0.006, 0.008)), np.random.default_rng(5))
    grey = cv2.cvtColor(scene.image, cv2.COLOR_RGB2GRAY)
    rgba = np.dstack([scene.image, np.full(scene.image.shape[:2], 255, np.uint8)])
    assert iou(segmenter.mask(rgba), segmenter.mask(scene.image)) == 1.0  # the alpha channel is dropped
    assert iou(segmenter.mask(grey), scene.mask_all) > 0.5  # a dark cable on a plain table is seen in grey too


def test_bad_input_and_missing_weights_are_clear_errors(segmenter, tmp_path):
    with pytest.raises(VisionError, match="grey, RGB or RGBA"):
        segmenter.probability(np.zeros((10, 10, 2), np.uint8))
    with pytest.raises(VisionError, match="empty"):
        segmenter.probability(np.zeros((0, 10, 3), np.uint8))
    with pytest.raises(VisionError, match="uint8, uint16"):
        segmenter.probability(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(WeightsError, match="train_segmentation"):
        CableSegmenter(tmp_path / "absent.pt")
    (tmp_path / "junk.pt").write_bytes(b"not weights")
    with pytest.raises(WeightsError):
        CableSegmenter(tmp_path / "junk.pt")


def test_the_network_input_is_each_colour_normalised_in_channels_last_memory():
    torch = pytest.importorskip("torch")
    from remodel_vision.errors import VisionError
    from remodel_vision.segmentation import MEAN, STD, to_network_input

    rng = np.random.default_rng(3)
    images = [rng.integers(0, 256, (40, 60, 3), dtype=np.uint8) for _ in range(2)]
    batch = to_network_input(images, (60, 40))
    assert batch.shape == (2, 3, 40, 60) and batch.dtype == torch.float32
    assert batch.is_contiguous(memory_format=torch.channels_last)
    expected = (np.stack(images).astype(np.float64) / 255.0 - MEAN) / STD
    assert np.allclose(batch.permute(0, 2, 3, 1).numpy(), expected, atol=1e-6)
    resized = to_network_input(images[:1], (30, 20), torch.bfloat16)
    assert resized.shape == (1, 3, 20, 30) and resized.dtype == torch.bfloat16
    with pytest.raises(VisionError, match="uint8"):
        to_network_input([images[0].astype(np.float32)], (60, 40))


def test_folding_batch_norm_keeps_the_function():
    torch = pytest.importorskip("torch")
    from remodel_vision.segmentation import CableNet, fold_batch_norm

    torch.manual_seed(0)
    net = CableNet((4, 8, 12))
    for module in net.modules():  # give the norms statistics of their own, as training would
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            module.weight.data.uniform_(0.5, 1.5)
    net.eval()
    x = torch.randn(2, 3, 48, 64)
    with torch.inference_mode():
        before = net(x)
        folded = fold_batch_norm(net)
        after = folded(x.to(memory_format=torch.channels_last))
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    assert torch.allclose(before, after, atol=1e-4)


@pytest.mark.parametrize("full_resolution", [False, True])
def test_joining_the_skip_convolutions_keeps_the_function(full_resolution):
    torch = pytest.importorskip("torch")
    from remodel_vision.segmentation import CableNet, JoinedConv, fold_batch_norm, join_skip_convolutions

    torch.manual_seed(1)
    net = fold_batch_norm(CableNet((4, 8, 12), full_resolution))
    x = torch.randn(2, 3, 48, 64)
    with torch.inference_mode():
        before = net(x)
        joined = join_skip_convolutions(net)
        after = joined(x.to(memory_format=torch.channels_last))
    assert sum(isinstance(m, JoinedConv) for m in joined.modules()) == 2  # one per decoder block
    assert torch.allclose(before, after, atol=1e-5)
    assert join_skip_convolutions(joined) is joined  # a second call finds nothing left to join


@pytest.mark.parametrize("shape", [(48, 64), (34, 46)])  # even sides; 34 and 46 are not multiples of 4
def test_folding_the_pixel_unshuffle_keeps_the_function(shape):
    torch = pytest.importorskip("torch")
    from remodel_vision.segmentation import CableNet, fold_batch_norm, fold_pixel_unshuffle

    torch.manual_seed(2)
    net = fold_batch_norm(CableNet((4, 8, 12), full_resolution=True))
    x = torch.randn(1, 3, *shape)
    with torch.inference_mode():
        before = net(x)
        folded = fold_pixel_unshuffle(net)
        after = folded(x.to(memory_format=torch.channels_last))
    first = folded.down[0][0]
    assert folded.unshuffle_folded and first.stride == (2, 2) and first.kernel_size == (6, 6)
    assert after.shape == before.shape == (1, 1, *shape)
    assert torch.allclose(before, after, atol=1e-5)
    assert fold_pixel_unshuffle(folded).down[0][0] is first  # a second call finds nothing to fold
    half = CableNet((4, 8), full_resolution=False)
    assert fold_pixel_unshuffle(half) is half and not half.unshuffle_folded


def test_a_converted_full_resolution_network_starts_as_the_half_size_one():
    torch = pytest.importorskip("torch")
    from remodel_vision.segmentation import CableNet, to_full_resolution
    from torch.nn import functional

    torch.manual_seed(1)
    half = CableNet((4, 8, 12)).eval()
    full = to_full_resolution(half).eval()
    assert full.full_resolution and full.widths == half.widths
    x = torch.randn(2, 3, 48, 64)
    with torch.inference_mode():
        expected = functional.interpolate(half(functional.avg_pool2d(x, 2)), scale_factor=2, mode="nearest")
        got = full(x)
    assert got.shape == (2, 1, 48, 64)
    assert torch.allclose(got, expected, atol=1e-4)
    with pytest.raises(WeightsError):
        to_full_resolution(full)


def test_input_size_keeps_small_images_and_scales_large_ones():
    from remodel_vision.segmentation import NETWORK_SIZE, input_size

    assert input_size(640, 480, full_resolution=False) == NETWORK_SIZE
    assert input_size(640, 480, full_resolution=True) == (640, 480)
    assert input_size(512, 512, full_resolution=True) == (512, 512)
    assert input_size(1280, 960, full_resolution=True) == (640, 480)
    width, height = input_size(81, 71, full_resolution=True)
    assert width % 2 == 0 and height % 2 == 0 and abs(width - 81) <= 1 and abs(height - 71) <= 1
    assert input_size(10, 3, full_resolution=True) == (64, 64)  # stretched up: the encoder halves it 4 times
    assert input_size(3000, 1, full_resolution=True) == (3000, 64)


def test_training_crops_keep_scale_and_soft_targets():
    from sim_serial.train_segmentation import CROP, augment_batch

    rng = np.random.default_rng(0)
    image = np.zeros((240, 320, 3), np.uint8)
    mask = np.zeros((240, 320), np.float32)
    mask[:, 150:155] = 1.0  # a vertical band 5 px wide
    mask[:, 155] = 0.5  # and a half-covered column: soft targets keep it soft
    widths = []
    for _ in range(20):
        _, y = augment_batch([(image, mask, True)], 1, rng)
        assert tuple(y.shape) == (1, 1, CROP[1], CROP[0])
        column_sums = y[0, 0].numpy().sum(axis=1)
        if column_sums.max() > 0:
            widths.append(float(np.median(column_sums)))
        assert float(y.min()) >= 0.0 and float(y.max()) <= 1.0
    # The band stays about 5.5 px wide (scale 0.8 to 1.25), not shrunk to half as before.
    assert widths and 4.0 < np.median(widths) < 7.5


def test_crops_of_a_set_with_one_sided_masks_are_never_mirrored():
    from sim_serial.train_segmentation import augment_batch

    image = np.zeros((240, 320, 3), np.uint8)
    step = np.zeros((240, 320), np.float32)
    step[:, :160] = 1.0  # cable on the left, none on the right: a mirrored crop rises left to right

    def mirrored_crops(mirror_ok: bool) -> int:
        rng = np.random.default_rng(3)
        count = 0
        for _ in range(40):
            _, y = augment_batch([(image, step, mirror_ok)], 1, rng)
            row = y[0, 0, 0].numpy()
            count += int(row[-1] > row[0])
        return count

    assert mirrored_crops(False) == 0
    assert mirrored_crops(True) > 5


def test_some_crops_lie_against_the_image_borders():
    from sim_serial.train_segmentation import augment_batch

    image = np.zeros((480, 640, 3), np.uint8)
    edge = np.zeros((480, 640), np.float32)
    edge[-1, :] = 1.0  # only the bottom row is marked
    rng = np.random.default_rng(4)
    touching = 0
    for _ in range(100):
        _, y = augment_batch([(image, edge, True)], 1, rng, crop=(320, 240))
        rows = y[0, 0].numpy().max(axis=1)
        touching += int(rows[0] > 0 or rows[-1] > 0)  # the bottom row, upright or flipped
    # About 10 of 100 (a fifth snapped to top or bottom, half of those to the bottom); uniform crops: under 1.
    assert 4 <= touching <= 20


def test_speckle_is_dropped_and_cables_are_kept():
    from remodel_vision.segmentation import drop_small_blobs

    mask = np.zeros((120, 160), bool)
    mask[60:67, 10:150] = True  # a cable, 7 x 140 = 980 px
    mask[10:30, 10:30] = True  # a 400 px blob
    mask[100, 100] = mask[101, 101] = True  # two pixels joined diagonally (8-connected): one piece of 2
    kept = drop_small_blobs(mask, 401)
    assert kept[60:67, 10:150].all() and kept.sum() == 980
    assert drop_small_blobs(mask, 400).sum() == 1380  # the blob is exactly 400 px: kept
    assert drop_small_blobs(mask, 2).sum() == 1382 and drop_small_blobs(mask, 3).sum() == 1380
    assert np.array_equal(drop_small_blobs(mask, 0), mask)
    assert not drop_small_blobs(np.zeros_like(mask), 10).any()


def test_speckle_is_dropped_from_a_mask_with_more_pieces_than_16_bit_labels():
    from remodel_vision.segmentation import drop_small_blobs
    from scipy import ndimage

    mask = np.zeros((600, 600), bool)
    mask[::2, ::2] = True  # 90,000 lone pixels: more pieces than a 16-bit label can count
    mask[300:310, 20:580] = True  # and one cable across them
    kept = drop_small_blobs(mask, 50)
    labels, _ = ndimage.label(mask, structure=np.ones((3, 3)))  # 8-connected, by another library
    assert np.array_equal(kept, labels == labels[305, 300])  # the cable, with the lone pixels touching it


@pytest.mark.parametrize("specks", [3, 200])  # cleared box by box, and by one look-up over the mask
def test_speckle_inside_a_cable_s_box_goes_and_the_cable_stays(specks):
    import cv2
    from remodel_vision.segmentation import SPECKLE_CLEARED_IN_PLACE, drop_small_blobs

    mask = np.zeros((240, 320), np.uint8)
    cv2.line(mask, (10, 10), (310, 230), 1, 5)  # a diagonal cable: its box is the whole image
    rng = np.random.default_rng(specks)
    placed = 0
    while placed < specks:
        u, v = int(rng.integers(2, 318)), int(rng.integers(2, 238))
        if not mask[v - 2 : v + 3, u - 2 : u + 3].any():  # a lone 1 px speck, apart from all else
            mask[v, u] = 1
            placed += 1
    cable = np.zeros_like(mask)
    cv2.line(cable, (10, 10), (310, 230), 1, 5)
    assert (specks > SPECKLE_CLEARED_IN_PLACE) == (specks == 200)
    given = mask > 0
    kept = drop_small_blobs(given, 20)
    assert np.array_equal(kept, cable > 0)
    assert given.sum() == cable.sum() + specks  # the input is left as it was


FRAMES_FAULTS = """
import mmap, resource
import numpy as np
from remodel_vision.segmentation import CableSegmenter
segmenter = CableSegmenter()
image = (np.random.default_rng(0).random((480, 640, 3)) * 255).astype(np.uint8)
for _ in range(3):  # the heap grows to the frame's peak, and the convolutions are set up
    segmenter.mask(image)
faults = []
for _ in range(10):  # the median frame: a one-off set-up inside a later frame does not count
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    segmenter.mask(image)
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
# The count's control: 8 MB of fresh pages, each written once.
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
fresh = mmap.mmap(-1, 8 << 20)
for offset in range(0, 8 << 20, mmap.PAGESIZE):
    fresh[offset] = 1
control = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(segmenter.keeps_freed_memory, float(np.median(faults)), control)
"""


def test_a_segmenter_keeps_the_memory_its_frames_free():
    import subprocess
    import sys

    from remodel_common import memory

    if memory._glibc() is None:
        pytest.skip("the C library is not glibc: keep_freed_memory does nothing")
    out = subprocess.run([sys.executable, "-c", FRAMES_FAULTS], capture_output=True, text=True, check=True)
    kept, frame_faults, control_faults = out.stdout.split()
    assert kept == "True"
    assert int(control_faults) > 1000  # the count sees fresh pages (8 MB: 2,048 of 4 kB)
    # Without it about 4,000 a 640x480 frame here (glibc's own thresholds settle elsewhere now and then).
    assert float(frame_faults) < 100
    assert not CableSegmenter(keep_freed_memory=False).keeps_freed_memory


def test_the_segmenter_mask_has_no_piece_below_its_minimum(segmenter):
    scene = render_scene(SceneSpec(cables=2, background="drip"), np.random.default_rng(11))
    raw = segmenter.probability(scene.image) > segmenter.threshold
    _, _, stats, _ = cv2.connectedComponentsWithStats(segmenter.mask(scene.image).astype(np.uint8), connectivity=8)
    assert (stats[1:, cv2.CC_STAT_AREA] >= segmenter.min_blob_px).all()
    assert segmenter.mask(scene.image).sum() <= raw.sum()
    assert iou(segmenter.mask(scene.image), scene.mask_all) > 0.5


def test_bfloat16_units_are_read_from_the_cpu_flags():
    import torch
    from remodel_vision.segmentation import cpu_has_bfloat16_units, network_dtype

    assert cpu_has_bfloat16_units("processor : 0\nflags\t\t: fpu sse avx2 amx_bf16 amx_tile\n")
    assert cpu_has_bfloat16_units("flags : fpu avx512f avx512_bf16\n")
    assert not cpu_has_bfloat16_units("flags : fpu sse avx2 avx512f\nbugs : amx_bf16\n")  # flags only
    assert not cpu_has_bfloat16_units("")
    assert network_dtype("float32") == torch.float32 and network_dtype("bfloat16") == torch.bfloat16
    assert network_dtype("auto") == (torch.bfloat16 if cpu_has_bfloat16_units() else torch.float32)
    with pytest.raises(VisionError, match="precision must be one of"):
        network_dtype("float16")


def test_bfloat16_inference_gives_the_float32_mask():
    scenes = [render_scene(SceneSpec(cables=3, background="drip"), np.random.default_rng(k)) for k in (21, 22)]
    exact, fast = CableSegmenter(precision="float32"), CableSegmenter(precision="bfloat16")
    assert str(fast.dtype) == "torch.bfloat16" and str(exact.dtype) == "torch.float32"
    for scene in scenes:
        difference = np.abs(fast.probability(scene.image) - exact.probability(scene.image))
        # bfloat16 keeps 8 bits of mantissa: pixels near the threshold may flip, few and by little. (The
        # shipped LCNetCable, session 26, on these scenes: mean 4e-4, 99.9th percentile 0.053 to 0.056, at
        # most 0.17, masks 0.991 alike; CableNet v2 differed about six times less.)
        assert difference.mean() < 1e-3 and np.percentile(difference, 99.9) < 0.1 and difference.max() < 0.3
        assert iou(fast.mask(scene.image), exact.mask(scene.image)) > 0.98


def test_lovasz_hinge_at_unit_margins_is_twice_one_minus_iou():
    import torch
    from sim_serial.train_segmentation import loss_fn, lovasz_hinge

    rng = np.random.default_rng(5)
    truth = rng.random((2, 1, 12, 16)) < 0.3
    predicted = truth ^ (rng.random(truth.shape) < 0.2)  # a fifth of the pixels wrong
    # Logits of +-1: right pixels have hinge error 0, wrong ones 2, and the Lovasz extension of
    # the Jaccard loss at 2 * (indicator of the mistakes) is 2 * (1 - IoU).
    logits = torch.from_numpy(np.where(predicted, 1.0, -1.0))
    target = torch.from_numpy(truth.astype(np.float64))
    expected = np.mean([2 * (1 - iou(p[0], t[0])) for p, t in zip(predicted, truth, strict=True)])
    assert float(lovasz_hinge(logits, target)) == pytest.approx(expected, rel=1e-9)
    # Correct with a margin: no loss; soft targets count as cable from 0.5.
    assert float(lovasz_hinge(3 * (2 * target - 1), target * 0.6)) == 0.0
    with pytest.raises(ValueError, match="bce\\+lovasz"):
        loss_fn(logits, target, "dice")


def test_train_segmentation_writes_loadable_weights_and_a_record(tmp_path):
    from sim_serial.train_segmentation import main

    output = tmp_path / "tiny.pt"
    code = main(
        ["--output", str(output), "--iterations", "3", "--synthetic", "3", "--batch", "2", "--widths", "4", "8"]
    )
    assert code == 0
    loaded = CableSegmenter(output)
    assert loaded.net.widths == (4, 8)
    assert loaded.record.data["iterations"] == 3 and loaded.record.data["data"]["synthetic_scenes"] == 3
    from remodel_vision.segmentation import cpu_has_bfloat16_units

    assert loaded.record.data["precision"] == ("bfloat16 autocast" if cpu_has_bfloat16_units() else "float32")
    assert loaded.probability(np.zeros((60, 80, 3), np.uint8)).shape == (60, 80)
    # Fine-tuning starts from those weights and keeps their widths.
    tuned = tmp_path / "tuned.pt"
    code = main(
        [
            *("--output", str(tuned), "--init-weights", str(output)),
            *("--iterations", "2", "--synthetic", "2", "--precision", "float32"),
        ]
    )
    assert code == 0
    assert CableSegmenter(tuned).record.data["precision"] == "float32"
    assert CableSegmenter(tuned).net.widths == (4, 8)
    assert CableSegmenter(tuned).record.data["data"]["initial_weights"] == str(output)
    # Converted to full resolution: the output keeps the image's own pixels, odd sizes included.
    full = tmp_path / "full.pt"
    code = main(
        [
            "--output",
            str(full),
            "--init-weights",
            str(output),
            "--full-resolution",
            "--iterations",
            "2",
            "--synthetic",
            "2",
            "--batch",
            "2",
        ]
    )
    assert code == 0
    segmenter = CableSegmenter(full)
    assert segmenter.net.full_resolution and segmenter.record.data["crop"] == [320, 240]
    assert segmenter.record.data["data"]["initial_weights_converted_to_full_resolution"] is True
    assert segmenter.probability(np.zeros((61, 81, 3), np.uint8)).shape == (61, 81)
    with pytest.raises(SystemExit):
        main(["--output", str(output), "--real-fraction", "1.5"])
    with pytest.raises(SystemExit):
        main(["--output", str(output), "--init-weights", str(tmp_path / "absent.pt")])


def test_train_segmentation_writes_the_weights_average_and_the_last_step_beside_it(tmp_path):
    import torch
    from remodel_vision.segmentation import load_cable_net
    from sim_serial.train_segmentation import main

    flags = ["--iterations", "4", "--synthetic", "3", "--batch", "2", "--widths", "4", "8", "--precision", "float32"]
    plain, averaged = tmp_path / "plain.pt", tmp_path / "averaged.pt"
    assert main(["--output", str(plain), *flags]) == 0
    assert main(["--output", str(averaged), "--ema-decay", "0.5", *flags]) == 0
    last = tmp_path / "averaged_last.pt"
    assert last.is_file() and not (tmp_path / "plain_last.pt").exists()
    record = CableSegmenter(averaged).record.data
    assert "decay 0.5" in record["weights"] and record["last_step_weights"] == "averaged_last.pt"
    assert "last step" in CableSegmenter(last).record.data["weights"]

    def weights(path):
        return {k: v.float() for k, v in torch.load(path, weights_only=True)["state_dict"].items()}

    # The same seed, the same steps: the last step's weights are the run without an average, and the
    # average is not (with decay 0.5 it is mostly the last two steps, their half-and-half mix).
    a, b, c = weights(plain), weights(last), weights(averaged)
    assert all(torch.allclose(a[k], b[k]) for k in a)
    moved = [k for k in a if a[k].is_floating_point() and not torch.allclose(a[k], c[k], atol=1e-3)]
    assert moved, "the averaged weights equal the last step's"
    assert isinstance(load_cable_net(averaged), type(load_cable_net(plain)))
    with pytest.raises(SystemExit):
        main(["--output", str(plain), "--ema-decay", "1.0", *flags])


def test_the_network_compiled_for_a_size_gives_the_same_probabilities_and_serves_that_size_only():
    segmenter = CableSegmenter(precision="float32")
    scene = render_scene(SceneSpec(cables=2, background="drip"), np.random.default_rng(31))
    height, width = scene.image.shape[:2]
    eager = segmenter.probability(scene.image)
    assert not segmenter.compiled_for(width, height)
    assert segmenter.compile_for(width, height) > 0.0
    assert segmenter.compiled_for(width, height) and not segmenter.compiled_for(width // 2, height // 2)
    assert segmenter.compile_for(width, height) == 0.0  # once a size
    shape = segmenter._input_shape(width, height)
    compiled, calls = segmenter._compiled[shape], []

    def spy(batch):  # the compiled network itself still runs
        calls.append(tuple(batch.shape))
        return compiled(batch)

    segmenter._compiled[shape] = spy
    np.testing.assert_allclose(segmenter.probability(scene.image), eager, atol=1e-4)
    small = np.ascontiguousarray(scene.image[::2, ::2])
    segmenter.probability(small)  # another size: the network as loaded
    assert calls == [shape]


def test_a_compiler_that_cannot_run_is_a_clear_error_and_the_network_still_answers(monkeypatch, tmp_path):
    import torch

    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "cache"))  # nothing compiled before is reused
    segmenter = CableSegmenter(precision="float32")
    image = render_scene(SceneSpec(cables=1, background="plain"), np.random.default_rng(32)).image[:240, :320]
    no_compiler = torch._inductor.config.patch({"cpp.cxx": (str(tmp_path / "no-such-g++"),)})
    failed = pytest.raises(VisionError, match=r"compiling the segmentation network for 320x240 failed .*g\+\+")
    with no_compiler, failed:
        segmenter.compile_for(320, 240)
    assert not segmenter.compiled_for(320, 240)
    assert segmenter.probability(np.ascontiguousarray(image)).shape == (240, 320)


def _stroke(width_px: int, row: int = 50, shape: tuple[int, int] = (120, 300)) -> np.ndarray:
    """A straight cable ``width_px`` wide across the middle of the image, sloping down 10 px over 260."""
    y, x = np.mgrid[: shape[0], : shape[1]]
    normal = np.array([-10.0, 260.0]) / np.hypot(10.0, 260.0)
    across = (x - 20) * normal[0] + (y - row) * normal[1]
    return (np.abs(across) < width_px / 2) & (x >= 20) & (x < 280)


def test_mask_disagreement_tells_a_wider_drawing_from_a_false_cable_and_a_missed_one():
    truth = _stroke(5) | _stroke(5, row=100)
    predicted = _stroke(11)  # the first cable drawn 3 px wider each side, the second one missed
    predicted[5:9, 40:200] = True  # a straight edge far from any cable, taken for one
    parts = mask_disagreement(predicted, truth, near_px=6)
    shares = parts.shares()
    assert parts.predicted_beside_px > 0 and parts.predicted_away_px == 4 * 160
    assert parts.annotated_away_px == np.count_nonzero(_stroke(5, row=100) & ~predicted)
    assert parts.annotated_beside_px == 0  # the wider drawing covers the first cable entirely
    assert shares["agreed"] == pytest.approx(iou(predicted, truth))
    assert sum(shares.values()) == pytest.approx(1.0)
    # Counts add over images, so a split's shares pool its pixels.
    both = parts + mask_disagreement(truth, truth)
    assert both.agreed_px == parts.agreed_px + np.count_nonzero(truth)
    assert both.union_px == parts.union_px + np.count_nonzero(truth)


def test_mask_disagreement_of_empty_masks_and_bad_input():
    empty = np.zeros((40, 50), bool)
    assert mask_disagreement(empty, empty) == MaskDisagreement()
    assert set(MaskDisagreement().shares().values()) == {0.0}
    cable = empty.copy()
    cable[20, 5:45] = True
    assert mask_disagreement(empty, cable).annotated_away_px == 40  # nothing predicted: all of it missed
    with pytest.raises(VisionError, match="different shapes"):
        mask_disagreement(empty, np.zeros((40, 51), bool))
    with pytest.raises(VisionError, match="near_px"):
        mask_disagreement(empty, empty, near_px=-1)


@pytest.mark.parametrize("width_px", [3, 6, 12, 20])
def test_mean_stroke_width_is_the_drawn_width_to_a_pixel(width_px):
    assert mean_stroke_width_px(_stroke(width_px)) == pytest.approx(width_px, abs=1.0)
    assert np.isnan(mean_stroke_width_px(np.zeros((10, 10), bool)))
