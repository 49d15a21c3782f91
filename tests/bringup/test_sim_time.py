"""The cell on simulated time: every node but sim_world with use_sim_time, following the physics world's /clock.

One grasp trial of grasp_demo with ``--use-sim-time true``; its recording shows the nodes stamping their
messages with the simulated clock (seconds since the world started), not the wall clock, and the trial
ends as on wall time.
"""

from __future__ import annotations

import csv

import pytest
from rclpy.serialization import deserialize_message
from remodel_bringup.cell import CellConfig, cell_nodes
from remodel_bringup.errors import BringupError
from remodel_bringup.grasp_demo import RECORDING, main
from remodel_common.bag import message_type, read_bag

WALL_CLOCK_EPOCH_S = 1.5e9  # any wall-clock stamp of this century is above this; the simulated clock starts at 0


def test_use_sim_time_reaches_every_node_but_the_clock_and_needs_the_physics_world():
    nodes = cell_nodes(CellConfig(use_sim_time=True, record_file="run.mcap"))
    assert {n.name for n in nodes if n.parameters.get("use_sim_time") is True} == {
        n.name for n in nodes if n.name != "sim_world"
    }
    world = {n.name: n for n in nodes}["sim_world"].parameters
    assert "use_sim_time" not in world and world["stamp_with_sim_time"] is True  # the clock, stamping by itself
    assert all("use_sim_time" not in n.parameters for n in cell_nodes(CellConfig()))
    with pytest.raises(BringupError, match="needs world physics"):
        CellConfig(world="geometric", use_sim_time=True)


@pytest.mark.slow
def test_a_grasp_on_simulated_time(tmp_path):
    out = tmp_path / "out"
    code = main(
        [
            "--trials",
            "1",
            "--calibration-poses",
            "60",
            "--seed",
            "5",
            "--use-sim-time",
            "true",
            "--output-dir",
            str(out),
        ]
    )
    assert code == 0
    with open(out / "trials.csv") as handle:
        trials = list(csv.DictReader(handle))
    assert [t["outcome"] for t in trials] == ["SUCCESS"]
    stamps: dict[str, list[float]] = {}
    kinds = {}
    for message in read_bag(out / RECORDING, ["/clock", "/gripper/state", "/wire_estimate_F001"]):
        kinds.setdefault(message.topic, message_type(message.type_name))
        msg = deserialize_message(message.data, kinds[message.topic])
        stamp = msg.clock if message.topic == "/clock" else msg.header.stamp
        stamps.setdefault(message.topic, []).append(stamp.sec + stamp.nanosec * 1e-9)
    assert len(stamps["/clock"]) > 10
    for topic in ("/gripper/state", "/wire_estimate_F001"):  # stamped by pg70_node and wire_params_node
        assert stamps[topic], topic
        assert max(stamps[topic]) < WALL_CLOCK_EPOCH_S, f"{topic} is stamped with the wall clock"
        assert max(stamps[topic]) <= max(stamps["/clock"]) + 1.0
