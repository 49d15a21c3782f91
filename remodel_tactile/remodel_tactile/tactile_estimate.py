"""tactile_estimate: estimate the wire on every frame of a recording, offline.

    tactile_estimate --calibration CAL.json --recording IN.csv --output OUT.csv [--finger-id F001]
                     [--estimator learned|refined]

Reads the ``v01`` .. ``v25`` columns of a recording (docs: remodel_tactile.recording; pose columns,
when present, are not used), fits each row with the calibrated estimator (as wire_params_node's
``estimator``: the learned response where the calibration holds one, else refined), and writes one row
per input row, in order: ``offset_mm,angle_rad,offset_std_mm,angle_std_rad,in_contact`` (NaN where
the pad feels no wire). ``--finger-id`` picks the finger where the calibration file holds several; a
file with one is used as it is. The output is written whole or not at all.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from remodel_common.errors import RemodelError

from .errors import RecordingError
from .learned_fit import LearnedWireEstimator
from .recording import read_recording, write_rows
from .refined_fit import RefinedCalibration, RefinedWireEstimator, load_calibration_file

OUTPUT_COLUMNS = ("offset_mm", "angle_rad", "offset_std_mm", "angle_std_rad", "in_contact")


def choose_calibration(calibrations: dict[str, RefinedCalibration], finger_id: str, path: str) -> RefinedCalibration:
    """The calibration of ``finger_id``; with an empty id, the file's only one."""
    if finger_id:
        if finger_id not in calibrations:
            raise RecordingError(f"{path}: no calibration for {finger_id}; it has {', '.join(sorted(calibrations))}")
        return calibrations[finger_id]
    if len(calibrations) != 1:
        raise RecordingError(
            f"{path} holds {len(calibrations)} fingers ({', '.join(sorted(calibrations))}): choose one with --finger-id"
        )
    return next(iter(calibrations.values()))


def estimate_rows(
    estimator: RefinedWireEstimator | LearnedWireEstimator, frames_v: object
) -> list[tuple[float, float, float, float, int]]:
    """One output row per frame."""
    rows = []
    for frame in frames_v:  # type: ignore[attr-defined]
        if isinstance(estimator, LearnedWireEstimator):
            learned = estimator.estimate(frame)
            if not learned.in_contact:
                rows.append((math.nan, math.nan, math.nan, math.nan, 0))
            else:
                rows.append((learned.offset_mm, learned.angle_rad, learned.offset_std_mm, learned.angle_std_rad, 1))
            continue
        fit = estimator.estimate(frame)
        if not fit.in_contact:
            rows.append((math.nan, math.nan, math.nan, math.nan, 0))
            continue
        offset_std, angle_std = estimator.uncertainty(frame, fit)
        rows.append((fit.offset_mm, fit.angle_rad, offset_std, angle_std, 1))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tactile_estimate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--calibration", required=True, help="calibration JSON (from tactile_calibrate)")
    parser.add_argument("--recording", required=True, help="recording CSV with columns v01..v25")
    parser.add_argument("--output", required=True, help="CSV to write: " + ",".join(OUTPUT_COLUMNS))
    parser.add_argument("--finger-id", default="", help="the calibration's finger, where the file holds several")
    parser.add_argument(
        "--estimator",
        default="learned",
        choices=("learned", "refined"),
        help="learned (where the calibration holds a learned response, else refined) or refined (default learned)",
    )
    args = parser.parse_args(argv)
    try:
        start = time.monotonic()
        calibration = choose_calibration(load_calibration_file(args.calibration), args.finger_id, args.calibration)
        recording = read_recording(args.recording, need_poses=False)
        estimator: RefinedWireEstimator | LearnedWireEstimator = (
            LearnedWireEstimator(calibration.learned)
            if args.estimator == "learned" and calibration.learned is not None
            else RefinedWireEstimator(calibration)
        )
        rows = estimate_rows(estimator, recording.frames_v)
        write_rows(args.output, OUTPUT_COLUMNS, rows)
    except RemodelError as exc:
        print(f"[tactile_estimate] error: {exc}", file=sys.stderr)
        return 1
    touching = sum(row[4] for row in rows)
    elapsed = time.monotonic() - start
    name = "learned" if isinstance(estimator, LearnedWireEstimator) else "refined"
    print(f"{len(rows)} frames, {touching} with a wire on the pad ({name} estimator); wrote {args.output}")
    print(f"in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
