"""ament_python build of remodel_vision for colcon (the pip route uses the root pyproject.toml)."""

from setuptools import setup

package_name = "remodel_vision"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["data/*.pt", "data/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="REMODEL developers",
    maintainer_email="remodel-dev@example.org",
    description="REMODEL cable detection and camera pose",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "train_segmentation = remodel_vision.train_segmentation:main",
            "dlo_detector_node = remodel_vision.dlo_detector_node:main",
            "sim_camera_node = remodel_vision.sim_camera_node:main",
            "camera_pose_node = remodel_vision.camera_pose_node:main",
        ],
    },
)
