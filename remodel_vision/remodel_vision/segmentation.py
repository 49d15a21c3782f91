"""Cable segmentation: a small PyTorch encoder-decoder from an RGB image to a cable probability map.

``CableSegmenter`` runs either architecture a weights file names: ``CableNet`` (here) or
``LCNetCable`` (:mod:`remodel_vision.lcnet`, the shipped one since session 26). CableNet is
sized for two CPU cores: its convolutions run at 320x240 for a 640x480
image. A full-resolution CableNet (the one shipped until session 25) folds each 2x2 block of
pixels into channels on the way in and unfolds four logits per position on
the way out, so it sees and draws the image's own pixels at the cost of
half-size convolutions; an older half-size network resizes the image down
and its probability map back up. The trained weights ship with the package
(``data/cable_seg.pt``, float16) together with the record of how they were
trained (``data/cable_seg.json``); nothing is downloaded. Retrain with
``train_segmentation`` (see docs/vision.md). No rclpy here.
"""

from __future__ import annotations

import json
import pickle
import time
from collections.abc import Callable
from dataclasses import astuple, dataclass, fields
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt
import torch
from torch import nn
from torch.nn import functional
from torch.nn.utils.fusion import fuse_conv_bn_eval

from remodel_common import memory

from .errors import VisionError, WeightsError
from .lcnet import LCNetCable, fold_for_inference

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_WEIGHTS = DATA_DIR / "cable_seg.pt"
NETWORK_SIZE = (320, 240)  # (width, height) a half-size network sees
MAX_INPUT_PIXELS = 640 * 480  # larger images are scaled down to this many pixels for a full-resolution network
MIN_INPUT_SIDE = 64  # smaller images are scaled up to this side first: the encoder halves them four times
SPECKLE_CLEARED_IN_PLACE = 64  # more small pieces than this: one look-up over the whole mask is quicker


def as_rgb8(image: npt.NDArray[np.generic]) -> npt.NDArray[np.uint8]:
    """An image as (H, W, 3) uint8 RGB: grey (H, W) or (H, W, 1) repeated, RGBA's alpha dropped, 16-bit
    scaled down; VisionError for anything else (what it got, and what it takes)."""
    array = np.asarray(image)
    if array.size == 0:
        raise VisionError(f"the image is empty ({array.shape}): nothing to segment")
    if array.dtype == np.uint16:
        array = (array >> 8).astype(np.uint8)
    if array.dtype != np.uint8:
        raise VisionError(f"expected 8- or 16-bit pixels (uint8, uint16), got {array.dtype}")
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] not in (1, 3, 4):
        raise VisionError(f"expected a grey, RGB or RGBA image (H, W[, 1|3|4]), got shape {array.shape}")
    if array.shape[2] == 1:
        return np.ascontiguousarray(np.repeat(array, 3, axis=2))
    return np.ascontiguousarray(array[:, :, :3])


MEAN = np.array([0.485, 0.456, 0.406], np.float32)
STD = np.array([0.229, 0.224, 0.225], np.float32)


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class CableNet(nn.Module):
    """U-Net-like: four scales down, skip connections up, one logit per pixel.

    ``full_resolution``: the input's 2x2 pixel blocks become 12 channels
    (pixel unshuffle) and the head's 4 logits per position become a 2x2 block
    (pixel shuffle): output at the input's size, convolutions at half of it.
    The input's height and width must then be even.
    """

    def __init__(self, widths: tuple[int, ...] = (16, 24, 48, 64, 96), full_resolution: bool = False) -> None:
        super().__init__()
        self.widths = widths
        self.full_resolution = full_resolution
        fold = 4 if full_resolution else 1
        self.down = nn.ModuleList()
        cin = 3 * fold
        for width in widths:
            self.down.append(_block(cin, width))
            cin = width
        self.up = nn.ModuleList(_block(widths[k + 1] + widths[k], widths[k]) for k in reversed(range(len(widths) - 1)))
        self.head = nn.Conv2d(widths[0], fold, 1)
        self.unshuffle_folded = False  # set by fold_pixel_unshuffle (inference only)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.full_resolution and not self.unshuffle_folded:
            x = functional.pixel_unshuffle(x, 2)
        skips = []
        for k, block in enumerate(self.down):
            x = block(x if k == 0 else functional.max_pool2d(x, 2))
            skips.append(x)
        for block, skip in zip(self.up, reversed(skips[:-1]), strict=True):
            x = functional.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            layers = cast(nn.Sequential, block)
            first = layers[0]  # a JoinedConv at inference (join_skip_convolutions): no concatenation
            x = layers[1:](first(x, skip)) if isinstance(first, JoinedConv) else layers(torch.cat((x, skip), dim=1))
        logits: torch.Tensor = self.head(x)
        # The shuffle is quicker from the plain layout than from channels-last (0.43 against 0.74 ms here).
        return functional.pixel_shuffle(logits.contiguous(), 2) if self.full_resolution else logits


