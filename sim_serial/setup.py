"""ament_python build of sim_serial for colcon (the pip route uses the root pyproject.toml)."""

from setuptools import setup

package_name = "sim_serial"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", ["launch/grasp_cell.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="REMODEL developers",
    maintainer_email="remodel-dev@example.org",
    description="Virtual REMODEL serial devices on pseudo-terminals",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "tactile_device = sim_serial.tactile_device:main",
            "tactile_calibrate = sim_serial.calibration_rig:main",
            "tactile_demo = sim_serial.tactile_demo:main",
            "pg70_device = sim_serial.pg70_device:main",
            "sim_arm = sim_serial.sim_arm_node:main",
            "sim_world = sim_serial.sim_world_node:main",
            "grasp_demo = sim_serial.grasp_demo:main",
        ],
    },
)
