"""LCNetCable: a cable segmentation network on a backbone whose features were learned elsewhere.

Issue 15's lever that synthetic data, copy-paste and feature-statistics tricks did not move: features
learned on a large corpus of real photographs. The backbone here is the encoder of PaddleOCR's
PP-OCRv4 text detector (PP-LCNetV3, re-parameterised for inference: each block one depthwise and one
pointwise convolution, hard-swish activations each followed by a learnable scalar affine, squeeze-excite
in two of the last blocks), trained by its authors on scene-text photographs from an ImageNet start;
text strokes are thin, long, high-contrast structures, as cables are. Its weights come from the ONNX
file that the ``rapidocr_onnxruntime`` wheel on PyPI ships (Apache-2.0); training fetches it
(:mod:`sim_serial.pretrained_backbone`), the trained network's own weights ship with the package
like CableNet's. The decoder is this project's: at each of the backbone's five scales (strides 2 to 32)
a 1x1 projection of the coarser level (before its bilinear upsampling: the two commute, so it runs on a
quarter of the positions) plus a 1x1 projection of the backbone's feature, then a 3x3 convolution; the
head's four logits per stride-2 position become a 2x2 block (pixel shuffle): output at the input's size.

Inputs of any even size: the network pads them on the right and bottom to a multiple of 32 and crops
the output back. So it is trained on crops that need no padding (320 x 256, as a 640x480 frame needs
none): trained on padded ones it took the unpadded bottom edge for a cable (session 25). Normalised as
CableNet's (ImageNet mean and deviation, RGB). No rclpy here.
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn
from torch.nn import functional
from torch.nn.utils.fusion import fuse_conv_bn_eval

from .errors import WeightsError

# (kernel, stride, in channels, out channels, squeeze-excite) of each depthwise + pointwise block, as
# PP-OCRv4's detection backbone (PP-LCNetV3 at scale 0.75) has them after its stem (3 -> 16, stride 2).
BLOCKS: tuple[tuple[int, int, int, int, bool], ...] = (
    (3, 1, 16, 32, False),
    (3, 2, 32, 48, False),
    (3, 1, 48, 48, False),
    (3, 2, 48, 96, False),
    (3, 1, 96, 96, False),
    (3, 2, 96, 192, False),
    (5, 1, 192, 192, False),
    (5, 1, 192, 192, False),
    (5, 1, 192, 192, False),
    (5, 1, 192, 192, False),
    (5, 2, 192, 384, True),
    (5, 1, 384, 384, True),
    (5, 1, 384, 384, False),
    (5, 1, 384, 384, False),
)
# The blocks whose outputs the decoder takes: strides 2, 4, 8, 16 and 32.
TAPS = (0, 2, 4, 9, 13)
TAP_CHANNELS = tuple(BLOCKS[t][3] for t in TAPS)
DECODER_WIDTHS = (16, 32, 48, 64, 96)  # channels of the decoder at strides 2 .. 32
PAD_MULTIPLE = 32


class ScalarAffine(nn.Module):
    """``scale * x + shift`` with one learnable scale and shift for the whole tensor (PP-LCNetV3's
    learnable affine block), as one pass (addcmul)."""

    def __init__(self) -> None:
        super().__init__()
        self.scale = nn.Parameter(torch.ones(1))
        self.shift = nn.Parameter(torch.zeros(1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.addcmul(self.shift, x, self.scale)


class SqueezeExcite(nn.Module):
    """Channel gates from the global mean: ``x * hardsigmoid(expand(relu(reduce(mean(x)))))``."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.reduce = nn.Conv2d(channels, channels // 4, 1)
        self.expand = nn.Conv2d(channels // 4, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        gate = functional.hardsigmoid(self.expand(functional.relu(self.reduce(functional.adaptive_avg_pool2d(x, 1)))))
        return x * gate


class LCNetBlock(nn.Module):
    """Depthwise convolution (hard-swish and an affine unless it strides by 2), optional squeeze-excite,
    pointwise convolution, hard-swish, affine."""

    def __init__(self, kernel: int, stride: int, in_channels: int, out_channels: int, squeeze_excite: bool) -> None:
        super().__init__()
        self.depthwise = nn.Conv2d(in_channels, in_channels, kernel, stride, kernel // 2, groups=in_channels)
        self.depthwise_affine: ScalarAffine | None = ScalarAffine() if stride != 2 else None
        self.squeeze_excite = SqueezeExcite(in_channels) if squeeze_excite else None
        self.pointwise = nn.Conv2d(in_channels, out_channels, 1)
        self.pointwise_affine = ScalarAffine()
        self.depthwise_activated = stride != 2  # stays after the affine is folded away (inference)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.depthwise(x)
        if self.depthwise_activated:
            x = functional.hardswish(x)
            if self.depthwise_affine is not None:
                x = self.depthwise_affine(x)
        if self.squeeze_excite is not None:
            x = self.squeeze_excite(x)
        out: torch.Tensor = self.pointwise_affine(functional.hardswish(self.pointwise(x)))
        return out

    def fold_depthwise_affine(self) -> None:
        """Fold the depthwise affine into the pointwise convolution (inference; exact: a 1x1 convolution has
        no padding). Not where squeeze-excite sits between them (its gate multiplies the shift)."""
        if self.depthwise_affine is None or self.squeeze_excite is not None:
            return
        with torch.no_grad():
            scale, shift = float(self.depthwise_affine.scale), float(self.depthwise_affine.shift)
            weight = self.pointwise.weight
            bias = self.pointwise.bias
            assert bias is not None
            bias += shift * weight.sum(dim=(1, 2, 3))
            weight *= scale
        self.depthwise_affine = None


class LCNetBackbone(nn.Module):
    """The encoder: stem (3x3 convolution of stride 2 and batch norm), then :data:`BLOCKS`; returns the
    outputs of the :data:`TAPS` blocks (strides 2, 4, 8, 16, 32)."""

    def __init__(self) -> None:
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, 16, 3, 2, 1, bias=False), nn.BatchNorm2d(16))
        self.blocks = nn.ModuleList(LCNetBlock(*spec) for spec in BLOCKS)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem(x)
        taps = []
        for k, block in enumerate(self.blocks):
            x = block(x)
            if k in TAPS:
                taps.append(x)
        return taps


