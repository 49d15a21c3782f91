"""sensor_msgs/Image <-> numpy, written once (cv_bridge is not on the pip route).

Supported encodings: rgb8, bgr8, rgba8, bgra8, mono8, mono16, 8UC1, 8UC3,
16UC1, 32FC1. Rows may be padded (``step`` larger than width * pixel size)
and multi-byte data may be big-endian; both are honoured. No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sensor_msgs.msg import CameraInfo, Image

from .cable_model import PinholeCamera
from .errors import ImageFormatError


@dataclass(frozen=True)
class _Encoding:
    dtype: str  # numpy dtype, native byte order
    channels: int


ENCODINGS: dict[str, _Encoding] = {
    "rgb8": _Encoding("u1", 3),
    "bgr8": _Encoding("u1", 3),
    "rgba8": _Encoding("u1", 4),
    "bgra8": _Encoding("u1", 4),
    "mono8": _Encoding("u1", 1),
    "8UC1": _Encoding("u1", 1),
    "8UC3": _Encoding("u1", 3),
    "mono16": _Encoding("u2", 1),
    "16UC1": _Encoding("u2", 1),
    "32FC1": _Encoding("f4", 1),
}


def image_to_array(msg: Image) -> npt.NDArray[np.generic]:
    """The image as an (H, W) or (H, W, C) array in the message's own channel order (a copy).

    Raises ImageFormatError for an unknown encoding or a buffer that does not
    match height, width and step.
    """
    enc = ENCODINGS.get(msg.encoding)
    if enc is None:
        raise ImageFormatError(f"unsupported encoding '{msg.encoding}' (supported: {', '.join(ENCODINGS)})")
    if msg.height == 0 or msg.width == 0:
        raise ImageFormatError(f"empty image ({msg.width}x{msg.height})")
    dtype = np.dtype(enc.dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = msg.width * enc.channels * dtype.itemsize
    if msg.step < row_bytes:
        raise ImageFormatError(f"step {msg.step} is shorter than a row of {row_bytes} bytes")
    data = msg.data if isinstance(msg.data, (bytes, bytearray)) else bytes(msg.data)
    if len(data) != msg.step * msg.height:  # sensor_msgs/Image: data holds exactly step * height bytes
        raise ImageFormatError(f"{len(data)} data bytes for {msg.height} rows of step {msg.step}")
    rows = np.frombuffer(data, dtype=np.uint8).reshape(msg.height, msg.step)
    pixels = rows[:, :row_bytes].copy().view(dtype)
    shape = (msg.height, msg.width) if enc.channels == 1 else (msg.height, msg.width, enc.channels)
    return pixels.reshape(shape).astype(dtype.newbyteorder("="))


def array_to_image(array: npt.ArrayLike, encoding: str, frame_id: str = "") -> Image:
    """An Image message (no header stamp) from an array whose shape and dtype fit ``encoding``."""
    enc = ENCODINGS.get(encoding)
    if enc is None:
        raise ImageFormatError(f"unsupported encoding '{encoding}' (supported: {', '.join(ENCODINGS)})")
    pixels = np.ascontiguousarray(array)
    expected_ndim = 2 if enc.channels == 1 else 3
    if pixels.ndim != expected_ndim or (enc.channels > 1 and pixels.shape[2] != enc.channels):
        raise ImageFormatError(f"array of shape {pixels.shape} does not fit '{encoding}'")
    if pixels.dtype != np.dtype(enc.dtype):
        raise ImageFormatError(f"array of dtype {pixels.dtype} does not fit '{encoding}' ({np.dtype(enc.dtype)})")
    msg = Image()
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(pixels.shape[0]), int(pixels.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(msg.width * enc.channels * pixels.dtype.itemsize)
    msg.data = pixels.astype(pixels.dtype.newbyteorder("<")).tobytes()
    return msg


def to_rgb8(msg: Image) -> npt.NDArray[np.uint8]:
    """Any supported colour or mono image, 8- or 16-bit (scaled to 8), as an (H, W, 3) RGB array."""
    pixels = image_to_array(msg)
    if pixels.dtype == np.uint16:
        pixels = (np.asarray(pixels, dtype=np.uint16) >> 8).astype(np.uint8)
    if pixels.dtype != np.uint8:
        raise ImageFormatError(f"'{msg.encoding}' is neither an 8- nor a 16-bit image")
    if pixels.ndim == 2:
        return np.repeat(pixels[:, :, None], 3, axis=2)
    if msg.encoding in ("bgr8", "bgra8"):
        return np.ascontiguousarray(pixels[:, :, 2::-1])
    return np.ascontiguousarray(pixels[:, :, :3])


def camera_info(camera: PinholeCamera, frame_id: str) -> CameraInfo:
    """CameraInfo of a distortion-free pinhole camera (plumb_bob with zero coefficients)."""
    info = CameraInfo(
        width=camera.width,
        height=camera.height,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
    info.header.frame_id = frame_id
    return info