def to_full_resolution(net: CableNet) -> CableNet:
    """A full-resolution CableNet that starts as ``net`` (a half-size one): the start of a fine-tuning.

    Its first convolution gives each of a 2x2 block's pixels a quarter of the
    old weight, which is the old convolution applied to the block's mean (the
    2x2 area resize); its head repeats the old logit over the block. So the
    new network's output is the old one's, pixel-replicated, before training.
    """
    if net.full_resolution:
        raise WeightsError("the network is full-resolution already")
    wide = CableNet(net.widths, full_resolution=True)
    state = net.state_dict()
    first = "down.0.0.weight"
    # pixel_unshuffle orders channels as (colour, dy, dx): colour c's four pixels are 4c .. 4c + 3.
    state[first] = state[first].repeat_interleave(4, dim=1) / 4.0
    state["head.weight"] = state["head.weight"].repeat(4, 1, 1, 1)
    state["head.bias"] = state["head.bias"].repeat(4)
    wide.load_state_dict(state)
    return wide


class JoinedConv(nn.Module):
    """``conv(cat(upsampled, skip))`` computed as ``conv_a(upsampled) + conv_b(skip)``: the same sums, with
    the convolution's input channels split in two, and without the concatenation's copy of both tensors
    (machine B, two cores, float32, a 640x480 frame: a median 6.5 % less network time over 150 paired
    calls; outputs equal to 1e-5)."""

    def __init__(self, conv: nn.Conv2d, upsampled_channels: int) -> None:
        super().__init__()
        weight = conv.weight.detach()
        kernel, padding, out_channels = conv.kernel_size[0], int(conv.padding[0]), conv.out_channels
        skip_channels = conv.in_channels - upsampled_channels
        self.from_upsampled = nn.Conv2d(upsampled_channels, out_channels, kernel, padding=padding)
        self.from_skip = nn.Conv2d(skip_channels, out_channels, kernel, padding=padding, bias=False)
        with torch.no_grad():
            self.from_upsampled.weight.copy_(weight[:, :upsampled_channels])
            self.from_skip.weight.copy_(weight[:, upsampled_channels:])
            if conv.bias is not None:
                self.from_upsampled.bias.copy_(conv.bias.detach())  # type: ignore[union-attr]
            else:
                self.from_upsampled.bias.zero_()  # type: ignore[union-attr]

    def forward(self, upsampled: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.from_upsampled(upsampled)
        return out.add_(self.from_skip(skip))


def fold_pixel_unshuffle(net: CableNet) -> CableNet:
    """A full-resolution network's pixel unshuffle and first 3x3 convolution as one 6x6 convolution of
    stride 2 on the image itself (inference only, in place; a half-size network is left as it is).

    Unshuffled channel 4c + 2dy + dx at (i, j) is pixel (2i + dy, 2j + dx) of colour c, so the 3x3
    kernel's tap (ki, kj) on it is the 6x6 kernel's tap (2ki + dy, 2kj + dx), and one half-size pixel of
    zero padding is two of the image's: the same sums without the unshuffled copy of the image
    (2.6 -> 1.5 ms a 640x480 frame on machine B).
    """
    if not net.full_resolution or net.unshuffle_folded:
        return net
    block = cast(nn.Sequential, net.down[0])
    conv = cast(nn.Conv2d, block[0])
    if conv.kernel_size != (3, 3) or conv.padding != (1, 1) or conv.stride != (1, 1):
        raise WeightsError(f"fold_pixel_unshuffle expects a 3x3 first convolution with padding 1, got {conv}")
    colours = conv.in_channels // 4
    strided = nn.Conv2d(colours, conv.out_channels, 6, stride=2, padding=2, bias=conv.bias is not None)
    with torch.no_grad():
        weight = conv.weight.detach()
        for c in range(colours):
            for dy in range(2):
                for dx in range(2):
                    strided.weight[:, c, dy::2, dx::2] = weight[:, 4 * c + 2 * dy + dx]
        if conv.bias is not None:
            strided.bias.copy_(conv.bias.detach())  # type: ignore[union-attr]
    block[0] = strided
    net.unshuffle_folded = True
    return net


def join_skip_convolutions(net: CableNet) -> CableNet:
    """Replace the first convolution of each decoder block by a :class:`JoinedConv` (inference only, in place:
    the network computes the same function and can no longer be saved as CableNet weights)."""
    for block, k in zip(net.up, reversed(range(len(net.widths) - 1)), strict=True):
        layers = cast(nn.Sequential, block)
        if isinstance(layers[0], nn.Conv2d):
            layers[0] = JoinedConv(layers[0], net.widths[k + 1])
    return net


def fold_batch_norm(net: CableNet) -> CableNet:
    """Fold every BatchNorm into the convolution before it (inference only, in place).

    The same function, about a quarter less time on the CPU; with the
    channels-last layout the network runs in roughly half its plain time.
    """
    net.eval()
    for module in net.modules():
        if not isinstance(module, nn.Sequential):
            continue
        layers = list(module)
        folded: list[nn.Module] = []
        k = 0
        while k < len(layers):
            if k + 1 < len(layers) and isinstance(layers[k], nn.Conv2d) and isinstance(layers[k + 1], nn.BatchNorm2d):
                folded.append(fuse_conv_bn_eval(layers[k], layers[k + 1]))  # type: ignore[arg-type,type-var]
                k += 2
            else:
                folded.append(layers[k])
                k += 1
        while len(module):
            del module[0]
        for layer in folded:
            module.append(layer)
    return net


def input_size(width: int, height: int, full_resolution: bool) -> tuple[int, int]:
    """(width, height) the network is given for an image of this size.

    Half-size networks: always NETWORK_SIZE. Full-resolution ones: the
    image's own size rounded to even, scaled down to MAX_INPUT_PIXELS if larger,
    and no side under MIN_INPUT_SIDE (a tiny or very narrow image is stretched up).
    """
    if not full_resolution:
        return NETWORK_SIZE
    scale = min(1.0, float(np.sqrt(MAX_INPUT_PIXELS / (width * height))))
    return (
        max(MIN_INPUT_SIDE, round(width * scale / 2) * 2),
        max(MIN_INPUT_SIDE, round(height * scale / 2) * 2),
    )


# Each colour's 256 byte values, normalised: (1, 256, 3) float32, the table cv2.LUT reads per channel.
_INPUT_TABLE = ((np.arange(256, dtype=np.float32)[:, None] / 255.0 - MEAN) / STD).astype(np.float32)[None]


def to_network_input(
    images_rgb: list[npt.NDArray[np.uint8]], size: tuple[int, int] = NETWORK_SIZE, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Resize to ``size`` (width, height) and normalise: (N, 3, H, W) of ``dtype`` in channels-last memory.
    The images must be (H, W, 3) uint8 (:func:`as_rgb8` makes them so)."""
    resized = [
        img if img.shape[1::-1] == size else cv2.resize(img, size, interpolation=cv2.INTER_AREA) for img in images_rgb
    ]
    # One table look-up a byte turns it into the normalised float (0.39 against 1.04 ms for a 640x480
    # frame with torch's convert, scale and shift). (N, H, W, 3) in memory is what PyTorch calls
    # channels-last, so the permute is a view.
    for img in resized:
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise VisionError(f"the network takes (H, W, 3) uint8 images, got {img.shape} {img.dtype} (see as_rgb8)")
    normalised = [cv2.LUT(np.ascontiguousarray(img), _INPUT_TABLE) for img in resized]
    stacked = normalised[0][None] if len(normalised) == 1 else np.stack(normalised)
    batch = torch.from_numpy(stacked).permute(0, 3, 1, 2)
    return batch if dtype == torch.float32 else batch.to(dtype)


PRECISIONS = ("auto", "float32", "bfloat16")


def cpu_has_bfloat16_units(cpuinfo: str | None = None) -> bool:
    """Whether this CPU multiplies bfloat16 matrices in hardware (AMX or AVX-512 BF16; Linux's flags)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:  # not Linux: stay with float32
            return False
    flags = next((line.split(":", 1)[1].split() for line in cpuinfo.splitlines() if line.startswith("flags")), [])
    return "amx_bf16" in flags or "avx512_bf16" in flags


def network_dtype(precision: str) -> torch.dtype:
    """The dtype for ``precision``: ``auto`` is bfloat16 where the CPU has bfloat16 units, else float32."""
    if precision not in PRECISIONS:
        raise VisionError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return torch.bfloat16 if cpu_has_bfloat16_units() else torch.float32
    return torch.bfloat16 if precision == "bfloat16" else torch.float32


@dataclass(frozen=True)
class TrainingRecord:
    """What the shipped weights were trained on (read from data/cable_seg.json)."""

    data: dict[str, object]


# What a weights file's "architecture" names (CableNet's files before LCNetCable have none).
ARCHITECTURES = ("cablenet", "lcnet")
SegmentationNet = CableNet | LCNetCable


def load_cable_net(path: Path) -> SegmentationNet:
    """The network saved at ``path`` by train_segmentation (a CableNet or an LCNetCable, as the file's
    ``architecture`` says), in float32 (training mode). Raises WeightsError."""
    if not path.is_file():
        raise WeightsError(f"no segmentation weights at {path}: train them with train_segmentation")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
        architecture = checkpoint.get("architecture", "cablenet")
        net: SegmentationNet
        if architecture == "lcnet":
            net = LCNetCable(
                tuple(checkpoint["widths"]),
                bool(checkpoint.get("pixel_skip", False)),
                str(checkpoint.get("decoder", "light")),  # files from before the option: the light one
            )
        elif architecture == "cablenet":
            net = CableNet(tuple(checkpoint["widths"]), bool(checkpoint.get("full_resolution", False)))
        else:
            raise WeightsError(f"{path}: unknown architecture '{architecture}' (this version knows {ARCHITECTURES})")
        net.load_state_dict({k: v.float() for k, v in checkpoint["state_dict"].items()})
    except (RuntimeError, KeyError, ValueError, EOFError, pickle.UnpicklingError) as exc:
        raise WeightsError(f"{path} does not hold segmentation weights: {exc}") from exc
    return net


def prepared_for_inference(net: SegmentationNet) -> SegmentationNet:
    """``net`` with its batch norms and other foldable layers folded in (in place, eval mode)."""
    if isinstance(net, LCNetCable):
        return fold_for_inference(net)
    return fold_pixel_unshuffle(join_skip_convolutions(fold_batch_norm(net)))


# Mask pieces below this many pixels are speckle. Chosen on cables_dataset's training split: the
# largest of 150, 200, 300, 400 and 600 that loses no annotated cable (its smallest is 330 px; at
# 400 one goes and instance IoU falls). IoU there 0.720 -> 0.723; 600 would give 0.734 but drops cables.
MIN_BLOB_PX = 300


class CableSegmenter:
    """The trained network, ready for inference on the CPU.

    ``precision`` ``auto`` runs it in bfloat16 where the CPU has bfloat16 units
    (about half the float32 time here, the same IoU on both real validation sets
    to 0.0003), in float32 elsewhere; ``self.dtype`` says which.

    ``keep_freed_memory`` (default on) has this process's malloc keep the
    buffers a frame frees for the next one
    (:func:`remodel_common.memory.keep_freed_memory`; process-wide): without
    it each frame faults in a few thousand fresh pages. ``self.keeps_freed_memory``
    says whether it took effect (not on a C library other than glibc).

    :meth:`compile_for` compiles the network for one frame size with TorchInductor, the weights frozen
    in as constants (machine B, float32: 33 -> 29 ms a 640x480 frame's network; 10 to 30 s to compile,
    a C++ compiler needed); frames of that size then use it, others the network as loaded.
    """

    def __init__(
        self,
        weights: str | Path = DEFAULT_WEIGHTS,
        threshold: float = 0.5,
        threads: int = 2,
        min_blob_px: int = MIN_BLOB_PX,
        precision: str = "auto",
        keep_freed_memory: bool = True,
    ) -> None:
        path = Path(weights)
        self.keeps_freed_memory = memory.keep_freed_memory() if keep_freed_memory else False
        self.dtype = network_dtype(precision)
        net = prepared_for_inference(load_cable_net(path))
        net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        self.net = net.to(self.dtype)
        self.threshold = threshold
        self.min_blob_px = min_blob_px
        torch.set_num_threads(threads)
        self._compiled: dict[tuple[int, ...], Callable[[torch.Tensor], torch.Tensor]] = {}
        record = path.with_suffix(".json")
        self.record = TrainingRecord(json.loads(record.read_text()) if record.is_file() else {})

    @torch.inference_mode()
    def probability(self, image_rgb: npt.NDArray[np.generic]) -> npt.NDArray[np.float32]:
        """Cable probability per pixel, (H, W) in [0, 1], at the image's own size. Any size; grey, RGB or
        RGBA (:func:`as_rgb8`)."""
        image_rgb = as_rgb8(image_rgb)
        height, width = image_rgb.shape[:2]
        size = input_size(width, height, self.net.full_resolution)
        batch = to_network_input([image_rgb], size, self.dtype)
        logits = self._compiled.get(tuple(batch.shape), self.net)(batch)[0, 0].float()
        prob = torch.sigmoid(logits).contiguous().numpy()
        if prob.shape == (height, width):
            return prob
        return np.asarray(cv2.resize(prob, (width, height), interpolation=cv2.INTER_LINEAR), dtype=np.float32)

    def _input_shape(self, width: int, height: int) -> tuple[int, ...]:
        return (1, 3, *reversed(input_size(width, height, self.net.full_resolution)))

    def compiled_for(self, width: int, height: int) -> bool:
        """Whether frames of this size (pixels) run the compiled network."""
        return self._input_shape(width, height) in self._compiled

    @torch.inference_mode()
    def compile_for(self, width: int, height: int) -> float:
        """Compile the network for frames of ``width`` x ``height`` pixels now; the seconds it took.

        Raises VisionError, saying what to do, where TorchInductor cannot (no C++ compiler, an
        unsupported CPU or dtype); the network as loaded stays in use then.
        """
        shape = self._input_shape(width, height)
        if shape in self._compiled:
            return 0.0
        start = time.perf_counter()
        # Freezing folds the weights in as constants (prepacked for the CPU's convolution library):
        # most of the gain. It is process-wide, and only this network is compiled in a process.
        import torch._inductor.config as inductor_config

        inductor_config.freezing = True
        compiled = torch.compile(self.net, dynamic=False)  # static shapes: code for this size alone
        # Made as the frames are (the same strides and dtype), so that the frames pass its guards.
        example = to_network_input([np.zeros((shape[2], shape[3], 3), np.uint8)], (shape[3], shape[2]), self.dtype)
        try:
            compiled(example)
        except Exception as exc:  # the compiler's failures have no common base; any leaves the eager network
            raise VisionError(
                f"compiling the segmentation network for {width}x{height} failed ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0] if str(exc) else ''}); install a C++ compiler (g++), or leave "
                "compiling off"
            ) from exc
        self._compiled[shape] = compiled
        return time.perf_counter() - start

    def mask(self, image_rgb: npt.NDArray[np.generic]) -> npt.NDArray[np.bool_]:
        """Pixels above the threshold, without pieces smaller than ``min_blob_px`` pixels (speckle)."""
        return drop_small_blobs(self.probability(image_rgb) > self.threshold, self.min_blob_px)


def drop_small_blobs(mask: npt.NDArray[np.bool_], min_blob_px: int) -> npt.NDArray[np.bool_]:
    """``mask`` without its 8-connected pieces of fewer than ``min_blob_px`` pixels (0 keeps all)."""
    if min_blob_px <= 0:
        return mask
    mask = np.ascontiguousarray(mask, dtype=bool)
    # 16-bit labels where they cannot run out (fewer cable pixels than labels): 1.4 -> 0.9 ms a frame.
    label_type = cv2.CV_16U if np.count_nonzero(mask) < 65535 else cv2.CV_32S
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8, ltype=label_type)
    small = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] < min_blob_px) + 1
    if len(small) == 0:
        return mask
    if len(small) > SPECKLE_CLEARED_IN_PLACE:
        keep = stats[:, cv2.CC_STAT_AREA] >= min_blob_px
        keep[0] = False  # the background
        return np.asarray(keep[labels], dtype=bool)
    # A few specks (the usual frame has 0 to 5): clear each inside its own box rather than
    # looking every pixel up (2.2 -> 1.5 ms a 640x480 mask on machine B).
    kept = mask.copy()
    for label in small.tolist():
        x, y, w, h = stats[label, :4].tolist()
        box = kept[y : y + h, x : x + w]
        box[labels[y : y + h, x : x + w] == label] = False
    return kept


