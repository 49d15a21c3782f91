"""The per-cell offset: the mean of the first N samples (deliverable, Section 3.2), and re-zeroing."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_tactile.offset import OffsetEstimator


def test_offset_is_the_mean_of_the_first_samples_then_removed():
    rng = np.random.default_rng(0)
    frames = rng.uniform(0.4, 1.2, (60, 25)).astype(np.float32)
    estimator = OffsetEstimator(sample_count=50)
    outputs = [estimator.update(f) for f in frames]
    assert all(o is None for o in outputs[:50])  # nothing offset-removed until the offset is known
    assert estimator.offset_v == pytest.approx(frames[:50].mean(axis=0), abs=1e-6)
    assert outputs[55] == pytest.approx(frames[55] - frames[:50].mean(axis=0), abs=1e-6)


def test_reset_takes_a_new_offset():
    estimator = OffsetEstimator(sample_count=3)
    for value in (1.0, 1.0, 1.0):
        estimator.update(np.full(25, value))
    assert estimator.ready
    estimator.reset()
    assert not estimator.ready and estimator.update(np.full(25, 2.0)) is None
    for _ in range(2):
        estimator.update(np.full(25, 2.0))
    assert estimator.update(np.full(25, 2.5)) == pytest.approx(np.full(25, 0.5))
    with pytest.raises(ValueError):
        OffsetEstimator(0)
