"""The progress line: time left at the pace so far, drawn in place."""

from __future__ import annotations

import io
import math

from remodel_common.progress import ProgressBar, format_time_left, time_left_s


def test_time_left_follows_the_pace_so_far():
    assert time_left_s(5, 20, 10.0) == 30.0
    assert time_left_s(20, 20, 40.0) == 0.0
    assert math.isnan(time_left_s(0, 20, 3.0))
    assert format_time_left(42.4) == "ETA 42 s"
    assert format_time_left(185.0) == "ETA 3 min 05 s"
    assert format_time_left(float("nan")) == "ETA ?"


def test_the_bar_redraws_one_line_and_ends_it_when_done():
    now = [100.0]
    stream = io.StringIO()
    bar = ProgressBar("training", 4, stream=stream, clock=lambda: now[0], width=8)
    now[0] = 102.0
    bar.update(1, "loss 0.5")
    now[0] = 108.0
    bar.update(4)
    text = stream.getvalue()
    assert text.startswith("\rtraining: [##......] 1/4 ETA 6 s loss 0.5")
    assert text.endswith("\rtraining: [########] 4/4 ETA 0 s\n")
