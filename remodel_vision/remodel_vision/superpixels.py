"""SLIC superpixels restricted to a mask, compiled with numba.

The same algorithm as Achanta et al. (2012) and scikit-image's ``slic`` with
a mask: seeds on a grid of step S (the mean mask pixel of each cell, kept
when at least 0.75 S from the seeds before it), k-means in (u, v) and
optionally CIELAB colour, each centre searching a 2S x 2S window, then
connectivity enforced (a fragment smaller than a quarter of the mean region
joins the region it touches). Only mask pixels are visited, which is what
makes it cheap: a cable mask is a few thousand
pixels, and scikit-image's version spent about 25 ms a frame seeding and
clustering at 320x240. No rclpy here.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt
from numba import njit

from .errors import InvalidValueError, NoCableError


@njit(cache=True, nogil=True)
def _slic_kernel(  # type: ignore[no-untyped-def]
    mask, features, step, compactness, iterations
):
    height, width = mask.shape
    channels = features.shape[2]
    # Seeds: the mean mask pixel of every grid cell that holds enough of the mask.
    cells_v = (height + step - 1) // step
    cells_u = (width + step - 1) // step
    count = np.zeros((cells_v, cells_u), np.int64)
    sum_u = np.zeros((cells_v, cells_u))
    sum_v = np.zeros((cells_v, cells_u))
    for v in range(height):
        for u in range(width):
            if mask[v, u]:
                cv, cu = v // step, u // step
                count[cv, cu] += 1
                sum_u[cv, cu] += u
                sum_v[cv, cu] += v
    # Seeds at the mean mask pixel of grid cells, full cells first, each at least 0.75 S
    # from every earlier seed: a thin mask straddling a grid line gets one chain of
    # seeds, not two rows, and a mask thinner than a quarter cell still gets seeds.
    seed_u = np.full((cells_v, cells_u), np.nan)
    seed_v = np.full((cells_v, cells_u), np.nan)
    min_gap_sq = (0.75 * step) ** 2
    n_centres = 0
    for full_cells_pass in (True, False):
        for cv in range(cells_v):
            for cu in range(cells_u):
                n = count[cv, cu]
                if n == 0 or not np.isnan(seed_u[cv, cu]):
                    continue
                if full_cells_pass and n < max(step * step // 4, 1):
                    continue
                u = sum_u[cv, cu] / n
                v = sum_v[cv, cu] / n
                free = True
                for dv in range(-1, 2):
                    for du in range(-1, 2):
                        nv, nu = cv + dv, cu + du
                        if not (0 <= nv < cells_v and 0 <= nu < cells_u) or np.isnan(seed_u[nv, nu]):
                            continue
                        if (seed_u[nv, nu] - u) ** 2 + (seed_v[nv, nu] - v) ** 2 < min_gap_sq:
                            free = False
                if free:
                    seed_u[cv, cu] = u
                    seed_v[cv, cu] = v
                    n_centres += 1
    centres = np.zeros((n_centres, 2 + channels))  # u, v, features
    k = 0
    for cv in range(cells_v):
        for cu in range(cells_u):
            if not np.isnan(seed_u[cv, cu]):
                u = seed_u[cv, cu]
                v = seed_v[cv, cu]
                centres[k, 0] = u
                centres[k, 1] = v
                iu, iv = min(int(u + 0.5), width - 1), min(int(v + 0.5), height - 1)
                for c in range(channels):
                    centres[k, 2 + c] = features[iv, iu, c]
                k += 1
    labels = np.full((height, width), -1, np.int64)
    distance = np.empty((height, width))
    spatial_weight = (compactness / step) ** 2
    sums = np.zeros((n_centres, 2 + channels))
    sizes = np.zeros(n_centres, np.int64)
    for _ in range(iterations):
        distance[:, :] = np.inf
        for k in range(n_centres):
            cu, cv = centres[k, 0], centres[k, 1]
            for v in range(max(int(cv - step), 0), min(int(cv + step) + 1, height)):
                for u in range(max(int(cu - step), 0), min(int(cu + step) + 1, width)):
                    if not mask[v, u]:
                        continue
                    d = spatial_weight * ((u - cu) ** 2 + (v - cv) ** 2)
                    for c in range(channels):
                        d += (features[v, u, c] - centres[k, 2 + c]) ** 2
                    if d < distance[v, u]:
                        distance[v, u] = d
                        labels[v, u] = k
        sums[:, :] = 0.0
        sizes[:] = 0
        for v in range(height):
            for u in range(width):
                k = labels[v, u]
                if k >= 0:
                    sizes[k] += 1
                    sums[k, 0] += u
                    sums[k, 1] += v
                    for c in range(channels):
                        sums[k, 2 + c] += features[v, u, c]
        for k in range(n_centres):
            if sizes[k] > 0:
                for j in range(2 + channels):
                    centres[k, j] = sums[k, j] / sizes[k]
    # Connectivity (Achanta's step): flood-fill each fragment in raster order; a small
    # fragment, or mask pixels no window reached, join the last region they touch.
    out = np.zeros((height, width), np.int32)
    queue_v = np.empty(height * width, np.int64)
    queue_u = np.empty(height * width, np.int64)
    min_size = max(int(count.sum()) // max(n_centres, 1) // 4, 1)  # a quarter of the mean region
    next_label = 0
    for v0 in range(height):
        for u0 in range(width):
            if not mask[v0, u0] or out[v0, u0] != 0:
                continue
            next_label += 1
            own = labels[v0, u0]
            out[v0, u0] = next_label
            queue_v[0], queue_u[0] = v0, u0
            head, tail = 0, 1
            adjacent = 0
            while head < tail:
                v, u = queue_v[head], queue_u[head]
                head += 1
                for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                    nv, nu = v + dv, u + du
                    if nv < 0 or nv >= height or nu < 0 or nu >= width or not mask[nv, nu]:
                        continue
                    if out[nv, nu] == 0 and labels[nv, nu] == own:
                        out[nv, nu] = next_label
                        queue_v[tail], queue_u[tail] = nv, nu
                        tail += 1
                    elif out[nv, nu] != 0 and out[nv, nu] != next_label:
                        adjacent = out[nv, nu]
            if tail < min_size and adjacent != 0:
                for j in range(tail):
                    out[queue_v[j], queue_u[j]] = adjacent
                next_label -= 1
    return out, next_label


@njit(cache=True, nogil=True)
def _region_kernel(labels, count):  # type: ignore[no-untyped-def]
    height, width = labels.shape
    sizes = np.zeros(count + 1, np.int64)
    centroids = np.zeros((count + 1, 2))
    touching = np.zeros((count + 1, count + 1), np.bool_)
    for v in range(height):
        for u in range(width):
            a = labels[v, u]
            if a == 0:
                continue
            sizes[a] += 1
            centroids[a, 0] += u
            centroids[a, 1] += v
            # Four of the eight neighbours: each touching pair is seen once from either side.
            for dv, du in ((0, 1), (1, -1), (1, 0), (1, 1)):
                nv, nu = v + dv, u + du
                if nv < height and 0 <= nu < width:
                    b = labels[nv, nu]
                    if b != 0 and b != a:
                        touching[a, b] = True
                        touching[b, a] = True
    for k in range(1, count + 1):
        if sizes[k] > 0:
            centroids[k, 0] /= sizes[k]
            centroids[k, 1] /= sizes[k]
        else:
            centroids[k, 0] = np.nan
            centroids[k, 1] = np.nan
    return sizes, centroids, touching


def region_adjacency(
    labels: npt.NDArray[np.int32], count: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], list[set[int]]]:
    """Pixels per region, centroids (u, v) and 8-connected neighbours of labels 1..count (index 0 unused)."""
    sizes, centroids, touching = _region_kernel(np.ascontiguousarray(labels, dtype=np.int32), int(count))
    neighbours: list[set[int]] = [set() for _ in range(int(count) + 1)]
    for a, b in zip(*(index.tolist() for index in np.nonzero(touching)), strict=True):
        neighbours[a].add(b)
    return np.asarray(sizes), np.asarray(centroids), neighbours


def masked_slic(
    mask: npt.NDArray[np.bool_],
    region_size_px: float,
    image_rgb: npt.NDArray[np.uint8] | None = None,
    iterations: int = 5,
    compactness: float = 10.0,
) -> tuple[npt.NDArray[np.int32], int]:
    """Superpixels of about ``region_size_px`` across inside ``mask``: labels (0 outside, 1..N) and N.

    With ``image_rgb`` the clustering also weighs CIELAB colour (compactness
    trades it against distance, as in scikit-image); without it the regions
    are compact pieces of the mask.
    """
    if mask.ndim != 2:
        raise InvalidValueError(f"mask must be 2-D, got shape {mask.shape}")
    if region_size_px < 1 or iterations < 1:
        raise InvalidValueError("region_size_px must be at least 1 and iterations at least 1")
    if not mask.any():
        raise NoCableError("the mask is empty")
    if image_rgb is not None:
        if image_rgb.shape[:2] != mask.shape:
            raise InvalidValueError(f"image {image_rgb.shape[:2]} and mask {mask.shape} differ in size")
        features = cv2.cvtColor(image_rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab).astype(np.float64)
    else:
        features = np.zeros((*mask.shape, 0))
    labels, count = _slic_kernel(
        np.ascontiguousarray(mask, dtype=np.bool_),
        np.ascontiguousarray(features),
        max(round(region_size_px), 1),
        float(compactness),
        int(iterations),
    )
    return np.asarray(labels, dtype=np.int32), int(count)


def warm_up() -> None:
    """Compile the kernel (numba caches it on disk; `make setup` calls this once)."""
    mask = np.zeros((20, 20), bool)
    mask[8:12, 2:18] = True
    masked_slic(mask, 4.0)
    labels, count = masked_slic(mask, 4.0, np.zeros((20, 20, 3), np.uint8))
    region_adjacency(labels, count)
