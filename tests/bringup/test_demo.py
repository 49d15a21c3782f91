"""The README's main job, end to end: every node in its own process, the estimates checked against the truth."""

from __future__ import annotations

import csv

import pytest
from remodel_bringup.tactile_demo import main


@pytest.mark.slow
def test_tactile_demo_across_processes(tmp_path):
    out = tmp_path / "out"
    code = main(["--output-dir", str(out), "--poses-per-wire", "2", "--samples", "5", "--calibration-poses", "80"])
    assert code == 0
    rows = list(csv.DictReader((out / "tactile_demo.csv").read_text().splitlines()))
    assert len(rows) == 8
    seed = sum(abs(float(r["seed_offset_mm"]) - float(r["true_offset_mm"])) for r in rows) / len(rows)
    refined = sum(abs(float(r["refined_offset_mm"]) - float(r["true_offset_mm"])) for r in rows) / len(rows)
    assert refined < 0.15 and refined < seed
    for name in ("wire_shapes.png", "tactile_map.png", "tactile_calibration.json"):
        assert (out / name).stat().st_size > 1000
    logs = {p.stem for p in (out / "logs").glob("*.log")}
    assert {"tactile_device", "read_sensor_node", "wire_params_node", "plotter"} <= logs
    assert "polling" in (out / "logs" / "read_sensor_node.log").read_text()
