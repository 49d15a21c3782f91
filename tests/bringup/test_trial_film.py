"""grasp_demo's trial.gif: one frame per moment kept, the camera and the pad side by side."""

from __future__ import annotations

import numpy as np
from PIL import Image
from remodel_bringup.grasp_demo import FILM_RATE_HZ, FilmFrame, _trial_film

from remodel_msgs.msg import WireContact


def test_the_film_has_a_frame_per_moment_played_in_real_time(tmp_path):
    rng = np.random.default_rng(0)
    frames = [
        FilmFrame(
            seconds=k / FILM_RATE_HZ,
            image=rng.integers(0, 255, (240, 320, 3), dtype=np.uint8),
            voltages=rng.uniform(0.0, 1.0, 25) if k else None,  # the first moment: no tactile frame yet
            phase="close" if k < 3 else "evaluate",
            truth=WireContact(in_contact=k >= 3, offset_mm=0.5, angle_rad=0.02),
        )
        for k in range(5)
    ]
    path = tmp_path / "trial.gif"
    _trial_film(frames, 2, path)
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames)
        assert gif.info["duration"] == int(1000 / FILM_RATE_HZ)
        assert gif.size[0] > gif.size[1] > 100  # two panels side by side
