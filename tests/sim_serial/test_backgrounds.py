"""Photographic backgrounds: a .deb read without dpkg, checked by SHA-256, stored once with its licences.

The package here is a real .deb built by the test (ar archive, data.tar.xz) and fetched through a
file:// URL, so the download, checksum, extraction and cache are the code that runs on deb.debian.org.
"""

from __future__ import annotations

import hashlib
import io
import json
import tarfile

import cv2
import numpy as np
import pytest
from sim_serial.backgrounds import (
    SOURCES_FILE,
    WallpaperPackage,
    deb_data_members,
    fetch_backgrounds,
    load_backgrounds,
)
from sim_serial.errors import BackgroundsError


def _ar_member(name: str, body: bytes) -> bytes:
    header = f"{name + '/':<16}{0:<12}{0:<6}{0:<6}{'100644':<8}{len(body):<10}`\n".encode("ascii")
    return header + body + (b"\n" if len(body) % 2 else b"")


def _deb(images: dict[str, np.ndarray]) -> bytes:
    """A minimal .deb holding ``images`` (path inside the package -> BGR pixels) under usr/share/."""
    data = io.BytesIO()
    with tarfile.open(fileobj=data, mode="w:xz") as tar:
        for path, pixels in images.items():
            encoded = cv2.imencode(".png" if path.endswith(".png") else ".jpg", pixels)[1].tobytes()
            info = tarfile.TarInfo("./" + path)
            info.size = len(encoded)
            tar.addfile(info, io.BytesIO(encoded))
    control = io.BytesIO()
    with tarfile.open(fileobj=control, mode="w:xz"):
        pass
    return (
        b"!<arch>\n"
        + _ar_member("debian-binary", b"2.0\n")
        + _ar_member("control.tar.xz", control.getvalue())
        + _ar_member("data.tar.xz", data.getvalue())
    )


def _package(tmp_path, images: dict[str, np.ndarray], sha256: str | None = None) -> WallpaperPackage:
    deb = _deb(images)
    path = tmp_path / "walls_1.0_all.deb"
    path.write_bytes(deb)
    digest = sha256 or hashlib.sha256(deb).hexdigest()
    return WallpaperPackage("walls", "1.0", path.as_uri(), digest, "GPL-2+ (test)", "made by the test")


def test_fetch_reads_the_images_out_of_the_deb_once_and_records_their_licence(tmp_path):
    wide = np.zeros((600, 2000, 3), np.uint8)
    wide[:, :1000] = (255, 0, 0)  # blue half in BGR
    images = {
        "usr/share/backgrounds/walls/wide.png": wide,
        "usr/share/backgrounds/walls/photo.jpg": np.full((300, 400, 3), 90, np.uint8),
        "usr/share/icons/tiny.png": np.zeros((32, 32, 3), np.uint8),  # an icon, not a background
    }
    package = _package(tmp_path, images)
    cache = tmp_path / "cache"
    folder = fetch_backgrounds(cache, packages=(package,))
    manifest = json.loads((folder / SOURCES_FILE).read_text())
    assert [p["name"] for p in manifest["packages"]] == ["walls"]
    assert {r["path_in_package"] for r in manifest["images"]} == {
        "/usr/share/backgrounds/walls/wide.png",
        "/usr/share/backgrounds/walls/photo.jpg",
    }
    assert all(r["licence"] == "GPL-2+ (test)" for r in manifest["images"])
    loaded = load_backgrounds(folder)
    assert len(loaded) == 2 and all(img.dtype == np.uint8 and img.ndim == 3 for img in loaded)
    shrunk = next(img for img in loaded if img.shape[1] > 500)
    assert shrunk.shape[:2] == (307, 1024)  # at most 1024 px wide, aspect kept
    assert shrunk[150, 100, 2] > 200 and shrunk[150, 100, 0] < 30  # blue stays blue: loaded as RGB
    # A second call finds the cache complete and does not download again (the file is gone).
    (tmp_path / "walls_1.0_all.deb").unlink()
    assert fetch_backgrounds(cache, packages=(package,)) == folder


def test_a_wrong_checksum_or_a_file_that_is_not_a_deb_is_refused_with_what_to_do(tmp_path):
    bad = _package(tmp_path, {"usr/share/backgrounds/a.jpg": np.zeros((300, 300, 3), np.uint8)}, sha256="0" * 64)
    with pytest.raises(BackgroundsError, match="SHA-256"):
        fetch_backgrounds(tmp_path / "cache", packages=(bad,))
    assert not (tmp_path / "cache" / SOURCES_FILE).exists()
    with pytest.raises(BackgroundsError, match=r"not a \.deb"):
        deb_data_members(b"PK\x03\x04 a zip file")
    with pytest.raises(BackgroundsError, match="fetch_backgrounds"):
        load_backgrounds(tmp_path / "nowhere")
    missing = WallpaperPackage("gone", "1", (tmp_path / "gone.deb").as_uri(), "0" * 64, "", "")
    with pytest.raises(BackgroundsError, match="cannot download"):
        fetch_backgrounds(tmp_path / "cache2", packages=(missing,))
