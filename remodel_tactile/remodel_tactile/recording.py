"""Calibration recordings: tactile frames with the poses a rig pressed them at, as a CSV file.

A lab calibrates a finger by pressing a wire at known poses and recording a frame at each. The file
has one row per frame and the header

    offset_mm,angle_rad,diameter_mm,force_n,v01,v02,...,v25

(``v01`` .. ``v25``: offset-removed cell voltages, volts, in the cell order of the deliverable's
Figure 14: row 1 on top, column 1 on the left). ``tactile_calibrate --write-recording`` writes one from
the simulated rig; ``tactile_calibrate --recording`` calibrates from any such file, a real rig's
included; ``tactile_estimate --recording`` estimates every row of one (pose columns, when present,
are not used there).

A file that cannot be used is refused with what is wrong and where (column, line), never half-read.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .errors import RecordingError
from .layout import DEFAULT_LAYOUT, PadLayout

POSE_COLUMNS = ("offset_mm", "angle_rad", "diameter_mm", "force_n")
MIN_CALIBRATION_FRAMES = 20
# The poses of a calibration must cover the pad: offsets over at least this range, angles over this.
MIN_OFFSET_SPAN_MM = 6.0
MIN_ANGLE_SPAN_RAD = 0.3


def voltage_columns(layout: PadLayout = DEFAULT_LAYOUT) -> tuple[str, ...]:
    """``v01`` .. ``v25`` for a 5x5 pad."""
    return tuple(f"v{k + 1:02d}" for k in range(layout.cell_count))


@dataclass(frozen=True)
class Recording:
    """Frames (N x cells, volts, offset removed) and, where the file has them, their poses (N x 4)."""

    frames_v: npt.NDArray[np.float64]
    poses: npt.NDArray[np.float64] | None  # columns as POSE_COLUMNS
    path: str = ""

    def __len__(self) -> int:
        return int(self.frames_v.shape[0])


def read_recording(
    path: str | os.PathLike[str], layout: PadLayout = DEFAULT_LAYOUT, need_poses: bool = True
) -> Recording:
    """Read a recording; raises RecordingError naming the file, and the column or line at fault."""
    name = str(path)
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise RecordingError(f"{name}: cannot read it ({exc.strerror or exc})") from exc
    if not rows:
        raise RecordingError(f"{name}: the file is empty; the first line must be the header")
    header = [column.strip() for column in rows[0]]
    wanted = list(voltage_columns(layout)) + (list(POSE_COLUMNS) if need_poses else [])
    missing = [column for column in wanted if column not in header]
    if missing:
        raise RecordingError(f"{name}, line 1: the header lacks the column(s) {', '.join(missing)}")
    duplicated = sorted({column for column in header if header.count(column) > 1})
    if duplicated:
        raise RecordingError(f"{name}, line 1: the column(s) {', '.join(duplicated)} appear more than once")
    index = {column: header.index(column) for column in header}
    has_poses = all(column in index for column in POSE_COLUMNS)
    values: list[list[float]] = []
    for line_number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue  # a blank line (a trailing newline, say)
        if len(row) != len(header):
            raise RecordingError(f"{name}, line {line_number}: {len(row)} values, the header has {len(header)}")
        parsed = []
        for column in list(voltage_columns(layout)) + (list(POSE_COLUMNS) if has_poses else []):
            text = row[index[column]].strip()
            try:
                value = float(text)
            except ValueError:
                raise RecordingError(f"{name}, line {line_number}, column {column}: '{text}' is not a number") from None
            if not math.isfinite(value):
                raise RecordingError(f"{name}, line {line_number}, column {column}: {text} is not a finite number")
            parsed.append(value)
        values.append(parsed)
    if not values:
        raise RecordingError(f"{name}: no frames after the header")
    table = np.asarray(values, dtype=np.float64)
    cells = layout.cell_count
    return Recording(table[:, :cells], table[:, cells:] if has_poses else None, name)


def check_for_calibration(recording: Recording) -> None:
    """Refuse a recording that cannot calibrate a finger: too few frames, or poses that do not span the pad."""
    name = recording.path or "the recording"
    if recording.poses is None:
        raise RecordingError(f"{name}: a calibration needs the pose columns {', '.join(POSE_COLUMNS)}")
    if len(recording) < MIN_CALIBRATION_FRAMES:
        raise RecordingError(f"{name}: {len(recording)} frames; a calibration needs at least {MIN_CALIBRATION_FRAMES}")
    offsets, angles = recording.poses[:, 0], recording.poses[:, 1]
    diameters, forces = recording.poses[:, 2], recording.poses[:, 3]
    if np.ptp(offsets) < MIN_OFFSET_SPAN_MM:
        raise RecordingError(
            f"{name}: the offsets span {np.ptp(offsets):.2f} mm ({offsets.min():.2f} to {offsets.max():.2f}); "
            f"press the wire across at least {MIN_OFFSET_SPAN_MM:g} mm of the pad"
        )
    if np.ptp(angles) < MIN_ANGLE_SPAN_RAD:
        raise RecordingError(
            f"{name}: the angles span {np.ptp(angles):.3f} rad; turn the wire over at least {MIN_ANGLE_SPAN_RAD:g} rad"
        )
    for column, values in (("diameter_mm", diameters), ("force_n", forces)):
        bad = np.flatnonzero(values <= 0.0)
        if bad.size:
            raise RecordingError(f"{name}, line {int(bad[0]) + 2}, column {column}: {values[bad[0]]:g} is not positive")


def write_rows(
    path: str | os.PathLike[str], header: Sequence[str], rows: Iterable[Sequence[float | int | bool]]
) -> None:
    """Write a CSV whole or not at all: into a temporary file beside ``path``, then renamed over it."""
    target = Path(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or Path("."))
    try:
        with os.fdopen(handle, "w", newline="") as out:
            writer = csv.writer(out)
            writer.writerow(header)
            for row in rows:
                writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in row])
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_recording(
    path: str | os.PathLike[str],
    frames_v: npt.ArrayLike,
    poses: npt.ArrayLike,
    layout: PadLayout = DEFAULT_LAYOUT,
) -> None:
    """Write frames (N x cells, volts) with their poses (N x 4: offset_mm, angle_rad, diameter_mm, force_n)."""
    frames = np.asarray(frames_v, dtype=np.float64)
    pose_table = np.asarray(poses, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != layout.cell_count or pose_table.shape != (frames.shape[0], 4):
        raise RecordingError(
            f"need N x {layout.cell_count} frames and N x 4 poses, got {frames.shape}, {pose_table.shape}"
        )
    write_rows(
        path,
        [*POSE_COLUMNS, *voltage_columns(layout)],
        ([*pose, *frame] for pose, frame in zip(pose_table.tolist(), frames.tolist(), strict=True)),
    )
