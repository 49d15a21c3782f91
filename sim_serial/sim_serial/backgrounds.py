"""Photographic backgrounds for synthetic cable scenes, from Debian's wallpaper packages.

Training on procedural backgrounds alone left the network blind to what real
cells look like behind a cable (issue 15). Debian ships photographs and
artwork as wallpaper packages under free licences; :func:`fetch_backgrounds`
downloads the pinned ``.deb`` files from deb.debian.org, checks their SHA-256,
reads the images out of them with the standard library (a ``.deb`` is an
``ar`` archive holding ``data.tar.xz``: no dpkg, no root) and stores each
image once, at most 1024 px wide, as JPEG under a cache folder (default
``~/.cache/remodel/backgrounds``), beside a ``SOURCES.json`` that records the
package, its version, the file inside it and the licence of every image.
Nothing of this goes into the repository. No rclpy here.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tarfile
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from .errors import BackgroundsError

ImageRGB = npt.NDArray[np.uint8]
MAX_WIDTH_PX = 1024
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
SOURCES_FILE = "SOURCES.json"


@dataclass(frozen=True)
class WallpaperPackage:
    """One pinned Debian package of wallpapers (Debian 12 "bookworm", main)."""

    name: str
    version: str
    url: str
    sha256: str
    licence: str  # as the package's debian/copyright states it for the images
    copyright_note: str


PACKAGES = (
    WallpaperPackage(
        name="plasma-workspace-wallpapers",
        version="4:5.27.5-2",
        url="http://deb.debian.org/debian/pool/main/p/plasma-workspace-wallpapers/"
        "plasma-workspace-wallpapers_5.27.5-2_all.deb",
        sha256="32cd18b71c8c938a18b3b351f217c02ac590e323caa3cf322fbb875ce8892f8b",
        licence="GPL-2+ (debian/copyright of the package)",
        copyright_note="KDE Plasma wallpapers, each image's author named in its metadata.json",
    ),
    WallpaperPackage(
        name="mate-backgrounds",
        version="1.26.0-1",
        url="http://deb.debian.org/debian/pool/main/m/mate-backgrounds/mate-backgrounds_1.26.0-1_all.deb",
        sha256="7bf4c2209f34b4f61ba6d24c8b58c28b361e82e4b943aae6d42c030169af9e04",
        licence="GPL-2+, two images CC-BY-SA-4.0 (debian/copyright of the package)",
        copyright_note="MATE desktop backgrounds (nature, desktop and abstract sets)",
    ),
)


def default_cache_dir() -> Path:
    """``$REMODEL_BACKGROUNDS`` if set, else ``$XDG_CACHE_HOME/remodel/backgrounds`` (``~/.cache`` by default)."""
    if os.environ.get("REMODEL_BACKGROUNDS"):
        return Path(os.environ["REMODEL_BACKGROUNDS"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "remodel" / "backgrounds"


def deb_data_members(deb: bytes) -> tarfile.TarFile:
    """The ``data.tar.*`` archive inside a ``.deb`` (an ``ar`` archive), opened for reading."""
    if not deb.startswith(b"!<arch>\n"):
        raise BackgroundsError("not a .deb file (no ar header): delete it and fetch again")
    position = 8
    while position + 60 <= len(deb):
        header = deb[position : position + 60]
        name = header[:16].decode("ascii").strip().rstrip("/")
        size = int(header[48:58].decode("ascii").strip())
        body = deb[position + 60 : position + 60 + size]
        if name.startswith("data.tar"):
            return tarfile.open(fileobj=io.BytesIO(body), mode="r:*")
        position += 60 + size + (size % 2)  # members are padded to an even length
    raise BackgroundsError("the .deb holds no data.tar member")


def _largest_per_folder(names: list[str]) -> list[str]:
    """Plasma ships each wallpaper at several sizes in one folder: keep the largest file of each folder."""
    by_folder: dict[str, tuple[int, str]] = {}
    for name in names:
        folder = name.rsplit("/", 1)[0]
        stem = name.rsplit("/", 1)[1].rsplit(".", 1)[0]
        width_height = stem.split("x")
        area = int(width_height[0]) * int(width_height[1]) if all(p.isdigit() for p in width_height) else 0
        if folder not in by_folder or area > by_folder[folder][0]:
            by_folder[folder] = (area, name)
    return sorted(name for _, name in by_folder.values())


def _download(url: str, sha256: str, timeout_s: float) -> bytes:
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            data: bytes = response.read()
    except OSError as exc:
        raise BackgroundsError(f"cannot download {url} ({exc}): check the network, or copy the file by hand") from exc
    digest = hashlib.sha256(data).hexdigest()
    if digest != sha256:
        raise BackgroundsError(f"{url}: SHA-256 {digest}, expected {sha256}; the mirror may have changed")
    return data


def extract_images(
    deb: bytes, package: WallpaperPackage, folder: Path, max_width_px: int = MAX_WIDTH_PX
) -> list[dict[str, str]]:
    """Write the package's images into ``folder`` (JPEG, at most ``max_width_px`` wide); their records."""
    archive = deb_data_members(deb)
    names = [
        m.name
        for m in archive.getmembers()
        if m.isfile() and m.name.lower().endswith(IMAGE_SUFFIXES) and "/usr/share/" in "/" + m.name.lstrip("./")
    ]
    if package.name == "plasma-workspace-wallpapers":
        names = _largest_per_folder([n for n in names if "/contents/images/" in n or "/contents/screenshot" in n])
        names = [n for n in names if "/contents/images/" in n]
    folder.mkdir(parents=True, exist_ok=True)
    records = []
    for name in names:
        member = archive.extractfile(name)
        if member is None:
            continue
        pixels = cv2.imdecode(np.frombuffer(member.read(), np.uint8), cv2.IMREAD_COLOR)
        if pixels is None or min(pixels.shape[:2]) < 200:
            continue  # icons and thumbnails
        if pixels.shape[1] > max_width_px:
            height = round(pixels.shape[0] * max_width_px / pixels.shape[1])
            pixels = cv2.resize(pixels, (max_width_px, height), interpolation=cv2.INTER_AREA)
        out_name = f"{package.name}__{name.lstrip('./').replace('/', '_').rsplit('.', 1)[0]}.jpg"
        cv2.imwrite(str(folder / out_name), pixels, [cv2.IMWRITE_JPEG_QUALITY, 92])
        records.append(
            {
                "file": out_name,
                "package": package.name,
                "version": package.version,
                "path_in_package": "/" + name.lstrip("./"),
                "licence": package.licence,
            }
        )
    return records