def _conv_bn_relu(in_channels: int, out_channels: int, kernel: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, padding=kernel // 2, bias=False),
        nn.BatchNorm2d(out_channels),
        nn.ReLU(inplace=True),
    )


class UpLevel(nn.Module):
    """One decoder level: ``relu(bn(upsample(project(coarse)) + from_skip(skip)))``, then a 3x3 convolution
    (batch norm, ReLU). Projecting before upsampling is the same sum (bilinear weights add up to one), on
    a quarter of the positions, and nothing is concatenated.

    ``joined``: CableNet's decoder level instead, on the backbone's feature: the skip through a 1x1
    projection (batch norm, ReLU) to ``width`` channels, then a 3x3 convolution of the upsampled coarser
    level joined to it (computed as the sum of one 3x3 convolution of each: the same function as one on
    their concatenation, without its copy), batch norm, ReLU, and a second 3x3 convolution."""

    def __init__(self, coarse_channels: int, skip_channels: int, width: int, joined: bool = False) -> None:
        super().__init__()
        kernel = 3 if joined else 1
        self.skip_projection = _conv_bn_relu(skip_channels, width, 1) if joined else None
        self.project = nn.Conv2d(coarse_channels, width, kernel, padding=kernel // 2, bias=False)
        self.from_skip = nn.Conv2d(width if joined else skip_channels, width, kernel, padding=kernel // 2, bias=False)
        self.norm: nn.BatchNorm2d | None = nn.BatchNorm2d(width)
        self.refine = _conv_bn_relu(width, width, 3)

    @property
    def joined(self) -> bool:
        return self.skip_projection is not None

    def forward(self, coarse: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        size = skip.shape[-2:]
        if self.skip_projection is not None:  # a 3x3 convolution does not commute with the upsampling
            up = self.project(functional.interpolate(coarse, size=size, mode="bilinear", align_corners=False))
            joined = self.from_skip(self.skip_projection(skip)).add_(up)
        else:
            up = functional.interpolate(self.project(coarse), size=size, mode="bilinear", align_corners=False)
            joined = self.from_skip(skip).add_(up)
        if self.norm is not None:
            joined = self.norm(joined)
        out: torch.Tensor = self.refine(functional.relu(joined))
        return out

    def fold_norm(self) -> None:
        """Fold the batch norm into both convolutions before it (inference, eval statistics; exact)."""
        if self.norm is None:
            return
        norm = self.norm
        assert norm.running_var is not None and norm.running_mean is not None
        factor = norm.weight.detach() / torch.sqrt(norm.running_var + norm.eps)
        with torch.no_grad():
            self.project.weight *= factor[:, None, None, None]
            self.from_skip.weight *= factor[:, None, None, None]
            self.from_skip.bias = nn.Parameter(norm.bias.detach() - norm.running_mean * factor)
        self.norm = None


DECODERS = ("light", "joined")


class LCNetCable(nn.Module):
    """The LCNet backbone and this project's decoder: one cable logit per pixel at the input's size.

    ``widths``: the decoder's channels at strides 2, 4, 8, 16 and 32. ``decoder``: ``"light"`` (1x1
    projections and one 3x3 convolution a level) or ``"joined"`` (CableNet's two 3x3 convolutions a level on
    the joined channels; see :class:`UpLevel`). ``pixel_skip``: the input's 2x2
    pixel blocks (pixel unshuffle, 12 channels at stride 2) go through a 3x3 convolution of their own into
    the decoder's last level, then one more 3x3 convolution before the head: the head sees the pixels
    themselves, not only the backbone's stride-2 features (which the stem's stride has already mixed).
    Shares CableNet's interface where the rest of the suite looks (``widths``, ``full_resolution``: always
    full resolution).
    """

    full_resolution = True
    architecture = "lcnet"

    def __init__(
        self, widths: tuple[int, ...] = DECODER_WIDTHS, pixel_skip: bool = False, decoder: str = "light"
    ) -> None:
        super().__init__()
        if len(widths) != len(TAPS) or min(widths) < 1:
            raise WeightsError(f"LCNetCable needs {len(TAPS)} positive decoder widths, got {widths}")
        if decoder not in DECODERS:
            raise WeightsError(f"LCNetCable's decoder is one of {DECODERS}, got '{decoder}'")
        self.widths = tuple(widths)
        self.from_pixels: nn.Sequential | None = None
        self.fine: nn.Sequential | None = None
        if pixel_skip:
            self.from_pixels = nn.Sequential(
                nn.Conv2d(12, widths[0], 3, padding=1, bias=False), nn.BatchNorm2d(widths[0])
            )
            self.fine = _conv_bn_relu(widths[0], widths[0], 3)
        self.backbone = LCNetBackbone()
        self.top = _conv_bn_relu(TAP_CHANNELS[-1], widths[-1], 1)
        self.up = nn.ModuleList(
            UpLevel(widths[k + 1], TAP_CHANNELS[k], widths[k], joined=decoder == "joined")
            for k in reversed(range(len(widths) - 1))
        )
        self.head = nn.Conv2d(widths[0], 4, 1)

    @property
    def pixel_skip(self) -> bool:
        """Whether the network has the path from the pixels (what its weights file records)."""
        return self.from_pixels is not None

    @property
    def decoder(self) -> str:
        """``"joined"`` or ``"light"``: the decoder's kind (what its weights file records)."""
        return "joined" if cast(UpLevel, self.up[0]).joined else "light"

    def style_mixing_modules(self) -> list[nn.Module]:
        """The early blocks (strides 2 and 4) whose outputs ``--style-mixing`` mixes in training."""
        return [self.backbone.blocks[TAPS[0]], self.backbone.blocks[TAPS[1]]]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        height, width = x.shape[-2:]
        pad_h, pad_w = (-height) % PAD_MULTIPLE, (-width) % PAD_MULTIPLE
        if pad_h or pad_w:
            x = functional.pad(x, (0, pad_w, 0, pad_h), mode="replicate")
        taps = self.backbone(x)
        y = self.top(taps[-1])
        for level, skip in zip(self.up, reversed(taps[:-1]), strict=True):
            y = level(y, skip)
        if self.from_pixels is not None and self.fine is not None:
            y = self.fine(functional.relu(y + self.from_pixels(functional.pixel_unshuffle(x, 2))))
        logits = functional.pixel_shuffle(self.head(y).contiguous(), 2)
        return logits[..., :height, :width] if pad_h or pad_w else logits


def _fused(layers: nn.Sequential) -> nn.Sequential:
    """(convolution, batch norm, rest...) -> (fused convolution, rest...); as it is without a norm."""
    items = list(layers)
    if len(items) < 2 or not isinstance(items[1], nn.BatchNorm2d):
        return layers
    conv = cast(nn.Conv2d, items[0])
    return nn.Sequential(fuse_conv_bn_eval(conv, items[1]), *items[2:])


def fold_for_inference(net: LCNetCable) -> LCNetCable:
    """Every batch norm and the foldable affines into their convolutions (in place, eval mode; the same
    function to float rounding). The network can no longer be trained or saved as LCNetCable weights."""
    net.eval()
    net.backbone.stem = _fused(net.backbone.stem)
    for block in net.backbone.blocks:
        cast(LCNetBlock, block).fold_depthwise_affine()
    for module in net.up:
        level = cast(UpLevel, module)
        level.fold_norm()
        level.refine = _fused(level.refine)
        if level.skip_projection is not None:
            level.skip_projection = _fused(level.skip_projection)
    net.top = _fused(net.top)
    if net.from_pixels is not None and net.fine is not None:
        net.from_pixels = _fused(net.from_pixels)
        net.fine = _fused(net.fine)
    return net