def colour_threshold_mask(image_rgb: npt.NDArray[np.uint8], saturation_min: int = 110) -> npt.NDArray[np.bool_]:
    """A simple baseline: strongly coloured pixels are cable (what the network must beat)."""
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    return np.asarray((hsv[..., 1] >= saturation_min) & (hsv[..., 2] >= 40), dtype=bool)


def iou(predicted: npt.NDArray[np.bool_], truth: npt.NDArray[np.bool_]) -> float:
    """TP / (TP + FP + FN); 1 when both are empty."""
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


def dice(predicted: npt.NDArray[np.bool_], truth: npt.NDArray[np.bool_]) -> float:
    """2 TP / (2 TP + FP + FN); 1 when both are empty."""
    total = predicted.sum() + truth.sum()
    return float(2 * np.logical_and(predicted, truth).sum() / total) if total else 1.0


@dataclass(frozen=True)
class MaskDisagreement:
    """Where a predicted mask and its annotation part, in pixels. "Beside" is within ``near_px`` of the
    other mask (the two drew the same cable, one wider: a width convention or a blurred edge); "away" is
    further (background taken for cable, or a cable missed). Counts add over images, so a split's shares
    weigh every pixel alike, as a pooled IoU would."""

    agreed_px: int = 0
    predicted_beside_px: int = 0
    predicted_away_px: int = 0
    annotated_beside_px: int = 0
    annotated_away_px: int = 0

    def __add__(self, other: MaskDisagreement) -> MaskDisagreement:
        return MaskDisagreement(*(a + b for a, b in zip(astuple(self), astuple(other), strict=True)))

    @property
    def union_px(self) -> int:
        return sum(astuple(self))

    def shares(self) -> dict[str, float]:
        """Each count as a share of the union (they sum to 1; ``agreed`` is the pooled IoU); all 0 when empty."""
        union = self.union_px
        return {
            field.name.removesuffix("_px"): (getattr(self, field.name) / union if union else 0.0)
            for field in fields(self)
        }


def mask_disagreement(
    predicted: npt.NDArray[np.bool_], truth: npt.NDArray[np.bool_], near_px: float = 6.0
) -> MaskDisagreement:
    """Split the union of ``predicted`` and ``truth`` (same shape) into agreed, predicted only and annotated
    only, each of the last two beside the other mask (within ``near_px``, Euclidean) or away from it."""
    if predicted.shape != truth.shape:
        raise VisionError(f"mask_disagreement: masks of different shapes {predicted.shape} and {truth.shape}")
    if near_px < 0:
        raise VisionError(f"mask_disagreement: near_px must be >= 0, got {near_px}")
    predicted, truth = predicted.astype(bool), truth.astype(bool)

    def distance_to(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float32]:
        if not mask.any():  # nothing to be beside: every pixel is away
            return np.full(mask.shape, np.inf, np.float32)
        return np.asarray(cv2.distanceTransform((~mask).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE), np.float32)

    predicted_only, annotated_only = predicted & ~truth, truth & ~predicted
    near_truth, near_predicted = distance_to(truth) <= near_px, distance_to(predicted) <= near_px
    return MaskDisagreement(
        agreed_px=int(np.count_nonzero(predicted & truth)),
        predicted_beside_px=int(np.count_nonzero(predicted_only & near_truth)),
        predicted_away_px=int(np.count_nonzero(predicted_only & ~near_truth)),
        annotated_beside_px=int(np.count_nonzero(annotated_only & near_predicted)),
        annotated_away_px=int(np.count_nonzero(annotated_only & ~near_predicted)),
    )


def mean_stroke_width_px(mask: npt.NDArray[np.bool_]) -> float:
    """A mask's mean width in pixels: the width of the strip with its area and outline, the smaller root
    of ``w**2 - (outline / 2) w + area`` (a w x L strip has area w L and half-outline w + L; for long
    strokes about area over half the outline). Holes count as outline; a compact blob gives the side of
    a square of its area; nan for an empty mask."""
    mask8 = np.ascontiguousarray(mask, dtype=np.uint8)
    area = int(np.count_nonzero(mask8))
    if area == 0:
        return float("nan")
    contours, _ = cv2.findContours(mask8, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    # The contour runs through the boundary pixels' centres: each piece's outline one pixel short a side.
    half_outline = sum(cv2.arcLength(contour, True) for contour in contours) / 2 + 2 * len(contours)
    discriminant = half_outline**2 - 4 * area
    if discriminant <= 0:
        return float(np.sqrt(area))
    return float((half_outline - np.sqrt(discriminant)) / 2)
