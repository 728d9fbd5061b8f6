# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ament_python package flexarm_sim (ros2/examples rclpy layout)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "flexarm_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="flexarm developers",
    maintainer_email="flexarm@example.com",
    description="Plant model (assumed-modes flexible two-link arm) and the simulator node.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "plant = flexarm_sim.plant_node:main",
            "driver = flexarm_sim.driver_node:main",
        ],
    },
)
