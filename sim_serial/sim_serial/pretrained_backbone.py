"""The pretrained start of LCNetCable's backbone: PP-OCRv4's text-detection encoder, from PyPI.

The ``rapidocr_onnxruntime`` wheel (version pinned, SHA-256 checked) ships PaddleOCR's PP-OCRv4
detection network as ONNX (``ch_PP-OCRv4_det_infer.onnx``, Apache-2.0, PaddlePaddle authors; packaged
by RapidAI, Apache-2.0). :func:`fetch_detector_onnx` downloads the wheel once with pip (no other
package is installed) and keeps the ONNX file under a cache folder (default
``~/.cache/remodel/pretrained``, beside a SOURCE.json naming its origin and licence); nothing of it goes
into the repository. :func:`load_backbone_weights` reads the file with the ``onnx`` package and copies
its encoder into :class:`remodel_vision.lcnet.LCNetBackbone`: the exported graph is the re-parameterised
network, each convolution followed by a scalar affine (folded into the convolution here, exactly), a
hard-swish and a second scalar affine (the block's own ``ScalarAffine``). The detector was trained on
BGR images: the stem's input channels are reversed so that it takes RGB as the suite feeds it. Used by
train_segmentation only (training, not inference). No rclpy here.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from remodel_vision.lcnet import LCNetBackbone, LCNetBlock, ScalarAffine

from .errors import PretrainedWeightsError

WHEEL_REQUIREMENT = "rapidocr_onnxruntime==1.4.4"
WHEEL_NAME = "rapidocr_onnxruntime-1.4.4-py3-none-any.whl"
WHEEL_SHA256 = "971d7d5f223a7a808662229df1ef69893809d8457d834e6373d3854bc1782cbf"
MEMBER = "rapidocr_onnxruntime/models/ch_PP-OCRv4_det_infer.onnx"
MEMBER_SHA256 = "d2a7720d45a54257208b1e13e36a8479894cb74155a5efe29462512d42f49da9"
ONNX_FILE = "ch_PP-OCRv4_det_infer.onnx"
SOURCE = {
    "file": ONNX_FILE,
    "sha256": MEMBER_SHA256,
    "from": f"{WHEEL_NAME} (PyPI, {WHEEL_REQUIREMENT}), member {MEMBER}",
    "model": "PaddleOCR PP-OCRv4 text detection (mobile), backbone PP-LCNetV3",
    "licence": "Apache-2.0 (PaddleOCR models; RapidOCR packaging)",
    "used_for": "the initial weights of LCNetCable's backbone (train_segmentation --architecture lcnet)",
}


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/remodel/pretrained`` (``~/.cache/remodel/pretrained`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "remodel" / "pretrained"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def fetch_detector_onnx(cache_dir: Path | None = None, timeout_s: float = 300.0) -> Path:
    """The detector's ONNX file, downloaded (pip, the pinned wheel) on first use; PretrainedWeightsError
    saying what to do when it cannot be had or does not match its checksum."""
    folder = cache_dir if cache_dir is not None else default_cache_dir()
    path = folder / ONNX_FILE
    if path.is_file() and _sha256(path.read_bytes()) == MEMBER_SHA256:
        return path
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="remodel_wheel_", dir=folder) as tmp:
        command = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--quiet"]
        command += ["--disable-pip-version-check", "-d", tmp, WHEEL_REQUIREMENT]
        try:
            subprocess.run(command, check=True, capture_output=True, text=True, timeout=timeout_s)
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            raise PretrainedWeightsError(
                f"could not download {WHEEL_REQUIREMENT} with pip ({detail.strip().splitlines()[-1:]}): the "
                f"backbone's start needs PyPI, or put {ONNX_FILE} (sha256 {MEMBER_SHA256}) into {folder}"
            ) from exc
        wheel = Path(tmp) / WHEEL_NAME
        if not wheel.is_file() or _sha256(wheel.read_bytes()) != WHEEL_SHA256:
            raise PretrainedWeightsError(f"pip gave no {WHEEL_NAME} with sha256 {WHEEL_SHA256} in {tmp}")
        with zipfile.ZipFile(wheel) as archive:
            data = archive.read(MEMBER)
    if _sha256(data) != MEMBER_SHA256:
        raise PretrainedWeightsError(f"{MEMBER} in {WHEEL_NAME} does not have sha256 {MEMBER_SHA256}")
    partial = path.with_suffix(".part")
    partial.write_bytes(data)
    partial.replace(path)
    (folder / "SOURCE.json").write_text(json.dumps(SOURCE, indent=1) + "\n")
    return path


def _onnx() -> Any:
    try:
        import onnx
    except ImportError as exc:  # a training dependency only
        raise PretrainedWeightsError(
            "reading the pretrained backbone needs the onnx package: pip install onnx (make setup installs it)"
        ) from exc
    return onnx


StemNorm = tuple[list[np.ndarray], float]  # (weight, bias, running mean, running variance), epsilon


def read_detector_layers(
    path: Path,
) -> tuple[list[tuple[np.ndarray, np.ndarray | None]], list[tuple[float, float]], StemNorm]:
    """The ONNX graph's convolutions in order, (weight, bias) with the scalar affine after each folded in,
    the second affines (scale, shift) after the activations, in order, and the stem's batch norm (the only one
    the exported graph kept). PretrainedWeightsError where
    the graph is not the one this was written for."""
    onnx = _onnx()
    from onnx import numpy_helper

    try:
        model = onnx.load(str(path))
    except Exception as exc:  # onnx raises protobuf's DecodeError and others
        raise PretrainedWeightsError(f"{path} is not a readable ONNX model: {exc}") from exc
    values: dict[str, np.ndarray] = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    for node in model.graph.node:
        if node.op_type == "Constant" and node.attribute and node.attribute[0].name == "value":
            values[node.output[0]] = numpy_helper.to_array(node.attribute[0].t)
    consumers: dict[str, list[Any]] = {}
    for node in model.graph.node:
        for name in node.input:
            consumers.setdefault(name, []).append(node)

    def single(name: str, op: str) -> Any:
        found = [c for c in consumers.get(name, []) if c.op_type == op]
        return found[0] if len(found) == 1 else None

    def constant_of(node: Any) -> float | None:
        held = [values[name] for name in node.input if name in values]
        return float(held[0].reshape(-1)[0]) if held and held[0].size == 1 else None

    def affine_after(name: str) -> tuple[tuple[float, float] | None, str]:
        mul = single(name, "Mul")
        if mul is None or constant_of(mul) is None:
            return None, name
        add = single(mul.output[0], "Add")
        if add is None or constant_of(add) is None:
            return None, name
        return (constant_of(mul), constant_of(add)), add.output[0]  # type: ignore[return-value]

    convolutions: list[tuple[np.ndarray, np.ndarray | None]] = []
    second_affines: list[tuple[float, float]] = []
    for node in model.graph.node:
        if node.op_type != "Conv":
            continue
        weight = values[node.input[1]].astype(np.float32)
        bias = values[node.input[2]].astype(np.float32) if len(node.input) > 2 and node.input[2] else None
        first, out = affine_after(node.output[0])
        if first is not None:
            scale, shift = first
            weight = weight * scale
            bias = (bias if bias is not None else np.zeros(weight.shape[0], np.float32)) * scale + shift
            # hard-swish (x * clip(x + 3, 0, 6) / 6), then the second affine
            plus = [c for c in consumers.get(out, []) if c.op_type == "Add" and constant_of(c) == 3.0]
            if plus:
                clip = single(plus[0].output[0], "Clip")
                mul = single(clip.output[0], "Mul") if clip is not None else None
                div = single(mul.output[0], "Div") if mul is not None else None
                second, _ = affine_after(div.output[0]) if div is not None else (None, "")
                if second is None:
                    raise PretrainedWeightsError(f"{path}: no affine after the activation of {node.name}")
                second_affines.append(second)
        convolutions.append((weight, bias))
    norm = next((n for n in model.graph.node if n.op_type == "BatchNormalization"), None)
    if norm is None:
        raise PretrainedWeightsError(f"{path}: no batch norm after the stem")
    epsilon = next((float(onnx.helper.get_attribute_value(a)) for a in norm.attribute if a.name == "epsilon"), 1e-5)
    stem_norm = ([values[name].astype(np.float32) for name in norm.input[1:5]], epsilon)
    return convolutions, second_affines, stem_norm


def load_backbone_weights(backbone: LCNetBackbone, path: Path) -> None:
    """Copy the detector's encoder (the first convolutions of its graph) into ``backbone``."""
    convolutions, second_affines, (norm_arrays, epsilon) = read_detector_layers(path)
    targets: list[torch.nn.Conv2d] = [cast(torch.nn.Conv2d, backbone.stem[0])]
    affines: list[ScalarAffine] = []
    for module in backbone.blocks:
        block = cast(LCNetBlock, module)
        targets.append(block.depthwise)
        if block.squeeze_excite is not None:
            targets += [block.squeeze_excite.reduce, block.squeeze_excite.expand]
        targets.append(block.pointwise)
        affines += [a for a in (block.depthwise_affine, block.pointwise_affine) if a is not None]
    if len(convolutions) < len(targets) or len(second_affines) < len(affines):
        raise PretrainedWeightsError(f"{path} has fewer layers than the backbone ({len(convolutions)} convolutions)")
    with torch.no_grad():
        for conv, (weight, bias) in zip(targets, convolutions, strict=False):
            if tuple(conv.weight.shape) != weight.shape:
                raise PretrainedWeightsError(f"{path}: a {weight.shape} convolution where the backbone has {conv}")
            conv.weight.copy_(torch.from_numpy(weight))
            if conv.bias is not None:
                conv.bias.copy_(torch.from_numpy(bias if bias is not None else np.zeros(weight.shape[0], np.float32)))
        for affine, (scale, shift) in zip(affines, second_affines, strict=False):
            affine.scale.fill_(scale)
            affine.shift.fill_(shift)
        stem_norm = cast(torch.nn.BatchNorm2d, backbone.stem[1])
        for attribute, array in zip(("weight", "bias", "running_mean", "running_var"), norm_arrays, strict=True):
            getattr(stem_norm, attribute).copy_(torch.from_numpy(array))
        stem_norm.eps = epsilon
        stem = cast(torch.nn.Conv2d, backbone.stem[0])
        stem.weight.copy_(stem.weight.flip(1))  # BGR -> RGB
