"""Topic names of the tactile chain, built as the deliverable describes (Section 3.2)."""

from __future__ import annotations

import re

_TACTILE = re.compile(r"^/?(?:.*/)?TactileData_(?P<port>[A-Za-z0-9_]+?)_(?P<finger>[A-Za-z0-9]{4})(?P<raw>_raw)?$")


def port_token(port: str) -> str:
    """'/dev/ttyUSB0' -> 'dev_ttyUSB0'; any character a topic name cannot hold becomes '_'."""
    token = re.sub(r"[^A-Za-z0-9]", "_", port.strip("/"))
    token = re.sub(r"_+", "_", token).strip("_")
    return token or "port"


def tactile_topic(port: str, finger_id: str, raw: bool) -> str:
    """TactileData_dev_ttyUSBX_FXXX (offset removed) or ..._raw (raw volts)."""
    return f"TactileData_{port_token(port)}_{finger_id}{'_raw' if raw else ''}"


def parse_tactile_topic(name: str) -> tuple[str, str, bool] | None:
    """(port token, finger id, raw) of a tactile topic name, or None if it is not one."""
    match = _TACTILE.match(name)
    if not match:
        return None
    return match["port"], match["finger"], match["raw"] is not None


def first_order_topic(finger_id: str) -> str:
    return f"first_order_params_{finger_id}"


def second_order_topic(finger_id: str) -> str:
    return f"second_order_params_{finger_id}"


def centroids_topic(finger_id: str) -> str:
    return f"centroids_{finger_id}"


def wire_estimate_topic(finger_id: str) -> str:
    """The refined estimator's output (beyond the deliverable)."""
    return f"wire_estimate_{finger_id}"
