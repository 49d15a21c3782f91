"""sensor_msgs/Image <-> numpy: every encoding, padded rows, big-endian data, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_vision.cable_model import PinholeCamera
from remodel_vision.errors import ImageFormatError
from remodel_vision.image_conversion import ENCODINGS, array_to_image, camera_info, image_to_array, to_rgb8
from sensor_msgs.msg import Image

RNG = np.random.default_rng(0)


@pytest.mark.parametrize("encoding", sorted(ENCODINGS))
def test_round_trip_every_encoding(encoding):
    enc = ENCODINGS[encoding]
    shape = (7, 5) if enc.channels == 1 else (7, 5, enc.channels)
    if enc.dtype == "f4":
        array = RNG.normal(size=shape).astype(np.float32)
    else:
        array = RNG.integers(0, np.iinfo(enc.dtype).max, size=shape, dtype=enc.dtype)
    msg = array_to_image(array, encoding, frame_id="camera")
    assert (msg.height, msg.width, msg.encoding, msg.header.frame_id) == (7, 5, encoding, "camera")
    assert np.array_equal(image_to_array(msg), array)


def test_padded_rows_and_big_endian():
    values = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    padded = np.zeros((3, 12), dtype=np.uint8)  # 8 bytes of pixels + 4 of padding per row
    padded[:, :8] = values.astype(">u2").view(np.uint8).reshape(3, 8)
    msg = Image(height=3, width=4, encoding="mono16", is_bigendian=1, step=12, data=padded.tobytes())
    assert np.array_equal(image_to_array(msg), values)


def test_bgr_becomes_rgb_and_mono_becomes_grey():
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[..., 0] = 255  # blue
    assert to_rgb8(array_to_image(bgr, "bgr8"))[0, 0].tolist() == [0, 0, 255]
    mono = np.full((2, 2), 9, np.uint8)
    assert to_rgb8(array_to_image(mono, "mono8")).shape == (2, 2, 3)
    deep = np.array([[0, 65535], [256, 32768]], np.uint16)  # 16-bit: scaled to 8 bits, not refused
    assert to_rgb8(array_to_image(deep, "mono16"))[:, :, 0].tolist() == [[0, 255], [1, 128]]


@pytest.mark.parametrize(
    "msg, match",
    [
        (Image(height=2, width=2, encoding="yuv422", step=4, data=bytes(8)), "unsupported"),
        (Image(height=0, width=2, encoding="mono8", step=2, data=b""), "empty"),
        (Image(height=2, width=4, encoding="rgb8", step=6, data=bytes(12)), "shorter than a row"),
        (Image(height=2, width=2, encoding="rgb8", step=6, data=bytes(11)), "data bytes"),
    ],
)
def test_corrupt_images_are_clear_errors(msg, match):
    with pytest.raises(ImageFormatError, match=match):
        image_to_array(msg)


def test_array_that_does_not_fit_is_refused():
    with pytest.raises(ImageFormatError, match="shape"):
        array_to_image(np.zeros((2, 2)), "rgb8")
    with pytest.raises(ImageFormatError, match="dtype"):
        array_to_image(np.zeros((2, 2, 3)), "rgb8")


def test_camera_info_carries_the_intrinsics_both_ways():
    camera = PinholeCamera(fx=610.0, fy=605.0, cx=321.5, cy=239.0, width=640, height=480)
    info = camera_info(camera, "camera_optical")
    assert info.header.frame_id == "camera_optical" and (info.width, info.height) == (640, 480)
    back = PinholeCamera(info.k[0], info.k[4], info.k[2], info.k[5], info.width, info.height)
    assert back == camera
    assert list(info.p[:3]) == [610.0, 0.0, 321.5] and list(info.d) == [0.0] * 5
