"""ament_python packaging for quad_gpebo_control (works with pip and colcon)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "quad_gpebo_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(
        include=[f"{package_name}", f"{package_name}.*", "quad_sim", "quad_sim.*"],
        exclude=["test", "test.*"],
    ),
    package_data={f"{package_name}.ros": ["fastdds_loopback.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (
            f"share/{package_name}/config",
            sorted(glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.rviz")),
        ),
        (f"share/{package_name}/config/vehicles", sorted(glob("config/vehicles/*.yaml"))),
        (f"share/{package_name}/launch", sorted(glob("launch/*.launch.*"))),
    ],
    zip_safe=False,
    python_requires=">=3.10",
    extras_require={"rotorpy": ["rotorpy==3.0.0"]},  # the optional RotorPy plant backend (requirements-rotorpy.txt)
    maintainer="quad_gpebo_control maintainers",
    maintainer_email="maintainer@example.com",
    description="Quadcopter GPEBO observer and NFTSM controller as rclpy nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "quad-gpebo = quad_sim.cli:main",
            "plant_node = quad_sim.ros.plant_node:main",
            "observer_node = quad_gpebo_control.ros.observer_node:main",
            "controller_node = quad_gpebo_control.ros.controller_node:main",
            "estimator_controller_node = quad_gpebo_control.ros.estimator_controller_node:main",
            "recorder_node = quad_gpebo_control.bag.recorder_node:main",
            "player_node = quad_gpebo_control.bag.player_node:main",
        ],
    },
)
