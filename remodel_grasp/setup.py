"""ament_python build of remodel_grasp for colcon; executables and metadata from the root pyproject.toml."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ament_python_setup import setup_package  # in the repository root, beside this package

setup_package(
    "remodel_grasp",
    "REMODEL grasp and re-grasp: PG70 driver, Panda planning, the grasp coordinator",
)
