"""The segmentation network on ONNX Runtime's CPU engine: one session per input shape.

Exporting the folded network (float32) takes about a second on a 2-core machine and happens once for
each input shape; the session then runs a 640x480 frame's whole chain 2 to 3 ms quicker than PyTorch
as loaded (a 2-core AMD EPYC VM, calls interleaved: 24.6 against 27.7 ms float32, 25.5 against 29.9
ms PyTorch in bfloat16; docs/BENCHMARKS.md), with no compiler and the same logits to 2e-5. Shapes are
fixed in each export because the networks pad their input to a multiple of 16 only where it needs it,
a branch the exporter's trace keeps as taken.
No rclpy here.
"""

from __future__ import annotations

import copy
import importlib.util
import io
import time
import warnings

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from .errors import VisionError


def onnxruntime_installed() -> bool:
    """Whether the ``onnxruntime`` package can be imported here."""
    return importlib.util.find_spec("onnxruntime") is not None


class OnnxNetwork:
    """``net`` (an inference-ready torch module) run by ONNX Runtime with ``threads`` threads, one session
    per input shape, made on the first batch of that shape or by :meth:`prepare`."""

    def __init__(self, net: nn.Module, threads: int) -> None:
        if not onnxruntime_installed():
            raise VisionError("runtime 'onnxruntime' needs the onnxruntime package: pip install onnxruntime")
        # A float32 copy in the default layout: the torch network itself stays as it is.
        self._net = copy.deepcopy(net).float().to(memory_format=torch.contiguous_format)  # type: ignore[call-overload]
        self._threads = threads
        self._sessions: dict[tuple[int, ...], object] = {}

    def prepared(self, shape: tuple[int, ...]) -> bool:
        """Whether batches of this shape (N, 3, H, W) have their session."""
        return tuple(shape) in self._sessions

    def prepare(self, shape: tuple[int, ...]) -> float:
        """Export the network for batches of ``shape`` and open its session; the seconds it took (0 if it
        was there). VisionError, saying what to do, where the export or the session fails."""
        shape = tuple(shape)
        if shape in self._sessions:
            return 0.0
        import onnxruntime

        start = time.perf_counter()
        buffer = io.BytesIO()
        example = torch.zeros(shape, dtype=torch.float32)
        try:
            with torch.inference_mode(False), torch.no_grad(), warnings.catch_warnings():
                # The trace's warnings are about the padding branch, fixed per shape on purpose; the
                # exporter's deprecation notice is about the exporter, not about this network.
                warnings.simplefilter("ignore")
                torch.onnx.export(
                    self._net,
                    (example,),
                    buffer,  # type: ignore[arg-type]  # a file-like object is accepted (and documented)
                    input_names=["image"],
                    output_names=["logits"],
                    opset_version=17,
                    dynamo=False,
                )
            options = onnxruntime.SessionOptions()
            options.intra_op_num_threads = self._threads
            options.inter_op_num_threads = 1
            # Idle threads sleep instead of spinning: a spinning pool takes the cores that the graph walk,
            # the executor and any other network in the process need (interleaved with PyTorch, it made
            # PyTorch's calls 2.5 times slower).
            options.add_session_config_entry("session.intra_op.allow_spinning", "0")
            options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
            session = onnxruntime.InferenceSession(buffer.getvalue(), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # exporter and runtime failures share no base; say which and how to go on
            raise VisionError(
                f"running the segmentation network on ONNX Runtime for input {shape} failed "
                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); set runtime to torch"
            ) from exc
        self._sessions[shape] = session
        return time.perf_counter() - start

    def __call__(self, batch: torch.Tensor) -> torch.Tensor:
        """Logits for ``batch`` (N, 3, H, W, float), as the torch network returns them (float32)."""
        shape = tuple(batch.shape)
        self.prepare(shape)
        session = self._sessions[shape]
        array: npt.NDArray[np.float32] = np.ascontiguousarray(batch.float().numpy())
        (logits,) = session.run(None, {"image": array})  # type: ignore[attr-defined]
        return torch.from_numpy(logits)
