"""Training-time measures for a segmenter that meets other cameras and scenes (issue 15); no effect at inference.

Two published ways to keep a network from learning the look of its training images instead of the
shape of what is in them, both applied per batch while training only:

- **Random convolution** of the input (Xu et al., "Robust and Generalizable Visual Representation
  Learning via Random Convolutions", ICLR 2021): each chosen image is filtered by a kernel of random
  weights and size, which changes its colours and local texture but keeps its shapes, and is blended
  with the original by a random share. The result is brought back to the image's own per-channel mean
  and spread, so the network's input stays in the range it was normalised to.
- **Feature style mixing** (MixStyle, Zhou et al., "Domain Generalization with MixStyle", ICLR 2021):
  at the outputs of the first encoder blocks, each image's per-channel feature mean and spread (its
  "style") are mixed with another image's of the same batch by a Beta(alpha, alpha) share. A batch holds
  synthetic scenes and real photographs, so their styles mix.

Nothing here changes the network's weights or shape: the shipped network loads and runs the same.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
from torch import nn
from torch.nn import functional

from .errors import InvalidValueError

RANDOM_KERNEL_SIZES = (1, 3, 5, 7)


def _check_share(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise InvalidValueError(f"{name} must be a share between 0 and 1, got {value}")


def random_convolution(
    images: torch.Tensor,
    share: float,
    rng: np.random.Generator,
    kernel_sizes: tuple[int, ...] = RANDOM_KERNEL_SIZES,
) -> torch.Tensor:
    """``images`` (N, C, H, W), normalised; about ``share`` of them filtered by a random kernel (size drawn
    from ``kernel_sizes``, weights normal with variance 1 / (C k^2)), blended with the original by a
    uniform share and brought back to the original's per-channel mean and standard deviation."""
    _check_share("the random convolution's share", share)
    if share == 0.0:
        return images
    out = images.clone()
    n, channels = images.shape[:2]
    for i in np.flatnonzero(rng.random(n) < share):
        size = int(rng.choice(kernel_sizes))
        weight = rng.standard_normal((channels, channels, size, size)) / np.sqrt(channels * size * size)
        image = images[i : i + 1]
        filtered = functional.conv2d(image, torch.from_numpy(weight).to(image.dtype), padding=size // 2)
        blend = float(rng.random())
        mixed = blend * image + (1.0 - blend) * filtered
        mean, std = image.mean(dim=(2, 3), keepdim=True), image.std(dim=(2, 3), keepdim=True)
        mixed_mean, mixed_std = mixed.mean(dim=(2, 3), keepdim=True), mixed.std(dim=(2, 3), keepdim=True)
        out[i : i + 1] = (mixed - mixed_mean) / (mixed_std + 1e-6) * std + mean
    return out


def mix_styles(features: torch.Tensor, rng: np.random.Generator, alpha: float = 0.1) -> torch.Tensor:
    """MixStyle of a batch of features (N, C, H, W): each sample's per-channel mean and standard deviation
    replaced by a Beta(alpha, alpha) mix of its own and those of another sample (a random permutation).
    Gradients do not flow through the styles (as in the paper)."""
    n = features.shape[0]
    if n < 2:
        return features
    mean = features.mean(dim=(2, 3), keepdim=True).detach()
    std = (features.var(dim=(2, 3), keepdim=True) + 1e-6).sqrt().detach()
    normalised = (features - mean) / std
    share = torch.from_numpy(rng.beta(alpha, alpha, (n, 1, 1, 1))).to(features.dtype)
    order = torch.from_numpy(rng.permutation(n))
    mixed_mean = share * mean + (1 - share) * mean[order]
    mixed_std = share * std + (1 - share) * std[order]
    return normalised * mixed_std + mixed_mean


class FeatureStyleMixing:
    """Applies :func:`mix_styles` to the outputs of ``modules`` while they are training, each batch with
    probability ``share`` (one draw a batch for all of them); nothing in eval mode. ``remove()`` detaches."""

    def __init__(
        self, modules: Iterable[nn.Module], share: float, rng: np.random.Generator, alpha: float = 0.1
    ) -> None:
        _check_share("the style mixing's share", share)
        if not alpha > 0.0:
            raise InvalidValueError(f"the style mixing's alpha must be > 0, got {alpha}")
        self.share, self.alpha, self.rng = share, alpha, rng
        self.active = False
        self.batches_mixed = 0
        self._handles = [module.register_forward_hook(self._hook) for module in modules]

    def new_batch(self) -> None:
        """Draw whether this batch is mixed (call once before each training forward pass)."""
        self.active = self.share > 0.0 and float(self.rng.random()) < self.share
        self.batches_mixed += int(self.active)

    def _hook(self, module: nn.Module, _inputs: object, output: torch.Tensor) -> torch.Tensor | None:
        if not (module.training and self.active):
            return None
        return mix_styles(output, self.rng, self.alpha)

    def remove(self) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []
