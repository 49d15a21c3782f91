"""ament_python build of sim_serial for colcon; executables and metadata from the root pyproject.toml."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ament_python_setup import setup_package  # in the repository root, beside this package

setup_package(
    "sim_serial",
    "Everything simulated for REMODEL: virtual devices on pseudo-terminals, world, arm, camera, calibration rig",
)
