"""GripperDiameter: the wire's diameter from the PG70's opening, only while the fingers hold the wire."""

from __future__ import annotations

import dataclasses

import pytest
from remodel_tactile.errors import TactileError
from remodel_tactile.gripper_diameter import GripperDiameter, GripperDiameterOptions, GripperReading

HOLDING = GripperReading(
    stamp_s=100.0,
    position_mm=2.1,
    connected=True,
    referenced=True,
    moving=False,
    move_end=True,
    position_reached=False,
    error=False,
)


def test_fingers_blocked_on_a_wire_give_the_opening_plus_the_offset():
    gripper = GripperDiameter(GripperDiameterOptions(offset_mm=0.4))
    assert gripper.diameter_mm(100.0) is None  # nothing heard yet
    gripper.update(HOLDING)
    assert gripper.diameter_mm(100.2) == pytest.approx(2.5)


@pytest.mark.parametrize(
    "change",
    [
        {"position_reached": True},  # the fingers reached their target: nothing stopped them
        {"moving": True, "move_end": False},  # still closing
        {"move_end": False},  # no motion has ended since the last command
        {"connected": False},
        {"referenced": False},
        {"error": True},
        {"position_mm": 12.0},  # stopped wider than any wire: something else is held
        {"position_mm": float("nan")},
    ],
)
def test_anything_but_holding_a_wire_gives_no_diameter(change):
    gripper = GripperDiameter()
    gripper.update(dataclasses.replace(HOLDING, **change))
    assert gripper.diameter_mm(100.0) is None


def test_a_stale_state_gives_no_diameter_and_an_older_one_does_not_replace_a_newer():
    gripper = GripperDiameter(GripperDiameterOptions(max_age_s=0.5))
    gripper.update(HOLDING)
    assert gripper.diameter_mm(100.4) is not None
    assert gripper.diameter_mm(100.6) is None
    gripper.update(dataclasses.replace(HOLDING, stamp_s=99.0, position_reached=True))
    assert gripper.diameter_mm(100.1) == pytest.approx(2.1)


def test_options_out_of_range_are_refused_with_the_value():
    with pytest.raises(TactileError, match="max_diameter_mm 0"):
        GripperDiameter(GripperDiameterOptions(max_diameter_mm=0.0))
    with pytest.raises(TactileError, match="max_age_s"):
        GripperDiameter(GripperDiameterOptions(max_age_s=0.0))
