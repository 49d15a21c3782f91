"""train_segmentation end to end: one process, and two under torchrun (DistributedDataParallel over gloo)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("torch")


def _run(args: list[str], tmp_path, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout_s)


TINY = ["--iterations", "2", "--synthetic", "2", "--batch", "2", "--widths", "4", "8", "--threads", "1"]


def test_one_process_trains_and_writes_weights_and_record(tmp_path):
    from remodel_vision.segmentation import load_cable_net

    done = _run([sys.executable, "-m", "sim_serial.train_segmentation", *TINY, "--output", "w.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((tmp_path / "w.json").read_text())
    assert record["processes"] == 1 and record["global_batch"] == 2 and record["iterations"] == 2
    assert load_cable_net(tmp_path / "w.pt").widths == (4, 8)


def test_two_processes_under_torchrun_train_one_model(tmp_path):
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    done = _run([*args, "-m", "sim_serial.train_segmentation", *TINY, "--device", "cpu", "--output", "d.pt"], tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    record = json.loads((tmp_path / "d.json").read_text())
    assert record["processes"] == 2 and record["backend"] == "gloo" and record["global_batch"] == 4
    # Both processes end with the same weights: their gradients were averaged at every step.
    first, second = record["parameter_abs_sum_per_process"]
    assert first == pytest.approx(second, rel=1e-9)
    assert done.stdout.count("wrote d.pt") == 1  # rank 0 reports, rank 1 stays quiet