def fetch_backgrounds(
    cache_dir: Path | None = None,
    packages: tuple[WallpaperPackage, ...] = PACKAGES,
    timeout_s: float = 120.0,
    log: Callable[[str], None] = lambda _: None,
) -> Path:
    """Download and unpack the wallpaper packages into ``cache_dir`` once; return the folder.

    A folder whose ``SOURCES.json`` already lists every package is left as it is.
    """
    folder = cache_dir or default_cache_dir()
    sources_path = folder / SOURCES_FILE
    if sources_path.is_file():
        done = {p["name"] for p in json.loads(sources_path.read_text())["packages"]}
        if {p.name for p in packages} <= done:
            return folder
    records: list[dict[str, str]] = []
    for package in packages:
        log(f"downloading {package.url}")
        deb = _download(package.url, package.sha256, timeout_s)
        records += extract_images(deb, package, folder)
        log(f"{package.name} {package.version}: {sum(r['package'] == package.name for r in records)} images")
    manifest = {
        "packages": [
            {"name": p.name, "version": p.version, "url": p.url, "sha256": p.sha256, "licence": p.licence}
            for p in packages
        ],
        "images": records,
    }
    sources_path.write_text(json.dumps(manifest, indent=1) + "\n")
    return folder


def load_backgrounds(folder: Path, max_images: int | None = None) -> list[ImageRGB]:
    """The RGB images listed in ``folder``'s SOURCES.json, in its order."""
    sources_path = folder / SOURCES_FILE
    if not sources_path.is_file():
        raise BackgroundsError(
            f"{sources_path} is not there: run `fetch_backgrounds` "
            "(or train_segmentation --photo-backgrounds fetch) first"
        )
    images = []
    for record in json.loads(sources_path.read_text())["images"][:max_images]:
        pixels = cv2.imread(str(folder / record["file"]), cv2.IMREAD_COLOR)
        if pixels is None:
            raise BackgroundsError(f"cannot read {folder / record['file']}: delete {sources_path} and fetch again")
        images.append(np.asarray(cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB), dtype=np.uint8))
    return images


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="fetch_backgrounds", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cache-dir", default="", help=f"where to store them (default {default_cache_dir()})")
    args = parser.parse_args(argv)
    try:
        folder = fetch_backgrounds(Path(args.cache_dir) if args.cache_dir else None, log=print)
    except BackgroundsError as exc:
        print(f"[fetch_backgrounds] error: {exc}", file=sys.stderr)
        return 1
    count = len(json.loads((folder / SOURCES_FILE).read_text())["images"])
    print(f"{count} backgrounds in {folder} (licences in {folder / SOURCES_FILE})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
